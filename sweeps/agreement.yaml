# agreement: is the paper's claim true here? (Sec. IV.B: the early inlier-percentage peak, the
# compromise between percent matched and mean features, sits at the lowest-error setting.)
# A CLAHE clip-limit sweep, no-CLAHE baseline (clip 0) included, on the cuboid with a low-contrast
# speckle (contrast 0.25, where CLAHE lowers the error: 0.39 % without, 0.22 % at clip 2, seed 0) at
# 640 x 480 and 15 degrees (24 views), 3 seeds (24 cells). Run it with
#     harness study sweeps/agreement.yaml
# which runs the sweep, analyses it, runs the advisor on each seed's first three images and
# compares the advisor's pick with the lowest-error setting. About 6 minutes on 2 cores.
name: agreement
rig: clean
scene: {preset: scenes/cuboid-paper.yaml, texture_contrast: 0.25}
capture: {angle_step: 15, resolution: [640, 480], noise: 0.01}
preprocess:
  - {op: clahe, clip_limit: [0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0], tile_grid: 8}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0, 1, 2]
