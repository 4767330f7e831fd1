"""Views shared between captures: a view after the sensor model is made once and hard-linked
into every capture that holds it (``<cache>/views/<key>/``: its image and labels and their
SHA-256, sealed). Noise and drift are seeded by the turntable angle, so an angle sweep's coarser
captures are subsets of its finest; :func:`harness.store.keys.sensor_view_key` names a view by
its render, its capture options but the angle step, its noise seed and its angle."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from harness.errors import CacheCorrupt
from harness.store.layout import IMAGES, LABELS

logger = logging.getLogger(__name__)


def link_or_copy(source: Path, target: Path) -> None:
    """``target`` as a hard link of ``source`` (the same bytes, stored once), or a copy where the
    file system has no links."""
    import os
    import shutil

    target.unlink(missing_ok=True)
    try:
        os.link(source, target)
    except OSError:
        shutil.copyfile(source, target)


#: A view's files in its ``cache/views`` entry, and where each lies in a capture.
VIEW_FILES = (("image.png", IMAGES), ("labels.png", LABELS))


def shared_view(cache: Path, key: str, folder: Path, name: str) -> bool:
    """Link view ``key``'s image and labels, made by another capture, into ``folder`` as
    ``name``; False (and a damaged entry removed) when there is none whole: each file must have
    the SHA-256 its sealed ``entry.json`` records."""
    import shutil

    from harness.errors import ConfigError
    from harness.store.integrity import read_sealed_json, sha256_file
    from harness.userfiles import regular_file

    entry = Path(cache) / "views" / key
    if not (entry / "entry.json").exists():
        return False
    try:
        for file in ("entry.json", *(f for f, _ in VIEW_FILES)):  # a FIFO in a shared cache would block the read
            regular_file(entry / file, "a shared view's file")
        sums = read_sealed_json(entry / "entry.json")
        for file, _ in VIEW_FILES:
            if sha256_file(entry / file) != sums.get(file):
                raise CacheCorrupt(entry / file, "checksum mismatch")
    except FileNotFoundError:
        return False
    except (CacheCorrupt, ConfigError, OSError) as exc:
        logger.warning("discarding a damaged view: %s", exc)
        shutil.rmtree(entry, ignore_errors=True)
        return False
    for file, sub in VIEW_FILES:
        link_or_copy(entry / file, folder / sub / name)
    return True


def share_view(cache: Path, key: str, folder: Path, name: str) -> None:
    """Offer the view just made in ``folder`` to later captures: ``cache/views/<key>`` holds hard
    links to its image and labels and their SHA-256, sealed, and appears whole or not at all
    (made aside, then renamed). A failure here costs only the sharing."""
    import shutil

    from harness.store.integrity import sha256_file, write_sealed_json

    entry = Path(cache) / "views" / key
    if entry.exists():
        return
    tmp = entry.parent / f".{key}.{os.getpid()}.tmp"
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        sums = {}
        for file, sub in VIEW_FILES:
            link_or_copy(folder / sub / name, tmp / file)
            sums[file] = sha256_file(tmp / file)
        write_sealed_json(tmp / "entry.json", sums)
        os.rename(tmp, entry)  # fails where another capture shared the view first: theirs stands
    except OSError as exc:
        logger.debug("view %s not shared: %s", key, exc)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
