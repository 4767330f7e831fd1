# The paper rig: a documented guess at the set-up of the study this harness replays (seed 001,
# Sec. III.A-D): "an industrial standard machine vision camera and a servomotor-operated
# turntable", "diffuse illumination ... by bouncing the light from a LED bicycle torch off a
# white paper backdrop encasing the automated rig on three sides", and "a 3D-printed cuboid".
# Nothing here was measured on that rig; each value says what it stands for. Override any of
# them in a sweep's capture: or scene: (a sweep's own keys win, then this file's, then the
# scene file's).
description: the paper's turntable rig, as far as its text describes it (a documented guess)
capture:
  resolution: [2048, 1536]
  # A 3.2-megapixel 1/1.8-inch machine-vision sensor (3.45 um pixels: 7.07 x 5.30 mm) behind a
  # 12 mm fixed-focus C-mount lens: a 32.8-degree field of view at 230 mm, focused on the
  # turntable axis and stopped down to f/8, so the cuboid's near and far edges are slightly soft.
  sensor_width_mm: 7.07
  focal_length_mm: 12.0
  f_number: 8.0
  # A 12 mm machine-vision lens: a few percent of barrel distortion at the corners, with small
  # higher-order and decentring terms that COLMAP's SIMPLE_RADIAL model cannot absorb.
  k1: -0.06
  k2: 0.01
  p1: 0.0005
  p2: -0.0003
  # Natural (cos^4) and lens vignetting, and the lateral colour of an inexpensive lens.
  cos4_falloff: true
  vignetting: 0.2
  chromatic_aberration: 0.0005
  # A colour sensor (Bayer filter, demosaiced) streaming MJPEG, as USB cameras do at this size.
  bayer: true
  jpeg_quality: 90
  # Auto exposure and auto white balance, which move a little from view to view.
  exposure_drift: 0.03
  white_balance_drift: 0.02
  # 3.45 um pixels hold about 10,500 electrons; read noise about 1 % of full scale.
  full_well: 10500
  noise: 0.01
  # The servomotor stops for each photograph (the paper's capture mode); a 20 ms exposure. Set
  # turntable_dps to study continuous rotation.
  shutter_s: 0.02
  # The torch bounced off the backdrop: broad light from both sides (two soft boxes) and a
  # little from the camera's side.
  softboxes: 0.6
  lamp: 0.35
  # Each soft box sampled twice a pixel sample (stratified; the lamp once, exactly), all lights
  # in one render: on the backdrop at 512 x 384, 16 spp, a grain of 0.41 % of full scale rms
  # against the sensor's 1.13 % there (read 1 %, shot at the backdrop's 30 %): the two together
  # are 6 % noisier than the sensor alone (4 samples: 0.28 %, +3 %, at 1.5 times the render's
  # cost). benchmarks/rig.py measures it (issue 31).
  light_samples: 2
scene:
  # Every subject's surface under a satin coat: PLA's sheen on the cuboid, the dragonfly's
  # cuticle.
  material: plastic
  roughness: 0.3
subjects:
  cuboid:
    # Printed in one colour, 0.2 mm layers: layer lines on the walls, infill lines on top,
    # faint print defects; no speckle.
    texture: printed
    layer_mm: 0.2
    albedo: 0.55
