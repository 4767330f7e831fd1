"""The files harness ships: its sweeps, scene presets and rigs, and the meshes, photographs and
targets files the presets name.

In the repository they are the top-level ``sweeps/``, ``scenes/`` and ``rigs/`` folders; a built
wheel carries copies of them inside the package (``harness/_shipped/``, written by ``setup.py``'s
build step), found with :mod:`importlib.resources`, so an installed harness finds them from any
folder. Nothing here imports the rest of the package.
"""

from __future__ import annotations

import re
import shutil
from importlib import resources
from pathlib import Path

from harness.errors import ConfigError

KINDS = ("sweeps", "scenes", "rigs")


def shipped_dir(kind: str) -> Path:
    """The folder of shipped ``kind`` files (one of :data:`KINDS`): the wheel's copy where
    harness is installed, else the repository's."""
    if kind not in KINDS:
        raise ValueError(f"{kind!r}: not one of {', '.join(KINDS)}")
    packaged = resources.files("harness") / "_shipped" / kind
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[1] / kind


def shipped_sweeps() -> dict[str, str]:
    """Each shipped sweep's name with the first line of its leading comment."""
    out = {}
    for path in sorted(shipped_dir("sweeps").glob("*.yaml")):
        lines = []
        for line in path.read_text().splitlines():
            if not line.startswith("#"):
                break
            lines.append(line.lstrip("#").strip())
        text = " ".join(lines).split(": ", 1)[-1]  # "quick: a small sweep ..." -> "a small sweep ..."
        # The first sentence: a full stop and a space, not after an abbreviation such as "Sec."
        ends = [m.start() for m in re.finditer(r"\. ", text) if not re.search(r"\b(Sec|Fig|Eq|e\.g|i\.e|cf)$", text[:m.start()])]
        sentence = (text[:ends[0]] if ends else text).rstrip(".")
        out[path.stem] = sentence if len(sentence) <= 100 else sentence[:97].rsplit(" ", 1)[0] + " ..."
    return out


def sweep_file(ref: str | Path) -> Path:
    """The sweep file ``ref`` names: a path as given where one exists, else a shipped sweep's
    name (``quick`` or ``quick.yaml``), else ``ref`` unchanged (its reader then says it is missing)."""
    path = Path(ref).expanduser()
    if path.exists() or len(path.parts) != 1:
        return path
    name = path.name if path.suffix in (".yaml", ".yml") else f"{path.name}.yaml"
    found = shipped_dir("sweeps") / name
    return found if found.is_file() else path


def copy_shipped(dest: Path) -> list[Path]:
    """Copy the shipped sweeps (with their JSON Schema), scene presets and rigs (the YAML files,
    not the photographs or meshes they name, which stay found where they are shipped) into
    ``dest``'s ``sweeps/``, ``scenes/`` and ``rigs/``; ConfigError (nothing copied) where a file would be
    overwritten or a part of ``dest`` is a file. Returns the files written."""
    dest = Path(dest)
    blocking = next((q for q in [dest, *dest.parents] if q.exists()), None)
    if blocking is not None and not blocking.is_dir():
        raise ConfigError([f"{dest}: a part of this path ({blocking}) is a file, not a folder; give a folder"])
    plan = [(src, dest / kind / src.name) for kind in KINDS for src in sorted(shipped_dir(kind).glob("*.yaml"))]
    plan.append((shipped_dir("sweeps") / "sweep.schema.json", dest / "sweeps" / "sweep.schema.json"))
    existing = [str(target) for _, target in plan if target.exists()]
    if existing:
        raise ConfigError([f"{dest}: would overwrite {len(existing)} file(s), e.g. {existing[0]}; nothing was "
                           f"copied (give a new folder, or move them away)"])
    for src, target in plan:
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
    return [target for _, target in plan]
