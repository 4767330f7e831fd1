"""harness: photogrammetry image-preprocessing studies as reproducible experiments.

The stages (one module each) are chained by :mod:`harness.sweep`:

``config`` (sweep files) -> ``scene`` (Mitsuba renders and ground truth) -> ``capture``
(sensor model) -> ``preprocess`` (image ops) -> ``reconstruct`` (pycolmap) -> ``stats``
(feature / match statistics) -> ``measure`` (percent length error and accuracy).
"""

import logging

__version__ = "0.1.0"

logger = logging.getLogger("harness")
logger.addHandler(logging.NullHandler())
