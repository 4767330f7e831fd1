# angle: the paper's Sec. III.A - angle between consecutive views, 3 to 24 degrees, on the
# cuboid at the paper's 2048 x 1536, no filter, 3 seeds (24 cells). Views are rendered once
# at the finest step that divides each angle, so 6, 9, 12, 15, 18, 21 and 24 reuse the 3-degree
# renders. Expected run time on 2 cores from cold: about 4.5 hours, estimated from the paper
# rig's measured 2048 x 1536 calibration (docs/results/calibration-2048): 120 renders at
# ~55 s a view of the machine (1 h 50 min), then 978 views of cells (the 3-degree cells hold
# 120) at ~12 s a view alone with SIFT and the dense stage (a 9-degree cell: 477 s).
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
