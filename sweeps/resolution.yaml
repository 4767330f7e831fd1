# resolution: the paper's Sec. III.B - downsampling the 9-degree, 2048 x 1536 image set by
# factors 0.1 to 1.0 (area interpolation), 3 seeds (30 cells). One render set serves every
# cell. Measured on 2 cores (docs/results/resolution-2048): 28.5 minutes from cold with
# --jobs 2, the 40 cuboid renders 6 of them. Cells take 25 s at factor 0.1 (mean) to 170 s at
# 1.0 (SIFT and the dense stage scale with factor^2).
name: resolution
rig: paper
scene: scenes/cuboid-paper.yaml
capture: {angle_step: 9, resolution: [2048, 1536], noise: 0.01}
preprocess:
  - {op: resize, factor: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]}
reconstruction: {matcher: sequential, overlap: 3}
# The paper rig's cuboid is plain printed plastic: too few sparse points on its faces to fit
# planes, so it is measured on the dense cloud (harness analyze --points dense).
dense: true
seeds: [0, 1, 2]
