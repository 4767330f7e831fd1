# dense: the dense stage on the paper's plain cuboid, its speckled one and a ball bar, in one
# table (issue: a dense reconstruction stage). A plain cuboid ("plain, homogeneous ... details
# hidden on its faces", seed 001 III.D) leaves too few sparse points on its faces to measure;
# the dense cloud (harness.dense: SGBM depth maps of each view and its ring neighbour, fused by
# multi-view agreement) measures it from the faces' edges. Every cuboid cell also gets the
# VDI/VDE 2634-2 flatness of each face, and the ball bar its probing and sphere spacing errors,
# on sparse and on dense points. `harness analyze RESULTS --points dense` ranks by the dense
# measurement. About 20 minutes on 2 cores with --jobs 2 from cold (docs/results/dense-1024).
name: dense
rig: clean
scene:
  - {preset: cuboid-paper, texture: plain, label: cuboid-plain}
  - {preset: cuboid-paper, label: cuboid-speckle}
  - ball-bar
capture:
  angle_step: 9
  resolution: [1024, 768]
  spp: 8
preprocess:
  - {op: clahe, clip_limit: [1.0, 2.0]}
reconstruction: {matcher: sequential, overlap: 3}
dense: true
seeds: [0, 1]
