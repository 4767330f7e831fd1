name: clahe
rig: paper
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
  material: plastic
  roughness: 0.3
capture:
  resolution:
  - 2048
  - 1536
  sensor_width_mm: 7.07
  focal_length_mm: 12.0
  f_number: 8.0
  k1: -0.06
  k2: 0.01
  p1: 0.0005
  p2: -0.0003
  cos4_falloff: true
  vignetting: 0.2
  chromatic_aberration: 0.0005
  bayer: true
  jpeg_quality: 90
  exposure_drift: 0.03
  white_balance_drift: 0.02
  full_well: 10500
  noise: 0.01
  shutter_s: 0.02
  softboxes: 0.6
  lamp: 0.35
  light_samples: 2
  angle_step: 9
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
- 3
- 4
trials:
  vary:
  - placement
  - start_angle
  - lights
  - texture
  - sensor
