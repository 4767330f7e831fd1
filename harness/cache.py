"""Content-addressed stage cache: SIFT features per image, matches per image pair, and locks.

Renders, captures and preprocessed image sets are cached by :mod:`harness.capture` and
:mod:`harness.sweep` under keys hashed from their options. This module adds the two
reconstruction stages:

* ``features/<key>.npz``: keypoints and descriptors of one image, keyed by the hash of the
  image file's bytes, the extraction options and the pycolmap version;
* ``matches/<key>.pkl``: putative matches and the verified two-view geometry of one ordered
  image pair, keyed by both images' feature keys, the matching and verification options, the
  camera model, the RANSAC seed and the pycolmap version.

Keys hash content and options only, never source code, so an unrelated code edit keeps the
cache (unlike ``joblib.Memory``); a change that alters what a stage computes must bump its
``*_VERSION`` constant. Writes are atomic (temporary file, then rename), so a process killed
mid-write leaves no torn entry, and :func:`lock` serialises processes that would compute the
same artifact.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import pickle
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .config import stable_hash

FEATURES_VERSION = 1
MATCHES_VERSION = 1
#: Cache folders, in pipeline order, as ``harness cache info`` lists them.
KINDS = ("renders", "captures", "preprocessed", "features", "matches", "locks")


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex, first 16 characters)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def feature_key(image_digest: str, extraction: dict, pycolmap_version: str) -> str:
    return stable_hash({"image": image_digest, "extraction": extraction, "pycolmap": pycolmap_version,
                        "v": FEATURES_VERSION}, length=20)


def match_key(feature_a: str, feature_b: str, matching: dict, pycolmap_version: str) -> str:
    return stable_hash({"a": feature_a, "b": feature_b, "matching": matching, "pycolmap": pycolmap_version,
                        "v": MATCHES_VERSION}, length=20)


def _atomic_bytes(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class StageCache:
    """Features and matches under ``root`` (the sweep's cache folder)."""

    def __init__(self, root: Path):
        self.root = Path(root)

    def feature_path(self, key: str) -> Path:
        return self.root / "features" / key[:2] / f"{key}.npz"

    def match_path(self, key: str) -> Path:
        return self.root / "matches" / key[:2] / f"{key}.pkl"

    def get_features(self, key: str):
        """``(keypoints float32 (n, k), descriptors uint8 (n, d), descriptor type name)`` or None."""
        p = self.feature_path(key)
        if not p.exists():
            return None
        with np.load(p) as z:
            return z["keypoints"], z["descriptors"], str(z["type"])

    def put_features(self, key: str, keypoints: np.ndarray, descriptors: np.ndarray, kind: str) -> None:
        _atomic_bytes(self.feature_path(key), lambda f: np.savez(
            f, keypoints=np.asarray(keypoints, np.float32), descriptors=np.asarray(descriptors, np.uint8),
            type=np.array(kind)))

    def get_matches(self, key: str):
        """``(matches uint32 (m, 2) or None, TwoViewGeometry or None)``, or None when not cached."""
        p = self.match_path(key)
        if not p.exists():
            return None
        with open(p, "rb") as f:
            return pickle.load(f)  # our own cache, written by put_matches

    def put_matches(self, key: str, matches, geometry) -> None:
        _atomic_bytes(self.match_path(key), lambda f: pickle.dump((matches, geometry), f))

    @contextlib.contextmanager
    def locks(self, kind: str, keys):
        """Hold the locks of several artifacts, taken in sorted order so that two processes
        wanting overlapping sets cannot deadlock."""
        with contextlib.ExitStack() as stack:
            for key in sorted(set(keys)):
                stack.enter_context(artifact_lock(self.root, kind, key))
            yield


@contextlib.contextmanager
def lock(path: Path, blocking: bool = True):
    """An exclusive ``flock`` on ``path`` for the duration of the block.

    The kernel drops the lock when its process dies (kill -9 included), so a crashed run never
    leaves a stale lock. Raises ``BlockingIOError`` when ``blocking`` is False and it is held.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def artifact_lock(cache: Path, kind: str, key: str):
    """Lock that one process holds while it computes the artifact ``kind/key``."""
    return lock(Path(cache) / "locks" / kind / key[:2] / f"{key}.lock")


def info(cache: Path) -> list[dict]:
    """Entries and bytes per cache folder."""
    cache = Path(cache)
    rows = []
    for kind in KINDS:
        folder = cache / kind
        n = size = 0
        if folder.exists():
            depth = 2 if kind in ("features", "matches", "locks") else 1
            for p in folder.rglob("*"):
                if p.is_file():
                    size += p.stat().st_size
                    if len(p.relative_to(folder).parts) == depth and not p.name.startswith("."):
                        n += 1
            if depth == 1:
                n = sum(1 for p in folder.iterdir() if p.is_dir())
        rows.append({"kind": kind, "entries": n, "bytes": size})
    return rows


def clear(cache: Path, kinds=KINDS) -> int:
    """Delete the given cache folders; return the bytes freed."""
    freed = 0
    for row in info(cache):
        if row["kind"] in kinds:
            freed += row["bytes"]
            shutil.rmtree(Path(cache) / row["kind"], ignore_errors=True)
    return freed
