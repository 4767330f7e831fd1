# A sweep on a subject of the lab's own (examples/stepped_block.py), named by its dotted path.
# Run from the project folder:  PYTHONPATH=examples harness sweep examples/stepped-block.yaml
# 2 cells at 320 x 240, 15 degrees (24 views), the camera closer (170 mm) for the small block;
# under a minute on 2 cores. Measured: 24/24 views registered; mean |%E| of step and riser
# 0.26 % at clip 1 (step +0.16, riser +0.35) and 0.98 % at clip 2 (-0.63, +1.33).
name: stepped-block
scene: {type: "stepped_block:SteppedBlock", height_mm: 30, step_mm: 15}
capture: {angle_step: 15, distance_mm: 170, resolution: [320, 240], spp: 2, noise: 0.005}
preprocess:
  - {op: clahe, clip_limit: [1.0, 2.0]}
seeds: [0]
