# dino-registration: what brings more of the real dinosaur's photographs into the model. SIFT's
# peak threshold (COLMAP's default 0.0067; lower keeps the weak corners of an untextured surface)
# against the camera estimated or known. 24 cells, about 3 minutes on 2 cores
# (docs/results/dino-registration).
name: dino-registration
scene: scenes/dino-sparse-ring.yaml
reconstruction:
  intrinsics: [estimate, known]
  sift: {peak_threshold: [0.0066667, 0.004, 0.002, 0.001]}
seeds: [0, 1, 2]
