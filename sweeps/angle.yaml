# angle: the paper's Sec. III.A - angle between consecutive views, 3 to 24 degrees, on the
# cuboid at the paper's 2048 x 1536, no filter, 3 seeds (24 cells). Views are rendered once
# at the finest step that divides each angle, so 6, 9, 12, 15, 18, 21 and 24 reuse the 3-degree
# renders (and their views after the sensor model). Run time on 2 cores, measured
# (docs/results/angle-2048): 60 minutes from cold with --jobs 2 on the paper rig: the 120
# renders 21 minutes, the captures 4, the 24 cells 34 (a 3-degree cell of 120 views: 14 min).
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
