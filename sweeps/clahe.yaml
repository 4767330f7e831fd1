# clahe: the paper's Sec. III.D - CLAHE clip limit on the 9-degree set. The paper ran it on a
# dragonfly; until that scene exists this runs on the cuboid with a low-contrast texture,
# where local contrast is what CLAHE changes. (No-CLAHE baseline: the same capture with no
# preprocessing; add it as a separate one-cell sweep until a none-op axis exists.)
# 3 seeds (24 cells). Expected run time on 2 cores: about 1.5 hours, estimated from one measured
# 9-degree cell at this resolution (~150 s per cell once the capture exists).
name: clahe
scene: {type: cuboid, size_mm: [60, 40, 30], texture: speckle, texture_contrast: 0.25, texture_seed: 0}
capture: {angle_step: 9, resolution: [2048, 1536], noise: 0.01}
preprocess:
  - {op: clahe, clip_limit: [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0], tile_grid: 8}
reconstruction: {matcher: sequential, overlap: 3}
seeds: [0, 1, 2]
