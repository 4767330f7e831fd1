# clahe: the paper's Sec. III.D, Fig. 11 - CLAHE clip limit on the dragonfly specimen, whose fine
# protruding detail has low contrast against the white backdrop (body_contrast 0.5 fades the
# body half-way to the backdrop). Clip limit 0 is the no-CLAHE baseline. The evaluated length is
# the markers' inner-edge distance (pct_error_inner), normalised by their outer-edge distance.
# 9-degree set, 8 clip limits x 3 seeds (24 cells) at the paper's 2048 x 1536. On the clean rig
# (before this file named rig: paper) it ran from cold with --jobs 2 on a 2-core machine in
# 39 min 54 s (commit 41c1c38's code; docs/results/clean-rig/clahe-2048). On the paper rig,
# from cold with --jobs 2 (docs/results/clahe-2048): 47 minutes, the 40 renders 10 of them; a
# cell 115-234 s, most of it SIFT on the features CLAHE multiplies.
# For a quicker look: --set "capture.resolution=[1024,768]" --set "seeds=[0]".
name: clahe
rig: paper
scene: {preset: scenes/dragonfly-paper.yaml, body_contrast: 0.5}
capture: {angle_step: 9, resolution: [2048, 1536], noise: 0.01}
preprocess:
  - {op: clahe, clip_limit: [0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0], tile_grid: 8}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0, 1, 2]
