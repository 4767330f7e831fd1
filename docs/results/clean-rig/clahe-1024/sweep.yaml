name: clahe-1024
scene:
  type: dragonfly
  body_contrast: 0.5
  texture_seed: 0
capture:
  angle_step: 9
  resolution:
  - 1024
  - 768
  noise: 0.01
preprocess:
- op: clahe
  clip_limit:
  - 0
  - 0.5
  - 1.0
  - 1.5
  - 2.0
  - 2.5
  - 3.0
  - 4.0
  tile_grid: 8
reconstruction:
  matcher: sequential
  overlap: 3
seeds:
- 0
- 1
