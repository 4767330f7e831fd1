name: dino
scene:
  type: photos
  images: /tmp/snap2/scenes/photos/dinoSparseRing
  truth:
    model: /tmp/snap2/scenes/photos/dinoSparseRing/truth
    units: m
    cloud: ''
preprocess:
- op: resize
  factor:
  - 1.0
  - 1.0
  - 1.0
  - 1.0
  - 0.7
  - 0.7
- op: convolution
  kernel:
  - 1
  - 3
  - 1
  - 1
  - 1
  - 3
- op: clahe
  clip_limit:
  - 0
  - 0
  - 2
  - 4
  - 0
  - 1.5
reconstruction:
  intrinsics:
  - estimate
  - known
seeds:
- 0
- 1
- 2
zip:
- - preprocess[0].factor
  - preprocess[1].kernel
  - preprocess[2].clip_limit
