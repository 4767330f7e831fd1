# golden: the tiny sweep whose numbers tests/test_golden.py compares against golden.json, exactly
# on a machine whose code paths match the recorded ones (tests/golden/README.md), within the
# stated tolerances elsewhere. Remake golden.json with: .venv/bin/python scripts/make_golden.py
name: golden
scene: scenes/cuboid-paper.yaml
capture: {angle_step: 15, resolution: [400, 300], spp: 4, noise: 0.01}
preprocess:
  - {op: clahe, clip_limit: [0, 2.0]}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0]
