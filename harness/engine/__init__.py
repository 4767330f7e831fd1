"""Running a sweep: one cell's stages (:mod:`~harness.engine.cell`), the scheduler with its
in-process, subprocess and Dask launchers (:mod:`~harness.engine.schedule`), the child entry
point (:mod:`~harness.engine.worker`) and the results table (:mod:`~harness.engine.results`).

Layer 8.
"""
