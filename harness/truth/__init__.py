"""Ground truth that does not come from a render: calibrated cameras (a truth model, Middlebury's
parameter files) and accuracy against them and a scan.

Layer 2: imports the foundation and :mod:`harness.store`.
"""
