"""Content-addressed stage cache: SIFT features per image, matches per image pair, and locks.

Renders, captures and preprocessed image sets are cached by :mod:`harness.render.capture` and
:mod:`harness.sweep` under keys hashed from their options. This module adds the two
reconstruction stages:

* ``features/<key>.npz``: keypoints and descriptors of one image, keyed by the hash of the
  image file's bytes, the extraction options and the pycolmap version;
* ``matches/<key>.npz``: putative matches and the verified two-view geometry of one ordered
  image pair, keyed by both images' feature keys, the matching and verification options, the
  camera model, the RANSAC seed and the pycolmap version.

The dense stage (:mod:`harness.pipeline.dense`) keeps its clouds here too (``dense/<key>.npz``, through
:meth:`StageCache.get` and :meth:`StageCache.put`). All are plain arrays read with ``allow_pickle=False`` and carry a checksum
(:mod:`harness.store.integrity`): nothing in the cache can execute, and an entry that fails its check
is deleted and recomputed, never used.

Keys hash content and options only, never source code, so an unrelated code edit keeps the
cache (unlike ``joblib.Memory``); a change that alters what a stage computes must bump its
``*_VERSION`` constant. Writes are atomic (temporary file, then rename), so a process killed
mid-write leaves no torn entry, and :func:`lock` serialises processes that would compute the
same artifact.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
from pathlib import Path

import numpy as np

from harness.errors import CacheCorrupt, ConfigError
from harness.store.integrity import load_npz, save_npz, sha256_file
from harness.store.layout import CACHE_KINDS, cache_entry
from harness.userfiles import read_bounded

logger = logging.getLogger(__name__)

# 2: sealed npz entries (checksummed, no pickle).
#: Cache folders, in pipeline order, as ``harness cache info`` lists them.
KINDS = CACHE_KINDS


_MATRICES = ("E", "F", "H")


def encode_matches(matches, geometry) -> dict[str, np.ndarray]:
    """Arrays that hold a pair's putative matches and pycolmap ``TwoViewGeometry`` exactly."""
    out = {"has_matches": np.array(matches is not None),
           "matches": np.zeros((0, 2), np.uint32) if matches is None else np.asarray(matches, np.uint32),
           "has_geometry": np.array(geometry is not None)}
    if geometry is not None:
        for name in ("camera1", "camera2"):
            cam = getattr(geometry, name)
            out[f"has_{name}"] = np.array(cam is not None)
            if cam is not None:
                out[f"{name}_model"] = np.array(cam.model.name)
                out[f"{name}_size"] = np.array([cam.camera_id, cam.width, cam.height], np.int64)
                out[f"{name}_params"] = np.asarray(cam.params, np.float64)
        out["config"] = np.array(int(geometry.config), np.int64)
        for m in _MATRICES:
            value = getattr(geometry, m)
            out[f"has_{m}"] = np.array(value is not None)
            out[m] = np.zeros((3, 3)) if value is None else np.asarray(value, np.float64)
        pose = geometry.cam2_from_cam1
        out["has_pose"] = np.array(pose is not None)
        out["pose_quat"] = np.zeros(4) if pose is None else np.asarray(pose.rotation.quat, np.float64)
        out["pose_translation"] = np.zeros(3) if pose is None else np.asarray(pose.translation, np.float64)
        out["inlier_matches"] = np.asarray(geometry.inlier_matches, np.uint32).reshape(-1, 2)
        out["tri_angle"] = np.array(float(geometry.tri_angle))
    return out


def decode_matches(z: dict[str, np.ndarray]):
    """Inverse of :func:`encode_matches`: ``(matches or None, TwoViewGeometry or None)``."""
    import pycolmap

    matches = z["matches"].astype(np.uint32).reshape(-1, 2) if bool(z["has_matches"]) else None
    if not bool(z["has_geometry"]):
        return matches, None
    g = pycolmap.TwoViewGeometry()
    g.config = int(z["config"])
    for m in _MATRICES:
        if bool(z[f"has_{m}"]):
            setattr(g, m, z[m].astype(np.float64).reshape(3, 3))
    if bool(z["has_pose"]):
        g.cam2_from_cam1 = pycolmap.Rigid3d(pycolmap.Rotation3d(z["pose_quat"].astype(np.float64)),
                                            z["pose_translation"].astype(np.float64))
    g.inlier_matches = z["inlier_matches"].astype(np.uint32).reshape(-1, 2)
    g.tri_angle = float(z["tri_angle"])
    for name in ("camera1", "camera2"):
        if bool(z.get(f"has_{name}", False)):
            model = str(z[f"{name}_model"])
            if model not in pycolmap.CameraModelId.__members__:
                raise ValueError(f"unknown camera model {model!r}")
            camera_id, width, height = (int(v) for v in z[f"{name}_size"])
            setattr(g, name, pycolmap.Camera(model=model, width=width, height=height,
                                             params=z[f"{name}_params"].astype(np.float64), camera_id=camera_id))
    return matches, g


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex, first 16 characters)."""
    return sha256_file(path)[:16]


class StageCache:
    """Features and matches under ``root`` (the sweep's cache folder)."""

    def __init__(self, root: Path):
        self.root = Path(root)

    def feature_path(self, key: str) -> Path:
        return cache_entry(self.root, "features", key)

    def match_path(self, key: str) -> Path:
        return cache_entry(self.root, "matches", key)

    def _read(self, path: Path) -> dict | None:
        """The entry's arrays, or None when absent or damaged (a damaged one is deleted, so
        whoever asked recomputes it)."""
        try:
            return load_npz(path)
        except FileNotFoundError:
            return None
        except CacheCorrupt as exc:
            logger.warning("discarding a damaged cache entry: %s", exc)
            path.unlink(missing_ok=True)
            return None

    def get_features(self, key: str):
        """``(keypoints float32 (n, k), descriptors uint8 (n, d), descriptor type name)`` or None."""
        import pycolmap

        z = self._read(self.feature_path(key))
        if z is None:
            return None
        kp, desc, kind = z.get("keypoints"), z.get("descriptors"), str(z.get("type"))
        if (kp is None or desc is None or kp.ndim != 2 or desc.ndim != 2 or len(kp) != len(desc)
                or kind not in pycolmap.FeatureExtractorType.__members__):
            logger.warning("discarding a malformed feature entry %s", self.feature_path(key))
            self.feature_path(key).unlink(missing_ok=True)
            return None
        return kp, desc, kind

    def put_features(self, key: str, keypoints: np.ndarray, descriptors: np.ndarray, kind: str) -> None:
        save_npz(self.feature_path(key), keypoints=np.asarray(keypoints, np.float32),
                 descriptors=np.asarray(descriptors, np.uint8), type=np.array(kind))

    def get(self, kind: str, key: str, decode):
        """``decode(arrays)`` of the ``kind`` entry ``key``, or None when it is absent, damaged
        or malformed (``decode`` raises KeyError, ValueError or TypeError); a bad entry is
        deleted, so whoever asked recomputes it."""
        path = cache_entry(self.root, kind, key)
        z = self._read(path)
        if z is None:
            return None
        try:
            return decode(z)
        except (KeyError, ValueError, TypeError) as exc:
            logger.warning("discarding a malformed %s entry %s: %s", kind, path, exc)
            path.unlink(missing_ok=True)
            return None

    def put(self, kind: str, key: str, arrays: dict[str, np.ndarray]) -> None:
        save_npz(cache_entry(self.root, kind, key), **arrays)

    def get_matches(self, key: str):
        """``(matches uint32 (m, 2) or None, TwoViewGeometry or None)``, or None when not cached."""
        return self.get("matches", key, decode_matches)

    def put_matches(self, key: str, matches, geometry) -> None:
        self.put("matches", key, encode_matches(matches, geometry))

    @contextlib.contextmanager
    def locks(self, kind: str, keys):
        """Hold the locks of several artifacts, taken in sorted order so that two processes
        wanting overlapping sets cannot deadlock."""
        with contextlib.ExitStack() as stack:
            for key in sorted(set(keys)):
                stack.enter_context(artifact_lock(self.root, kind, key))
            yield


class LockHeld(BlockingIOError):
    """Another process holds the lock (``owner``: its pid as it wrote it, or ``?``)."""

    def __init__(self, path: Path, owner: str):
        super().__init__(f"{path}: held by pid {owner}")
        self.path, self.owner = path, owner


@contextlib.contextmanager
def lock(path: Path, blocking: bool = True):
    """An exclusive lock on ``path`` for the duration of the block (``filelock``: ``flock`` on
    Linux and macOS, ``msvcrt`` locking on Windows).

    The operating system drops the lock when its process dies (kill -9 included), so a crashed
    run never leaves a stale lock. The holder's pid is written beside it (``<path>.owner``) for
    the message of :class:`LockHeld`, raised when ``blocking`` is False and the lock is held.
    """
    from filelock import FileLock, Timeout

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    held = FileLock(str(path), timeout=-1 if blocking else 0)
    owner = path.with_name(path.name + ".owner")
    try:
        held.acquire()
    except Timeout:
        try:  # someone else's folder: a regular file, a few bytes, never a FIFO's endless read
            who = read_bounded(owner, 64, "a lock's owner file").decode("ascii", "replace").strip() or "?"
        except (OSError, ConfigError):
            who = "?"
        raise LockHeld(path, who) from None
    try:
        with contextlib.suppress(OSError):
            owner.write_text(f"{os.getpid()}\n")
        yield
    finally:
        held.release()


def artifact_lock(cache: Path, kind: str, key: str):
    """Lock that one process holds while it computes the artifact ``kind/key``."""
    return lock(Path(cache) / "locks" / kind / key[:2] / f"{key}.lock")


def ensure_folder(cache: Path, kind: str, key: str, folder: Path, build):
    """Make sure the cached folder ``kind/key`` is whole; return None when it already was.

    A folder is whole when it matches its manifest (:func:`harness.store.integrity.verify_manifest`).
    Otherwise, under the artifact's lock, a damaged or half-written folder is deleted and
    ``build()`` (which must end by writing the manifest) remakes it; its value is returned. A
    folder another process finished while this one waited for the lock is returned as whole.
    """
    from harness.store.integrity import is_complete, verify_manifest

    folder = Path(folder)
    if is_complete(folder) and not verify_manifest(folder):
        return None
    with artifact_lock(cache, kind, key):
        if is_complete(folder):
            problems = verify_manifest(folder)
            if not problems:
                return None
            logger.warning("remaking a damaged %s entry: %s", kind, "; ".join(problems[:3]))
        shutil.rmtree(folder, ignore_errors=True)
        return build()


def _files(folder: Path):
    """The regular files under ``folder`` (links to folders are not followed), with their stat."""
    import stat

    for root, _, names in os.walk(folder):
        for name in names:
            p = Path(root) / name
            try:
                st = p.lstat()
            except FileNotFoundError:  # deleted meanwhile (another process clearing or healing)
                continue
            if stat.S_ISREG(st.st_mode):
                yield p, st


def info(cache: Path) -> list[dict]:
    """Entries and bytes per cache folder: ``bytes`` all its files' sizes, ``stored`` those of
    files not already counted under an earlier kind (a capture's images are hard links to its
    views, its positions to the renders: the same bytes, stored once), so the ``stored`` add up
    to what the cache takes on disk. Raises ConfigError unless harness made ``cache``."""
    from harness.store.layout import require

    cache = require(Path(cache), "cache")
    rows, seen = [], set()
    for kind in KINDS:
        folder = cache / kind
        n = size = stored = 0
        if folder.exists():
            depth = 2 if kind in ("features", "matches", "locks") else 1
            for p, st in _files(folder):
                size += st.st_size
                if (st.st_dev, st.st_ino) not in seen:
                    seen.add((st.st_dev, st.st_ino))
                    stored += st.st_size
                if len(p.relative_to(folder).parts) == depth and not p.name.startswith("."):
                    n += 1
            if depth == 1:
                n = sum(1 for p in folder.iterdir() if p.is_dir())
        rows.append({"kind": kind, "entries": n, "bytes": size, "stored": stored})
    return rows


def _freed_by_deleting(folders: list[Path]) -> int:
    """Bytes that deleting ``folders`` would give back: the files all of whose hard links lie in
    them (a view linked into a capture that stays frees nothing)."""
    links: dict[tuple[int, int], list] = {}
    for folder in folders:
        if folder.exists():
            for _, st in _files(folder):
                links.setdefault((st.st_dev, st.st_ino), [0, st.st_nlink, st.st_size])[0] += 1
    return sum(size for inside, nlink, size in links.values() if inside >= nlink)


def clear(cache: Path, kinds=KINDS) -> int:
    """Delete the given cache folders; return the bytes freed (of files with no hard link left
    elsewhere: clearing the captures alone keeps the views' bytes, which the views still hold).

    Only a folder harness marked as a stage cache is touched (ConfigError otherwise), and in it
    only the stage folders it names; the marker stays, so the folder remains a cache.
    """
    unknown = sorted(set(kinds) - set(KINDS))
    if unknown:
        raise ConfigError([f"--kind {', '.join(unknown)}: expected one of {', '.join(KINDS)}"])
    from harness.store.layout import require

    folders = [require(Path(cache), "cache") / kind for kind in KINDS if kind in kinds]
    linked = [f for f in folders if f.is_symlink()]
    if linked:  # deleting through a link would delete outside the folder harness marked
        raise ConfigError([f"{f}: is a link to {os.path.realpath(f)}; harness deletes only inside the cache it "
                           f"made: remove the link, or clear that folder yourself; nothing was deleted"
                           for f in linked])
    freed = _freed_by_deleting(folders)
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    return freed - _freed_by_deleting(folders)  # what was really deleted, not what was there
