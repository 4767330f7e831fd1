# subjects: one preprocessing grid on four calibration objects, in one table (the paper's open
# question, seed 001 V: does one optimum serve different objects?). `scene:` as a list is one
# axis, `scene`, whose values are the presets' names; `harness analyze` then reports the
# optimum clip limit per subject side by side. Every subject carries the same ring of AprilTags
# on the turntable (scenes/targets/turntable-ring.yaml), so each also gets scale-bar errors;
# the meshes are measured by those alone. Small size: about 10 minutes on 2 cores.
name: subjects
scene:
  - {preset: cuboid-paper, targets: turntable-ring}
  - {preset: dragonfly-paper, targets: turntable-ring}
  - stepped-block
  - cylinder
capture:
  angle_step: 9
  resolution: [1024, 768]
  spp: 8
preprocess:
  - {op: clahe, clip_limit: [1.0, 2.0, 4.0]}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0]
