# failure-demo: what a failed cell looks like. 2 cells at 480 x 360 (under a minute on 2 cores):
# 15 degrees between views reconstructs; 90 degrees (4 views that share no surface) cannot, and
# shows up as a failed row (its stage and reason in the table, the progress line and the report),
# not as a crash. `harness analyze results/failure-demo` draws it in the failure colour.
name: failure-demo
rig: clean
scene: scenes/cuboid-paper.yaml
capture:
  angle_step: [15, 90]
  resolution: [480, 360]
  spp: 8
  noise: 0.01
preprocess:
  - {op: resize, factor: 0.9}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0]
