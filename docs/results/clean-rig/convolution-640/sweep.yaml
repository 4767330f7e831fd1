name: convolution-640
scene:
  type: cuboid
  size_mm:
  - 60
  - 40
  - 30
  texture: speckle
  texture_seed: 0
capture:
  angle_step: 9
  resolution:
  - 640
  - 480
  noise: 0.01
preprocess:
- op: convolution
  kernel:
  - -9
  - -7
  - -5
  - -3
  - 1
  - 3
  - 5
  - 7
  - 9
reconstruction:
  matcher: sequential
  overlap: 3
seeds:
- 0
- 1
