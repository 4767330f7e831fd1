"""COLMAP models on disk, read safely: a damaged model file can abort pycolmap's reader natively,
so a model someone hands us is read once in a child process before this process touches it.
"""

from __future__ import annotations

from pathlib import Path

from harness.errors import ConfigError

MODEL_FILES = ("cameras", "images", "points3D")


def probe_model(model_dir: Path) -> None:
    """Read the model once in a child process: a damaged COLMAP file can abort the reader
    natively, which must become a message, not the end of this process."""
    import subprocess
    import sys

    code = "import sys, pycolmap; pycolmap.Reconstruction(sys.argv[1])"
    try:
        proc = subprocess.run([sys.executable, "-c", code, str(model_dir)], capture_output=True, text=True,
                              timeout=600)
    except subprocess.TimeoutExpired:
        raise ConfigError([f"{model_dir}: reading the model did not finish in 10 minutes"]) from None
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        why = lines[-1] if lines else f"the reader died (exit {proc.returncode})"
        raise ConfigError([f"{model_dir}: not a readable COLMAP model: {why[:200]}"])


def load_model(model_dir: Path):
    """A COLMAP model folder as a pycolmap Reconstruction; ConfigError when it is missing,
    empty or damaged."""
    import pycolmap

    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise ConfigError([f"{model_dir}: no such model folder"])
    missing = [n for n in MODEL_FILES
               if not (model_dir / f"{n}.bin").is_file() and not (model_dir / f"{n}.txt").is_file()]
    if missing:
        raise ConfigError([f"{model_dir}: not a COLMAP model (no {', '.join(m + '.bin' for m in missing)}); "
                           f"a model folder is what the mapper writes, e.g. a cell's sparse/0"])
    probe_model(model_dir)
    try:
        rec = pycolmap.Reconstruction(str(model_dir))
    except Exception as exc:  # pycolmap raises IndexError, MemoryError, ValueError on bad files
        raise ConfigError([f"{model_dir}: not a readable COLMAP model: {type(exc).__name__}: {exc}"]) from None
    if rec.num_reg_images() == 0 or rec.num_points3D() == 0:
        raise ConfigError([f"{model_dir}: the model is empty ({rec.num_reg_images()} registered images, "
                           f"{rec.num_points3D()} points)"])
    return rec
