name: subjects
scene:
- label: cuboid-paper
  type: cuboid
  size_mm:
  - 60
  - 40
  - 30
  texture: speckle
  texture_contrast: 0.8
  texture_scale_mm: 1.5
  albedo: 0.6
  texture_seed: 0
  turntable_texture: speckle
  targets:
    dictionary: DICT_APRILTAG_36h11
    markers:
    - id: 0
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 52.0
      - 0.0
      rotation_deg: 90.0
    - id: 1
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 26.0
      - 45.033
      rotation_deg: 150.0
    - id: 2
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -26.0
      - 45.033
      rotation_deg: 210.0
    - id: 3
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -52.0
      - 0.0
      rotation_deg: 270.0
    - id: 4
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -26.0
      - -45.033
      rotation_deg: 330.0
    - id: 5
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 26.0
      - -45.033
      rotation_deg: 30.0
    bars:
    - name: a0-3
      from: 0
      to: 3
    - name: a1-4
      from: 1
      to: 4
    - name: a2-5
      from: 2
      to: 5
    - name: c0-1
      from: 0
      to: 1
    - name: c2-3
      from: 2
      to: 3
    - name: c4-5
      from: 4
      to: 5
    reference: a0-3
- label: dragonfly-paper
  type: dragonfly
  body_color:
  - 0.1
  - 0.26
  - 0.16
  body_contrast: 1.0
  wing_opacity: 0.25
  marker_distance_mm: 42
  marker_size_mm: 14
  texture: speckle
  texture_contrast: 0.8
  texture_scale_mm: 1.5
  texture_seed: 0
  turntable_texture: speckle
- label: stepped-block
  type: mesh
  mesh: /work/main/scenes/meshes/stepped-block.ply
  surface: procedural
  texture: speckle
  texture_contrast: 0.8
  texture_scale_mm: 1.5
  albedo: 0.6
  texture_seed: 0
  turntable_texture: speckle
  targets:
    dictionary: DICT_APRILTAG_36h11
    markers:
    - id: 0
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 52.0
      - 0.0
      rotation_deg: 90.0
    - id: 1
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 26.0
      - 45.033
      rotation_deg: 150.0
    - id: 2
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -26.0
      - 45.033
      rotation_deg: 210.0
    - id: 3
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -52.0
      - 0.0
      rotation_deg: 270.0
    - id: 4
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -26.0
      - -45.033
      rotation_deg: 330.0
    - id: 5
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 26.0
      - -45.033
      rotation_deg: 30.0
    bars:
    - name: a0-3
      from: 0
      to: 3
    - name: a1-4
      from: 1
      to: 4
    - name: a2-5
      from: 2
      to: 5
    - name: c0-1
      from: 0
      to: 1
    - name: c2-3
      from: 2
      to: 3
    - name: c4-5
      from: 4
      to: 5
    reference: a0-3
- label: cylinder
  type: mesh
  mesh: /work/main/scenes/meshes/cylinder.ply
  surface: procedural
  texture: speckle
  texture_contrast: 0.8
  texture_scale_mm: 1.5
  albedo: 0.6
  texture_seed: 0
  turntable_texture: speckle
  targets:
    dictionary: DICT_APRILTAG_36h11
    markers:
    - id: 0
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 52.0
      - 0.0
      rotation_deg: 90.0
    - id: 1
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 26.0
      - 45.033
      rotation_deg: 150.0
    - id: 2
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -26.0
      - 45.033
      rotation_deg: 210.0
    - id: 3
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -52.0
      - 0.0
      rotation_deg: 270.0
    - id: 4
      size_mm: 10.0
      'on': turntable
      at_mm:
      - -26.0
      - -45.033
      rotation_deg: 330.0
    - id: 5
      size_mm: 10.0
      'on': turntable
      at_mm:
      - 26.0
      - -45.033
      rotation_deg: 30.0
    bars:
    - name: a0-3
      from: 0
      to: 3
    - name: a1-4
      from: 1
      to: 4
    - name: a2-5
      from: 2
      to: 5
    - name: c0-1
      from: 0
      to: 1
    - name: c2-3
      from: 2
      to: 3
    - name: c4-5
      from: 4
      to: 5
    reference: a0-3
capture:
  angle_step: 9
  resolution:
  - 1024
  - 768
  spp: 8
preprocess:
- op: clahe
  clip_limit:
  - 1.0
  - 2.0
  - 4.0
reconstruction:
  matcher: sequential
  overlap: 3
seeds:
- 0
