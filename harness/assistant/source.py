"""Where the assistant's frames come from: a camera index, a video file or a folder of
images, in order, each checked before it is decoded (a truncated or oversized frame is a
row of its own, never kept).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from harness.errors import ConfigError

# --------------------------------------------------------------------------------------------
# Sources


@dataclass
class Frame:
    index: int
    time_s: float
    image: np.ndarray | None  # BGR uint8, full resolution (None: the frame did not decode)
    #: Why the frame cannot be used (a truncated file): it is flagged, never kept.
    damaged: str = ""


def check_frames(files: list[Path]) -> None:
    """Refuse (ConfigError, every bad file named) a folder of frames holding a file that is not
    an image or whose header declares a decompression bomb (more pixels than Pillow's limit),
    from the headers alone, before any output folder is made."""
    import warnings

    from PIL import Image

    problems = []
    for path in files:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", Image.DecompressionBombWarning)
                with Image.open(path) as im:
                    w, h = im.size
        except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
            problems.append(f"{path}: refused as a decompression bomb ({exc}); a frame is at most "
                            f"{Image.MAX_IMAGE_PIXELS} pixels")
        except Exception as exc:  # Pillow raises OSError, SyntaxError, ValueError by format
            problems.append(f"{path}: not an image ({type(exc).__name__}: {str(exc)[:100]})")
        else:
            if w * h == 0:
                problems.append(f"{path}: an image of no pixels")
    if problems:
        raise ConfigError(problems)


def frame_damage(path: Path) -> str:
    """Why a frame's file does not decode completely ('' when it does): Pillow decodes every
    byte, where OpenCV reads a truncated JPEG with only a warning from libjpeg."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            im.load()
    except Exception as exc:
        return f"damaged frame ({type(exc).__name__}: {str(exc)[:80]})"
    return ""


class Source:
    """Frames in order from a camera index, a video file or a folder of images (one code path:
    a camera is a source that does not end by itself)."""

    def __init__(self, spec: str, fps: float | None = None, settings: dict | None = None):
        self.spec = spec
        self.settings = {"requested": dict(settings or {}), "accepted": {}}
        self.kind = "folder" if Path(spec).is_dir() else "video" if Path(spec).is_file() else \
            "camera" if spec.isdigit() else None
        if self.kind is None:
            raise ConfigError([f"{spec}: not a camera index, a video file or a folder of frames"])
        self.files: list[Path] = []
        self.cap = None
        if self.kind == "folder":
            from harness.analysis.advise import list_images

            self.files = list_images(Path(spec))
            check_frames(self.files)
            self.fps = fps
        else:
            self.cap = cv2.VideoCapture(int(spec) if self.kind == "camera" else spec)
            if not self.cap.isOpened():
                raise ConfigError([f"{spec}: cannot be opened as a {self.kind}"])
            self._apply(settings or {})
            reported = self.cap.get(cv2.CAP_PROP_FPS)
            self.fps = fps or (reported if reported and reported > 0 else None)

    def _apply(self, settings: dict) -> None:
        props = {"exposure": cv2.CAP_PROP_EXPOSURE, "gain": cv2.CAP_PROP_GAIN,
                 "white_balance": cv2.CAP_PROP_WB_TEMPERATURE}
        for name, value in settings.items():
            if value is None:
                continue
            if name == "white_balance":
                self.cap.set(cv2.CAP_PROP_AUTO_WB, 0)
            ok = self.cap.set(props[name], float(value))
            self.settings["accepted"][name] = self.cap.get(props[name]) if ok else None

    def __iter__(self) -> Iterator[Frame]:
        t0 = time.perf_counter()
        if self.kind == "folder":
            for i, path in enumerate(self.files):
                t = i / self.fps if self.fps else float(i)
                why = frame_damage(path)
                image = None if why else cv2.imread(str(path), cv2.IMREAD_COLOR)
                if image is None:
                    yield Frame(i, t, None, why or "damaged frame (OpenCV cannot decode it)")
                    continue
                yield Frame(i, t, image)
            return
        i = 0
        while True:
            ok, image = self.cap.read()
            if not ok:
                return
            t = i / self.fps if self.kind == "video" and self.fps else time.perf_counter() - t0
            yield Frame(i, t, image)
            i += 1

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()
