"""Files that cannot execute and say when they are damaged.

Caches and results may sit on a file system that others can write (a Dask cluster's shared
disk), so nothing here is ever loaded in a form that can run code: arrays are ``.npz`` read with
``allow_pickle=False``, records are JSON. Every entry carries a SHA-256 of its content, written
with it and checked on read, so a torn, truncated or edited entry is detected
(:class:`~harness.errors.CacheCorrupt`) and recomputed instead of silently used.

* :func:`save_npz` / :func:`load_npz`: arrays with their checksum inside the archive;
* :func:`write_manifest` / :func:`verify_manifest`: a folder of files (a capture, a
  preprocessed image set) with ``manifest.json`` listing each file's size and SHA-256; the
  manifest is written last, so its presence marks the folder complete;
* :func:`write_sealed_json` / :func:`read_sealed_json`: a JSON object with its own checksum.

A checksum protects against accidents (a full disk, a killed copy, a stray edit), not against
a writer who recomputes it; what protects against that is that no entry can execute.
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from harness.errors import CacheCorrupt

CHECKSUM_KEY = "__sha256__"
#: No entry harness writes inflates to more (an 8192 x 8192 view's positions are 0.8 GB).
MAX_ARCHIVE_BYTES = 4 << 30
MANIFEST = "manifest.json"


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def content_digest(path) -> str:
    """A file's SHA-256 (16 hex digits), read again only when its size or modification time
    changes (so a sweep that keys many cells by one folder of photographs reads each once)."""
    st = Path(path).stat()
    return _content_digest(str(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=4096)
def _content_digest(path: str, size: int, mtime_ns: int) -> str:
    return sha256_file(Path(path))[:16]


def folder_digest(folder, files=None) -> list[list[str]]:
    """``[[name, digest], ...]`` of a folder's regular files (or of ``files`` in it), by name:
    what a folder of photographs or a COLMAP model holds, wherever it lies."""
    folder = Path(folder)
    paths = sorted(files if files is not None else (p for p in folder.iterdir() if p.is_file()),
                   key=lambda p: p.name)
    return [[p.name, content_digest(p)] for p in paths]


def _array_digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` so that readers see the old file or the new one, never a torn one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; caches are meant to be shared
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        # The errno stays (a full disk is still told from a bad path); the message gains the file.
        raise OSError(exc.errno, f"{exc.strerror} (writing {path})") from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_image(path: Path, image: np.ndarray) -> None:
    """``cv2.imwrite`` that raises OSError instead of returning False (a full disk, a bad path)."""
    import cv2

    if not cv2.imwrite(str(path), image):
        raise OSError(f"cannot write image {path}")


def save_npz(path: Path, compress: bool = False, **arrays) -> None:
    """Write ``arrays`` (numeric or fixed-width string arrays only) with their checksum, atomically."""
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    for k, a in arrays.items():
        if a.dtype.hasobject:
            raise TypeError(f"{k}: object arrays would need pickle; store numbers or strings")
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buf, **arrays, **{CHECKSUM_KEY: np.array(_array_digest(arrays))})
    atomic_write_bytes(path, buf.getvalue())


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Read an archive written by :func:`save_npz`; raise CacheCorrupt unless it is whole."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:  # a zip bomb is refused before it is inflated
            declared = sum(i.file_size for i in zf.infolist())
        if declared > MAX_ARCHIVE_BYTES:
            raise CacheCorrupt(path, f"declares {declared} bytes of arrays, over {MAX_ARCHIVE_BYTES}")
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (FileNotFoundError, CacheCorrupt):
        raise
    except Exception as exc:  # zipfile and numpy raise a dozen types on damaged bytes (fuzz-tested)
        raise CacheCorrupt(path, f"unreadable archive ({type(exc).__name__}: {exc})") from None
    stored = arrays.pop(CHECKSUM_KEY, None)
    if stored is None:
        raise CacheCorrupt(path, "no checksum (not written by this harness version)")
    if str(stored) != _array_digest(arrays):
        raise CacheCorrupt(path, "checksum mismatch: the content changed after it was written")
    return arrays


def write_manifest(folder: Path, extra: dict | None = None) -> Path:
    """List every file under ``folder`` (but the manifest) with size and SHA-256, atomically."""
    folder = Path(folder)
    files = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_file() and rel != MANIFEST and not p.name.startswith("."):
            files[rel] = {"bytes": p.stat().st_size, "sha256": sha256_file(p)}
    body = {"files": files, **(extra or {})}
    write_sealed_json(folder / MANIFEST, body)
    return folder / MANIFEST


def verify_manifest(folder: Path, check_content: bool = True) -> list[str]:
    """Problems with ``folder`` against its manifest (empty when whole): missing manifest, a
    listed file missing or of another size or content. Unlisted extra files are ignored."""
    folder = Path(folder)
    try:
        body = read_sealed_json(folder / MANIFEST)
    except FileNotFoundError:
        return [f"{folder}: incomplete (no {MANIFEST})"]
    except CacheCorrupt as exc:
        return [str(exc)]
    problems = []
    files = body.get("files")
    if not isinstance(files, dict):
        return [f"{folder / MANIFEST}: no file list"]
    for rel, want in files.items():
        p = folder / rel
        try:
            size = p.stat().st_size
        except FileNotFoundError:
            problems.append(f"{p}: missing")
            continue
        if size != want.get("bytes"):
            problems.append(f"{p}: {size} bytes, {want.get('bytes')} written")
        elif check_content and sha256_file(p) != want.get("sha256"):
            problems.append(f"{p}: checksum mismatch")
    return problems


def is_complete(folder: Path) -> bool:
    """Whether ``folder`` has its manifest (cheap; :func:`verify_manifest` checks the content)."""
    return (Path(folder) / MANIFEST).is_file()


def _canonical(obj) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str).encode()


def write_sealed_json(path: Path, obj: dict, indent: int | None = 1) -> None:
    """Write a JSON object with a ``"sha256"`` of its other keys, atomically."""
    if "sha256" in obj:
        raise ValueError("'sha256' is reserved for the checksum")
    sealed = {**obj, "sha256": hashlib.sha256(_canonical(obj)).hexdigest()}
    atomic_write_bytes(Path(path), json.dumps(sealed, indent=indent, allow_nan=False, default=str).encode())


def read_sealed_json(path: Path) -> dict:
    """Read a file written by :func:`write_sealed_json`; raise CacheCorrupt unless it is whole."""
    path = Path(path)
    raw = path.read_bytes()  # FileNotFoundError passes through: absent is not corrupt
    try:
        obj = json.loads(raw.decode("utf-8"))
    except Exception as exc:  # bad UTF-8, bad JSON, JSON nested past the recursion limit
        raise CacheCorrupt(path, f"not JSON ({type(exc).__name__}: {str(exc)[:80]})") from None
    if not isinstance(obj, dict) or not isinstance(obj.get("sha256"), str):
        raise CacheCorrupt(path, "no checksum")
    stored = obj.pop("sha256")
    if hashlib.sha256(_canonical(obj)).hexdigest() != stored:
        raise CacheCorrupt(path, "checksum mismatch: the content changed after it was written")
    return obj
