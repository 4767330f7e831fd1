# The paper's calibration cuboid (seed 001, Fig. 2): 60 x 40 x 30 mm, a speckle pattern on its
# faces, on a speckled turntable. Every option of the cuboid with its default; a sweep names
# this file as its scene (scene: scenes/cuboid-paper.yaml) and may override any option beside
# it (scene: {preset: scenes/cuboid-paper.yaml, texture_contrast: [0.25, 0.8]}).
type: cuboid
size_mm: [60, 40, 30]
texture: speckle
texture_contrast: 0.8
texture_scale_mm: 1.5
albedo: 0.6
texture_seed: 0
turntable_texture: speckle
