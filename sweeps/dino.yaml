# dino: the study's preprocessings on real photographs. Middlebury's dinoSparseRing, 16 photographs
# of an untextured ceramic dinosaur on a ring of calibrated cameras (scenes/photos/dinoSparseRing,
# with its attribution), measured against those cameras: pose errors, relative-pose AUC and the
# percent error of the camera baselines (Eq. 6 on true camera distances 90 degrees or more apart).
# Versions as in Table I, each a zip of the chain: none, high-pass 3, CLAHE 2 and 4, resize 0.7, and
# the paper's combination; with the camera estimated (EXIF-free: COLMAP's prior) and known (the
# calibration, held fixed). The set has no sensor noise: seeds change RANSAC and the mapper only.
# 36 cells; about 4 minutes on 2 cores (docs/results/dino).
name: dino
scene: scenes/dino-sparse-ring.yaml
preprocess:
  - {op: resize, factor: [1.0, 1.0, 1.0, 1.0, 0.7, 0.7]}
  - {op: convolution, kernel: [1, 3, 1, 1, 1, 3]}
  - {op: clahe, clip_limit: [0, 0, 2, 4, 0, 1.5]}
reconstruction: {intrinsics: [estimate, known]}
seeds: [0, 1, 2]
zip: [["preprocess[0].factor", "preprocess[1].kernel", "preprocess[2].clip_limit"]]
