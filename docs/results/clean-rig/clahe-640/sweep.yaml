name: clahe-640
scene:
  type: cuboid
  size_mm:
  - 60
  - 40
  - 30
  texture: speckle
  texture_contrast: 0.25
  texture_seed: 0
capture:
  angle_step: 9
  resolution:
  - 640
  - 480
  noise: 0.01
preprocess:
- op: clahe
  clip_limit:
  - 0.5
  - 1.0
  - 1.5
  - 2.0
  - 2.5
  - 3.0
  - 3.5
  - 4.0
  tile_grid: 8
reconstruction:
  matcher: sequential
  overlap: 3
seeds:
- 0
- 1
