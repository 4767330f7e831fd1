"""Subjects on the turntable, as plugins: the one place a subject is looked up by its name.

``scene.type`` in a sweep file is a built-in's name (:data:`BUILTIN`) or a dotted path to a
lab's own module: ``mylab.specimens.vase`` (the module defines exactly one Subject subclass)
or ``mylab.specimens:Vase`` (the class named). The module must be importable where the sweep
runs (on ``PYTHONPATH``, and on every Dask worker); harness imports it because the user named
it, in the sweep file or on the command line, and never because a data file does: a render
folder's ground truth or a results folder's saved sweep that names a module is read with
:func:`recorded_subject`, which resolves built-ins only and compares a dotted name against the
class the user named (``harness measure --subject``). See :mod:`.base` for the
interface and ``examples/stepped_block.py`` for a subject written outside harness.
"""

from __future__ import annotations

import contextlib
import contextvars
import importlib
import re
from functools import lru_cache

from harness.subjects.base import (
    FIRST_PART_ID,
    RIG_PARTS,
    PointTruth,
    Subject,
    SubjectOptions,
    TruthPoints,
    class_problems,
)

__all__ = ["BUILTIN", "FIRST_PART_ID", "PointTruth", "RIG_PARTS", "Subject", "SubjectError",
           "SubjectOptions", "TruthPoints", "builtin_only", "get_subject", "options_from_dict", "recorded_subject", "subject_for",
           "subject_name"]

#: Built-in subjects: name -> ``module:Class``.
BUILTIN = {
    "cuboid": "harness.subjects.cuboid:Cuboid",
    "dragonfly": "harness.subjects.dragonfly:Dragonfly",
    "mesh": "harness.subjects.mesh:Mesh",
    "photos": "harness.subjects.photos:Photos",
}
_DOTTED = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*(?::[A-Za-z_]\w*)?")


class SubjectError(ValueError):
    """A subject name that does not resolve to a usable subject class."""


def accepted() -> str:
    return ", ".join(repr(n) for n in BUILTIN) + ", or a dotted path to your own module (mylab.subjects.vase)"


#: Set while harness reads a folder someone else may have written (:func:`builtin_only`): a
#: dotted subject name is then refused instead of imported.
_READING_DATA: contextvars.ContextVar[str | None] = contextvars.ContextVar("harness_reading_data", default=None)


@contextlib.contextmanager
def builtin_only(what: str):
    """While reading ``what`` (a saved sweep, a folder's record), :func:`get_subject` resolves
    built-in names only and refuses a dotted path without importing it."""
    token = _READING_DATA.set(what)
    try:
        yield
    finally:
        _READING_DATA.reset(token)


def get_subject(name: str) -> type[Subject]:
    """The Subject class named ``name`` (a built-in or a dotted path); SubjectError if none.
    Inside :func:`builtin_only`, a dotted path is refused and nothing is imported."""
    reading = _READING_DATA.get()
    if reading is not None and isinstance(name, str) and name not in BUILTIN:
        raise SubjectError(f"{reading} names subject {name!r}; harness imports no module that a data file "
                           f"names (accepted here: {', '.join(repr(n) for n in BUILTIN)})")
    return _resolve(name)


@lru_cache(maxsize=None)
def _resolve(name: str) -> type[Subject]:
    if not isinstance(name, str) or not name:
        raise SubjectError(f"{name!r} is not a subject; accepted: {accepted()}")
    target = BUILTIN.get(name)
    if target is None:
        if not _DOTTED.fullmatch(name) or ("." not in name and ":" not in name):
            raise SubjectError(f"unknown subject {name!r}; accepted: {accepted()}")
        target = name
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise SubjectError(f"cannot import {module_name!r}: {exc} (is its folder on PYTHONPATH?)") from None
    except Exception as exc:  # the lab's module itself fails as it is imported
        raise SubjectError(f"importing {module_name!r} failed: {type(exc).__name__}: {exc}") from None
    except SystemExit as exc:  # sys.exit() at import would end harness, exit 0 and silent
        raise SubjectError(f"importing {module_name!r} called sys.exit({exc.code!r}); a subject module must only "
                           f"define its class") from None
    if class_name:
        cls = getattr(module, class_name, None)
        if cls is None:
            raise SubjectError(f"{module_name!r} has no {class_name!r}")
    else:
        found = [v for v in vars(module).values() if isinstance(v, type) and issubclass(v, Subject)
                 and v is not Subject and v.__module__ == module.__name__]
        if len(found) != 1:
            raise SubjectError(f"{module_name!r} defines {len(found)} Subject subclasses "
                               f"({', '.join(c.__name__ for c in found) or 'none'}); name one as "
                               f"{module_name}:ClassName")
        cls = found[0]
    problems = class_problems(cls)
    if problems:
        raise SubjectError(f"{target} cannot be a subject: {'; '.join(problems)}")
    return cls


get_subject.cache_clear = _resolve.cache_clear  # forget imported classes (tests, a reloaded module)


def subject_name(cls: type[Subject]) -> str:
    """``module:Class`` of a subject class (how a folder that names it is compared with it)."""
    return f"{cls.__module__}:{cls.__qualname__}"


def names_class(recorded: str, cls: type[Subject]) -> bool:
    """Whether ``recorded`` (a folder's ``scene.type``) names ``cls``: its built-in name, its
    ``module:Class``, or its module alone (a module defines one subject)."""
    if recorded in BUILTIN:
        return BUILTIN[recorded] == subject_name(cls)
    module, _, name = recorded.partition(":")
    return module == cls.__module__ and name in ("", cls.__qualname__)


def recorded_subject(recorded, given: type[Subject] | None = None, where: str = "the folder") -> type[Subject]:
    """The subject class a data file's ``scene.type`` names, without importing anything it says.

    A built-in name resolves to the built-in (harness's own code). A dotted path is never
    imported: the user must name the class (``given``, from ``--subject`` or the sweep they run),
    and the recorded name is only compared with it. SubjectError otherwise.
    """
    if given is not None:
        if not isinstance(recorded, str) or not names_class(recorded, given):
            raise SubjectError(f"{where} was made with subject {recorded!r}, not {subject_name(given)}")
        return given
    if isinstance(recorded, str) and recorded in BUILTIN:
        return get_subject(recorded)
    if isinstance(recorded, str) and _DOTTED.fullmatch(recorded):
        raise SubjectError(f"{where} was made with your own subject {recorded!r}; harness imports no module "
                           f"that a data file names: name it yourself with --subject {recorded}")
    raise SubjectError(f"{where} names subject {recorded!r}, which is not a subject; accepted: "
                       f"{', '.join(repr(n) for n in BUILTIN)}")


def subject_for(options: SubjectOptions) -> Subject:
    """The subject described by ``options`` (its ``type`` names the class)."""
    return get_subject(options.type)(options)


def options_from_dict(data: dict, subject: type[Subject] | None = None, where: str = "the folder") -> SubjectOptions:
    """A subject's options from their JSON form (a ground truth's ``scene``); SubjectError when
    they are not exactly that subject's options. The class is :func:`recorded_subject`'s: a
    built-in, or ``subject`` when the data names the user's own (nothing is imported)."""
    import dataclasses

    if not isinstance(data, dict):
        raise SubjectError(f"{data!r} is not a subject's options")
    cls = recorded_subject(data.get("type"), subject, where)
    fields = {f.name for f in dataclasses.fields(cls.Options)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise SubjectError(f"options {', '.join(unknown)} are not the {cls.name or data.get('type')}'s "
                           f"(made by an older harness? render it again)")
    def frozen(v):
        return tuple(frozen(x) for x in v) if isinstance(v, list) else v

    values = {k: frozen(v) for k, v in data.items()}
    if data.get("targets") is not None:
        from harness.errors import ConfigError
        from harness.targets.spec import parse_targets

        try:
            values["targets"] = parse_targets(data["targets"], "targets")
        except ConfigError as exc:
            raise SubjectError(f"its targets are not valid: {'; '.join(exc.problems[:3])}") from None
    return cls.Options(**values)


def other_subjects_with(key: str, but: str) -> list[str]:
    """Built-in subjects other than ``but`` that have option ``key`` (for messages)."""
    import dataclasses

    out = []
    for name in BUILTIN:
        if name != but and key in {f.name for f in dataclasses.fields(get_subject(name).Options)}:
            out.append(name)
    return out
