# angle: the paper's Sec. III.A - angle between consecutive views, 3 to 24 degrees, on the
# cuboid at the paper's 2048 x 1536, no filter, 3 seeds (24 cells). Views are rendered once
# at the finest step that divides each angle, so 6, 9, 12, 15, 18, 21 and 24 reuse the 3-degree
# renders. Run time on 2 cores, measured (docs/results/angle-2048): 2 h 20 min with the
# calibration's 40 renders and 9-degree cells in the cache: the other 80 renders took about
# 1.5 hours (beside a CI run), the 24 cells 50 minutes (a 3-degree cell of 120 views: 18 min).
# From cold, about 45 minutes more (40 renders and the three 9-degree cells).
name: angle
rig: paper
scene: scenes/cuboid-paper.yaml
capture:
  angle_step: [3, 6, 9, 12, 15, 18, 21, 24]
  resolution: [2048, 1536]
  noise: 0.01
reconstruction: {matcher: sequential, overlap: 3}
# The paper rig's cuboid is plain printed plastic: too few sparse points on its faces to fit
# planes, so it is measured on the dense cloud (harness analyze --points dense).
dense: true
seeds: [0, 1, 2]
