# A cylinder (30 mm across, 35 mm tall; scenes/meshes/cylinder.ply,
# made by scripts/make_meshes.py) with a procedural speckle, on the turntable ring of AprilTags.
# A mesh has no lengths of its own: it is measured by its targets' scale bars.
type: mesh
mesh: meshes/cylinder.ply
surface: procedural
texture: speckle
texture_contrast: 0.8
texture_scale_mm: 1.5
albedo: 0.6
texture_seed: 0
turntable_texture: speckle
targets: targets/turntable-ring.yaml
