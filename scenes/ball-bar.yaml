# A ball bar (VDI/VDE 2634-2's artefact for sphere spacing): two 20 mm spheres 60 mm apart at
# 22 mm height, on posts (scenes/meshes/ball-bar.ply, made by scripts/make_meshes.py), with a
# procedural speckle, on the turntable ring of AprilTags that scales it. Measured by its bars
# and by the standard's probing errors (form, size) and sphere spacing error of its spheres.
type: mesh
mesh: meshes/ball-bar.ply
surface: procedural
texture: speckle
texture_contrast: 0.8
texture_scale_mm: 1.5
albedo: 0.6
texture_seed: 0
turntable_texture: speckle
targets: targets/turntable-ring.yaml
spheres:
  - {centre_mm: [-30, 0, 22], diameter_mm: 20}
  - {centre_mm: [30, 0, 22], diameter_mm: 20}
