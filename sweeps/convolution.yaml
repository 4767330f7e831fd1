# convolution: the paper's Sec. III.C - one axis from low pass to high pass on the 9-degree
# set: signed kernel -k is a k x k Gaussian blur, +k sharpening (image plus its residual
# against that blur), +-1 the identity; kernels 1, 3, 5, 7, 9. 3 seeds (27 cells).
# Expected run time on 2 cores from cold: about 2 h 45 min, estimated from the paper rig's
# measured 2048 x 1536 calibration (docs/results/calibration-2048): 40 renders in 36 minutes,
# then 27 cells of 797 s each with 2 in parallel.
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
