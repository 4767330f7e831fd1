# subjects: one preprocessing grid on four calibration objects, in one table (the paper's open
# question, seed 001 V: does one optimum serve different objects?). `scene:` as a list is one
# axis, `scene`, whose values are the presets' names; `harness analyze` then reports the
# optimum clip limit per subject side by side. The cuboid and the meshes carry the same ring of
# AprilTags on the turntable (scenes/targets/turntable-ring.yaml), so each gets scale-bar
# errors; the meshes are measured by those alone. The dragonfly carries none: beside the tags
# its dot markers lose their matches (160 points on marker A without the ring, 13 with it at
# 1024 x 768; likely because a tag's black cells look like the dots and Lowe's ratio test then
# rejects a dot's match), and its own measurement fails. 13.5 minutes on 2 cores with --jobs 2 from cold
# (docs/results/subjects-1024).
name: subjects
rig: clean
scene:
  - {preset: cuboid-paper, targets: turntable-ring}
  - dragonfly-paper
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
