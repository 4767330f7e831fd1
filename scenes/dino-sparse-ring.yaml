# Middlebury's dinoSparseRing (photos/dinoSparseRing, with its attribution): 16 real photographs of
# an untextured ceramic dinosaur on a ring of calibrated cameras, in no declared turntable order
# (no angle_step: every photograph, matched exhaustively), measured against the calibration
# (truth/, a COLMAP text model in metres, made with `harness truth middlebury`).
type: photos
images: photos/dinoSparseRing
truth: {model: photos/dinoSparseRing/truth, units: m}
