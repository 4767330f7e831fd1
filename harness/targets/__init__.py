"""Coded targets and scale bars: their file (:mod:`~harness.targets.spec`), printed geometry
(:mod:`~harness.targets.markers`), detection (:mod:`~harness.targets.detect`),
triangulation and bar lengths (:mod:`~harness.targets.triangulate`) and the printable sheet
(:mod:`~harness.targets.sheet`).

Layer 3: imports the foundation, :mod:`harness.store` and :mod:`harness.truth`.
"""
