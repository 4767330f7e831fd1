# The paper's second subject (seed 001, III.C): a pinned dragonfly specimen, about 70 mm across
# the wings, with two printed dot markers on its mount whose inner-edge distance is measured
# after scaling to their outer-edge distance. Every option of the dragonfly with its default.
type: dragonfly
body_color: [0.10, 0.26, 0.16]
body_contrast: 1.0
wing_opacity: 0.25
marker_distance_mm: 42
marker_size_mm: 14
texture: speckle
texture_contrast: 0.8
texture_scale_mm: 1.5
texture_seed: 0
turntable_texture: speckle
