name: transfer-1024
scene:
  type: dragonfly
  texture_seed: 0
capture:
  angle_step: 9
  resolution:
  - 1024
  - 768
  noise: 0.01
preprocess:
- op: convolution
  kernel:
  - 1
  - 3
  - 3
- op: resize
  factor:
  - 1.0
  - 0.7
  - 0.7
- op: clahe
  clip_limit:
  - 0
  - 0
  - 1.5
  tile_grid: 8
zip:
- - preprocess[0].kernel
  - preprocess[1].factor
  - preprocess[2].clip_limit
reconstruction:
  matcher: sequential
  overlap: 3
seeds:
- 0
- 1
