name: dino
scene:
  type: photos
  images: /work/main/scenes/photos/dinoSparseRing
  truth:
    model: /work/main/scenes/photos/dinoSparseRing/truth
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
- 3
- 4
- 5
- 6
- 7
- 8
- 9
zip:
- - preprocess[0].factor
  - preprocess[1].kernel
  - preprocess[2].clip_limit
