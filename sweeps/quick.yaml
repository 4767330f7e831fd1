# quick: a small sweep through every stage (render, sensor model, preprocessing, pycolmap,
# statistics, measurement). 4 cells at 480 x 360; about 1-2 minutes on 2 cores (first run,
# renders included; a rerun reuses everything); every cell succeeds. What a failed cell looks
# like (a row with its stage and reason, not a crash) is in `harness sweep failure-demo`.
name: quick
rig: clean
scene: scenes/cuboid-paper.yaml
capture:
  angle_step: [10, 15]
  resolution: [480, 360]
  spp: 8
  noise: 0.01
preprocess:
  - {op: resize, factor: 0.9}
  - {op: clahe, clip_limit: [1.0, 2.0]}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0]
