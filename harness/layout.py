"""The one place that knows where every artifact lives on disk.

::

    <cache>/renders/<render key>/a<angle>.png|.npz   Mitsuba output per turntable angle
    <cache>/captures/<capture key>/                  a render folder: images/, labels/,
                                                     positions/, ground_truth.json, gt_model/
    <cache>/preprocessed/<key>/images/               a capture after the preprocessing chain
    <results>/sweep.yaml                             the sweep file as given
    <results>/resolved.json                          every cell's resolved configuration
    <results>/results.csv                            the tidy table, one row per cell and seed
    <results>/cells/<cell id>/                       database.db, sparse/, colmap.log, record.json

Cache keys are hashes of the options that produced an artifact (and the library versions that
affect it), so different settings never overwrite each other and equal settings share work.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

DEFAULT_RESULTS = Path("results")


def default_cache() -> Path:
    return Path(os.environ.get("HARNESS_CACHE", DEFAULT_RESULTS / ".cache"))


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
        return self.results / "results.csv"

    @property
    def sweep_file(self) -> Path:
        return self.results / "sweep.yaml"

    @property
    def resolved(self) -> Path:
        return self.results / "resolved.json"


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` so that readers see the old file or the new one, never a torn one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
