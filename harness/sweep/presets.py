"""Finding what a sweep names: shipped scene and rig presets, and files beside the sweep.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from harness.shipped import shipped_dir

#: The shipped scene presets (the project's top-level scenes/ folder).
SCENES_DIR = shipped_dir("scenes")
#: The shipped rig presets (``rig: paper`` reads rigs/paper.yaml).
RIGS_DIR = shipped_dir("rigs")


def find_path(ref: str, base: Path | None) -> Path:
    """A file or folder a scene names, absolute: beside the sweep or scene file (``base``), from
    the current folder, or from the project; where none exists, as if beside ``base`` (its
    subject then says it is missing)."""
    ref_path = Path(ref).expanduser()
    if ref_path.is_absolute():
        return ref_path
    candidates = ([Path(base) / ref_path] if base is not None else []) + [Path.cwd() / ref_path,
                                                                        SCENES_DIR.parent / ref_path]
    return next((c for c in candidates if c.exists()), candidates[0]).resolve()


def find_preset(ref: str, base: Path | None, shipped: Path = SCENES_DIR) -> Path | None:
    """The scene file ``ref`` names: a path beside the sweep file (``base``), from the current
    folder, from the project (``scenes/x.yaml``), or a shipped file's name in ``shipped``
    (``cuboid-paper``)."""
    ref_path = Path(ref).expanduser()
    if ref_path.is_absolute():
        candidates = [ref_path]
    else:
        candidates = [Path(base) / ref_path] if base is not None else []
        candidates += [Path.cwd() / ref_path, SCENES_DIR.parent / ref_path, shipped / ref_path,
                       shipped / f"{ref}.yaml"]
    # Anything there but a folder: a FIFO or a device is then refused by its reader, by name.
    return next((c for c in candidates if c.exists() and not c.is_dir()), None)


def scene_label(raw: Any, checked: dict) -> str:
    """A scene's name in a list of scenes: its preset's name, else its subject's type (a mesh's
    by its file's name)."""
    if isinstance(raw, dict) and isinstance(raw.get("label"), str):
        return raw["label"]
    ref = raw if isinstance(raw, str) else raw.get("preset") if isinstance(raw, dict) else None
    if isinstance(ref, str) and ref:
        return Path(ref).stem
    kind = str(checked.get("type", "scene"))
    for key in ("mesh", "images"):
        if checked.get(key):
            return f"{kind}-{Path(checked[key]).stem}"
    return kind.rsplit(".", 1)[-1].rsplit(":", 1)[-1]
