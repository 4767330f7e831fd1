"""The one place that knows where every artifact lives on disk.

::

    <cache>/.harness.json                            marker: harness made this folder (a cache)
    <cache>/renders/<render key>/a<angle>.png|.npz   Mitsuba output per turntable angle
    <cache>/captures/<capture key>/                  a render folder: images/, labels/,
                                                     positions/, ground_truth.json, gt_model/,
                                                     manifest.json (checksums; written last)
    <cache>/views/<key>/image.png, labels.png, entry.json  one view after the sensor model (hard
                                                     links into the capture that made it), shared
                                                     by every capture holding that view
    <cache>/preprocessed/<key>/images/, manifest.json  a capture after the preprocessing chain
    <cache>/features|matches/<k[:2]>/<key>.npz       sealed SIFT features / matches (harness.store.cache)
    <results>/.harness.json                          marker: harness made this folder (results)
    <results>/sweep.yaml                             the sweep file as given, presets expanded
    <results>/resolved.json                          every cell's resolved configuration
    <results>/grid.json                              name, seeds, axes, zip groups: what analysis reads
    <results>/results.csv                            the tidy table, one row per cell and seed
    <results>/cells/<cell id>/                       database.db, sparse/, colmap.log,
                                                     provenance.json, record.json (sealed)

Cache keys are hashes of the options that produced an artifact (and the library versions that
affect it), so different settings never overwrite each other and equal settings share work.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

DEFAULT_RESULTS = Path("results")


def default_cache() -> Path:
    return Path(os.environ.get("HARNESS_CACHE", DEFAULT_RESULTS / ".cache"))


#: The stage cache's subfolders, one per kind of entry (``harness cache clear --kind``).
CACHE_KINDS = ("renders", "captures", "views", "preprocessed", "features", "matches", "dense", "locks")


def cache_entry(cache: Path, kind: str, key: str) -> Path:
    """A sealed feature or match entry: ``<cache>/<kind>/<key[:2]>/<key>.npz``."""
    return Path(cache) / kind / key[:2] / f"{key}.npz"


def render_file(folder: Path, angle: float, suffix: str) -> Path:
    """One rendered angle's file in a render folder: ``a0009.00000.png`` (radiance) or
    ``.npz`` (positions, labels and the PNG's checksum; written last, it marks the angle done)."""
    return Path(folder) / f"a{angle:010.5f}{suffix}"


#: A capture folder's (and a preprocessed folder's) images, one PNG per view.
IMAGES = "images"
#: A render folder's per-view part labels and ground-truth positions, beside its images.
LABELS, POSITIONS = "labels", "positions"


def images_dir(folder: Path) -> Path:
    """The images of a capture or preprocessed folder."""
    return Path(folder) / IMAGES


def view_name(i: int) -> str:
    """The file name of view ``i`` in a capture, a preprocessed set and the advisor's work."""
    return f"view_{i:03d}.png"


TABLE_FILE = "results.csv"
SWEEP_FILE = "sweep.yaml"
#: Written into a cell folder beside its model: which render folder the model was made from,
#: so ``harness measure`` can refuse to measure it against another scene.
PROVENANCE_FILE = "provenance.json"
#: The sweep's name, seeds, axes and zip groups, all that analysing its table needs (no subject).
GRID_FILE = "grid.json"


@dataclass(frozen=True)
class Layout:
    results: Path
    cache: Path

    def render_dir(self, key: str) -> Path:
        return self.cache / "renders" / key

    def capture_dir(self, key: str) -> Path:
        return self.cache / "captures" / key

    def preprocessed_dir(self, key: str) -> Path:
        return self.cache / "preprocessed" / key

    def cell_dir(self, cell_id: str) -> Path:
        return self.results / "cells" / cell_id

    @property
    def table(self) -> Path:
        return self.results / TABLE_FILE

    @property
    def sweep_file(self) -> Path:
        return self.results / SWEEP_FILE

    @property
    def resolved(self) -> Path:
        return self.results / "resolved.json"

    @property
    def grid(self) -> Path:
        return self.results / GRID_FILE


def figure_name(kind: str, *columns: str) -> str:
    """A figure's file stem: its kind and the table columns it plots, in letters, digits and
    ``_.+-`` only (a zip group's ``a | b`` becomes ``a+b``), so no name has spaces or ``|``."""
    import re

    return "_".join([kind] + [re.sub(r"[^A-Za-z0-9_.-]+", "+", c.replace(" | ", "+")) for c in columns])


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` so that readers see the old file or the new one, never a torn one."""
    from harness.store.integrity import atomic_write_bytes

    atomic_write_bytes(path, text.encode("utf-8"))


#: A text cell starting with one of these is a formula to a spreadsheet (CSV injection).
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_safe(value):
    """``value`` as a CSV cell a spreadsheet shows as text: a string that starts like a formula
    and is not a number gets a leading ``'`` (``=HYPERLINK(...)`` -> ``'=HYPERLINK(...)``);
    numbers (``-0.5``) and other values are unchanged."""
    if not isinstance(value, str) or not value.startswith(FORMULA_STARTS):
        return value
    try:
        float(value)
        return value
    except ValueError:
        return "'" + value


def write_csv(path: Path, table) -> None:
    """Write a DataFrame as CSV for people to open, atomically, every text cell
    :func:`spreadsheet_safe`."""
    import pandas as pd

    safe = table.copy()
    for column in safe.columns:
        if not pd.api.types.is_numeric_dtype(safe[column]) and not pd.api.types.is_bool_dtype(safe[column]):
            safe[column] = safe[column].map(spreadsheet_safe)
    atomic_write_text(path, safe.to_csv(index=False))


# --------------------------------------------------------------------------------------------
# Which folders are harness's: a marker file in each folder it made. Commands write into and
# delete from marked folders only, so a mistyped --out or --cache never touches a user's files.

MARKER = ".harness.json"
#: Kinds of folder harness makes, with what each holds.
FOLDER_KINDS = {"results": "a sweep's results", "cache": "a stage cache", "analysis": "an analysis",
                "figures": "figures", "advice": "the advisor's output", "capture": "the capture assistant's output",
                "photos": "photographs exported from renders"}


def folder_kind(folder: Path) -> str | None:
    """The kind recorded in ``folder``'s marker, or None when harness did not make it."""
    import json

    try:
        data = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    kind = data.get("kind") if isinstance(data, dict) else None
    return kind if kind in FOLDER_KINDS else None


def claim(folder: Path, kind: str, create: bool = True) -> Path:
    """Make sure harness may write into ``folder`` as a ``kind`` folder, and return it.

    A new or empty folder is created and marked; a folder harness marked with the same kind is
    accepted. Anything else (a file, a user's folder with files in it, a harness folder of
    another kind, a folder that cannot be written) raises ConfigError, before anything is written.
    ``create=False`` only checks (to check several folders before making any of them).
    """
    import json

    from harness._version import __version__
    from harness.errors import ConfigError

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ConfigError([f"{folder}: is a file; expected a folder for {FOLDER_KINDS[kind]}"])
    found = folder_kind(folder) if folder.is_dir() else None
    if found is not None and found != kind:
        raise ConfigError([f"{folder}: holds {FOLDER_KINDS[found]} (its {MARKER} says {found!r}), not "
                           f"{FOLDER_KINDS[kind]}; choose another folder"])
    if found is None and folder.is_dir() and any(folder.iterdir()):
        raise ConfigError([f"{folder}: exists and was not made by harness (no {MARKER}); harness writes only "
                           f"into folders it made. Give a new or empty folder, or, if harness did write "
                           f"it, add a {MARKER} containing {{\"kind\": \"{kind}\"}}"])
    if not create:
        parent = next((p for p in [folder, *folder.parents] if p.exists()), None)
        if parent is not None and not parent.is_dir():
            raise ConfigError([f"{folder}: a part of this path ({parent}) is a file, not a folder"])
        if parent is not None and not os.access(parent, os.W_OK | os.X_OK):
            read_only = hasattr(os, "statvfs") and os.statvfs(parent).f_flag & os.ST_RDONLY  # POSIX only
            why = "Read-only file system" if read_only else "Permission denied"
            raise ConfigError([f"{folder}: cannot write there ({why} at {parent}); choose a folder you can write"])
        return folder
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if found is None:
            atomic_write_text(folder / MARKER, json.dumps({"kind": kind, "harness": __version__}) + "\n")
        elif not os.access(folder, os.W_OK | os.X_OK):
            raise PermissionError(13, "Permission denied")
    except PermissionError as exc:
        raise ConfigError([f"{folder}: cannot write there ({exc.strerror}); choose a folder you can write"]) from None
    except NotADirectoryError:
        raise ConfigError([f"{folder}: a part of this path is a file, not a folder"]) from None
    except OSError as exc:
        raise ConfigError([f"{folder}: cannot create it ({exc.strerror})"]) from None
    return folder


def require(folder: Path, kind: str) -> Path:
    """``folder`` when harness marked it as a ``kind`` folder; else ConfigError (for commands
    that delete or read harness's own files)."""
    from harness.errors import ConfigError

    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError([f"{folder}: no such folder"])
    found = folder_kind(folder)
    if found != kind:
        what = f"holds {FOLDER_KINDS[found]}" if found else f"was not made by harness (no {MARKER})"
        raise ConfigError([f"{folder}: is not {FOLDER_KINDS[kind]}: it {what}; nothing was changed"])
    return folder


def json_safe(obj):
    """A JSON-able copy of ``obj`` (dicts, lists, tuples, numbers): NaN and infinities become
    null, numpy scalars plain numbers, keys strings (strict JSON, which ``json.dumps`` is not)."""
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
