"""Making and reading render folders: the Mitsuba rig (:mod:`~harness.render.rig`, its variant in
:mod:`~harness.render.variant`), the sensor model (:mod:`~harness.render.sensor`), captures and
photograph sets (:mod:`~harness.render.capture`), a folder's contents
(:mod:`~harness.render.folder`) and its exact reconstruction (:mod:`~harness.render.truthmodel`,
:mod:`~harness.render.groundtruth`).

Layer 5: imports everything below it, never the pipeline.
"""
