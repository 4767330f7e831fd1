"""Sweep files: the strict parser (:mod:`~harness.sweep.parser`), cross-section checks
(:mod:`~harness.sweep.checks`), the grid (:mod:`~harness.sweep.grid`), ``--set`` overrides
(:mod:`~harness.sweep.overrides`) and presets (:mod:`~harness.sweep.presets`).

Layer 7: imports everything below it; nothing here runs a cell.
"""
