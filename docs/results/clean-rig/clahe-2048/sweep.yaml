name: clahe
scene:
  type: dragonfly
  body_color:
  - 0.1
  - 0.26
  - 0.16
  body_contrast: 0.5
  wing_opacity: 0.25
  marker_distance_mm: 42
  marker_size_mm: 14
  texture: speckle
  texture_contrast: 0.8
  texture_scale_mm: 1.5
  texture_seed: 0
  turntable_texture: speckle
capture:
  angle_step: 9
  resolution:
  - 2048
  - 1536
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
- 2
