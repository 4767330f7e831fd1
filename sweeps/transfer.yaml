# transfer: the paper's Table I - the filter values found on the cuboid applied to the dragonfly:
# unfiltered; sharpening (high pass, kernel 3) + downsampling (0.7); all filters (+ CLAHE 1.5).
# The three rows are one zipped axis over a fixed chain: convolution kernel 1 and resize 1.0
# and clip limit 0 are the identity. The values are the paper's; to transfer the values
# *your* cuboid sweeps picked, read them from `harness analyze` (summary.json,
# lowest_error_value of each axis) and override, e.g. for kernel K, factor F, clip limit C:
#   harness sweep sweeps/transfer.yaml --set "preprocess[0].kernel=[1, K, K]" \
#     --set "preprocess[1].factor=[1.0, F, F]" --set "preprocess[2].clip_limit=[0, 0, C]"
# (which drops the labels below, since they name these values; --set labels=... names yours).
# 3 seeds (9 cells) at 2048 x 1536, 9 degrees. Measured on 2 cores (docs/results/transfer-2048):
# 21 minutes from cold with --jobs 2 (the 40 dragonfly renders 9 minutes, cells 82-119 s).
name: transfer
rig: paper
scene: scenes/dragonfly-paper.yaml
capture: {angle_step: 9, resolution: [2048, 1536], noise: 0.01}
preprocess:
  - {op: convolution, kernel: [1, 3, 3]}
  - {op: resize, factor: [1.0, 0.7, 0.7]}
  - {op: clahe, clip_limit: [0, 0, 1.5], tile_grid: 8}
zip: [["preprocess[0].kernel", "preprocess[1].factor", "preprocess[2].clip_limit"]]
labels: {"preprocess[0].kernel": [unfiltered, "sharpen + resize 0.7", "all filters"]}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0, 1, 2]
