name: dino-registration
scene:
  type: photos
  images: /tmp/snap2/scenes/photos/dinoSparseRing
  truth:
    model: /tmp/snap2/scenes/photos/dinoSparseRing/truth
    units: m
    cloud: ''
reconstruction:
  intrinsics:
  - estimate
  - known
  sift:
    peak_threshold:
    - 0.0066667
    - 0.004
    - 0.002
    - 0.001
seeds:
- 0
- 1
- 2
