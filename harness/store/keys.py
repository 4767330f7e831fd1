"""Every cache key and the version it carries, in one place.

A key is the hash of everything an artifact depends on; its version is bumped with any change
to the code that makes the artifact, so older artifacts are never taken for new ones. The
functions here take plain values (the callers gather them: a subject's version, Mitsuba's), so
the recipe of each key reads in one place and nothing here imports the pipeline. The golden
table's pinned keys (tests/test_golden.py, tests/test_cache.py) prove a refactor changed none.
"""

from __future__ import annotations

from typing import Any

from harness.options import stable_hash

#: The Mitsuba scene the rig builds from a subject and the optics.
RENDERER_VERSION = 5
#: How a rig with area lights (soft boxes) is rendered: 2 = every light in one render with its
#: own samples (harness.render.lights); 1, never keyed, was one render per light, summed. A
#: lamp-only rig renders as it always did, and its keys do not name this.
AREA_LIGHTS_VERSION = 2
#: The sensor model applied to a render (distortion, noise, Bayer, JPEG, drift).
SENSOR_MODEL_VERSION = 3
#: How a folder of photographs becomes a capture.
PHOTO_CAPTURE_VERSION = 1
#: SIFT features of one image, and the matches of one pair (pycolmap's version is keyed too).
FEATURES_VERSION = 2
MATCHES_VERSION = 2
#: A model's dense cloud.
DENSE_VERSION = 1
#: The coded-target detector: a capture's detections file from another version is detected again.
TARGET_DETECTOR_VERSION = 2


def render_key(scene: Any, subject_version: int, optics: dict, mitsuba_version: str, code: str) -> str:
    """A render: the subject's options (``scene``, its hash form) and VERSION, the optics (the
    capture options the renderer reads), Mitsuba's version and the code path it runs."""
    return stable_hash({"scene": scene, "subject_version": subject_version, "optics": optics,
                        "mitsuba": mitsuba_version, "renderer": RENDERER_VERSION, "code": code})


def rendered_capture_key(render: str, capture: Any, seed: int) -> str:
    """A rendered capture: its render, every capture option (the sensor's included) and the seed."""
    return stable_hash({"render": render, "capture": capture, "seed": seed, "sensor_model": SENSOR_MODEL_VERSION})


def photo_capture_key(photos: list[tuple[str, str]], folder_step: float, dictionary: str | None, angle_step: float,
                      angles: str | None = None, subsample: Any = None) -> str:
    """A capture of photographs: which ones by content (name, SHA-256), the folder's angle step,
    the targets' dictionary, the sweep's angle step and, for an irregular ring, the angles
    file's content and the subsample."""
    key: dict[str, Any] = {"photos": photos, "folder_step": folder_step, "dictionary": dictionary,
                           "angle_step": angle_step, "photo_capture": PHOTO_CAPTURE_VERSION}
    if angles is not None:
        key.update(angles=angles, subsample=subsample)
    return stable_hash(key)


def sensor_view_key(render: str, capture: Any, noise: int, angle: float) -> str:
    """One view of a rendered capture after the sensor model: its render, every capture option
    but the angle step (``capture``), the noise seed and the turntable angle. Noise is seeded by
    the angle, so a view at 6 degrees is the same photograph in a 3- and a 6-degree capture."""
    return stable_hash({"render": render, "capture": capture, "noise": noise, "angle_mdeg": round(angle * 1000),
                        "sensor_model": SENSOR_MODEL_VERSION}, length=20)


def preprocess_key(capture: str, steps: Any) -> str:
    """A capture after a preprocessing chain."""
    return stable_hash({"capture": capture, "steps": steps})


def feature_key(image_digest: str, extraction: dict, pycolmap_version: str) -> str:
    return stable_hash({"image": image_digest, "extraction": extraction, "pycolmap": pycolmap_version,
                        "v": FEATURES_VERSION}, length=20)


def match_key(feature_a: str, feature_b: str, matching: dict, pycolmap_version: str) -> str:
    return stable_hash({"a": feature_a, "b": feature_b, "matching": matching, "pycolmap": pycolmap_version,
                        "v": MATCHES_VERSION}, length=20)


def dense_key(model: dict[str, str], images: str, options: Any, backend: str, opencv_version: str) -> str:
    """A dense cloud: the model's files by content, its images' key, the dense options (JSON
    form), the back end and OpenCV's version."""
    return stable_hash({"model": model, "images": images, "options": options, "backend": backend,
                        "opencv": opencv_version, "v": DENSE_VERSION}, length=20)
