# convolution: the paper's Sec. III.C - one axis from low pass to high pass on the 9-degree
# set: signed kernel -k is a k x k Gaussian blur, +k sharpening (image plus its residual
# against that blur), +-1 the identity; kernels 1, 3, 5, 7, 9. 3 seeds (27 cells).
# Run time on 2 cores with --jobs 2, measured (docs/results/convolution-2048): 61 minutes from
# cold on the paper rig (the 40 renders 7 of them; a cell 181-275 s, mostly SIFT and the dense
# stage at 2048 x 1536).
name: convolution
rig: paper
scene: scenes/cuboid-paper.yaml
capture: {angle_step: 9, resolution: [2048, 1536], noise: 0.01}
preprocess:
  - {op: convolution, kernel: [-9, -7, -5, -3, 1, 3, 5, 7, 9]}
reconstruction: {matcher: sequential, overlap: 3}
# The paper rig's cuboid is plain printed plastic: too few sparse points on its faces to fit
# planes, so it is measured on the dense cloud (harness analyze --points dense).
dense: true
seeds: [0, 1, 2]
