name: angle-640
scene:
  type: cuboid
  size_mm:
  - 60
  - 40
  - 30
  texture: speckle
  texture_seed: 0
capture:
  angle_step:
  - 3
  - 6
  - 9
  - 12
  - 15
  - 18
  - 21
  - 24
  resolution:
  - 640
  - 480
  noise: 0.01
reconstruction:
  matcher: sequential
  overlap: 3
seeds:
- 0
- 1
