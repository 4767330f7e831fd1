name: resolution-640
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
- op: resize
  factor:
  - 0.1
  - 0.2
  - 0.3
  - 0.4
  - 0.5
  - 0.6
  - 0.7
  - 0.8
  - 0.9
  - 1.0
reconstruction:
  matcher: sequential
  overlap: 3
seeds:
- 0
- 1
