# Six AprilTags printed around the turntable disc, 60 degrees apart on a 52 mm circle (clear of the cuboid's and the
# dragonfly's footprints; the disc widens to hold them), and the
# scale bars between opposite and neighbouring ones. Rendered scenes place them where `on` and
# `at_mm` say; their bar lengths are left out here, so a rendered scene uses the exact ones
# (enter your calipers' numbers as length_mm for your own print).
dictionary: DICT_APRILTAG_36h11
markers:
  - {id: 0, size_mm: 10.0, on: turntable, at_mm: [52.000, 0.000], rotation_deg: 90}
  - {id: 1, size_mm: 10.0, on: turntable, at_mm: [26.000, 45.033], rotation_deg: 150}
  - {id: 2, size_mm: 10.0, on: turntable, at_mm: [-26.000, 45.033], rotation_deg: 210}
  - {id: 3, size_mm: 10.0, on: turntable, at_mm: [-52.000, 0.000], rotation_deg: 270}
  - {id: 4, size_mm: 10.0, on: turntable, at_mm: [-26.000, -45.033], rotation_deg: 330}
  - {id: 5, size_mm: 10.0, on: turntable, at_mm: [26.000, -45.033], rotation_deg: 30}
bars:
  - {name: a0-3, from: 0, to: 3}
  - {name: a1-4, from: 1, to: 4}
  - {name: a2-5, from: 2, to: 5}
  - {name: c0-1, from: 0, to: 1}
  - {name: c2-3, from: 2, to: 3}
  - {name: c4-5, from: 4, to: 5}
reference: a0-3
