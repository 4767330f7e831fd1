"""The documentation's reference pages, generated from the code so they cannot drift: every
sweep-file option (type, range and default from its spec, its description from the ``#:``
comment above its field), every preprocessing operation's parameters, every results-table column
(:mod:`harness.engine.columns`) and every command with its arguments (the argument parser).
``docs/conf.py`` writes them into ``docs/reference/`` before each build; a test fails on an option
or a column without a description (:func:`undocumented`)."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import textwrap
from pathlib import Path

from harness.engine.columns import COLUMNS
from harness.options import SECTIONS, to_jsonable
from harness.pipeline.preprocess import OPS
from harness.subjects import BUILTIN, get_subject


def attribute_docs(cls: type) -> dict[str, str]:
    """Each field of dataclass ``cls`` (and of its bases) with the ``#:`` comment lines above it."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        lines = source.splitlines()
        for node in ast.parse(source).body[0].body:
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                comment = []
                i = node.lineno - 2
                while i >= 0 and lines[i].strip().startswith("#:"):
                    comment.insert(0, lines[i].strip()[2:].strip())
                    i -= 1
                if comment:
                    docs[node.target.id] = " ".join(comment)
    return docs


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _option_rows(cls: type, prefix: str) -> list[str]:
    docs = attribute_docs(cls)
    rows = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        accepted = spec.accepted() if spec is not None else "a mapping (see the description)"
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else "")
        sweepable = "yes" if spec is not None and spec.sweep else "no"
        shown = json.dumps(to_jsonable(default), default=str)  # as a sweep file writes it: [2048, 1536], null
        rows.append(f"| `{prefix}{f.name}` | {_cell(accepted)} | `{_cell(shown)}` | {sweepable} | "
                    f"{_cell(docs.get(f.name, ''))} |")
    return rows


def options_markdown() -> str:
    """The sweep-file option reference: sections, subjects and preprocessing operations."""
    head = ["| key | accepted | default | axis | description |", "|---|---|---|---|---|"]
    out = ["# Sweep-file options", "",
           "Generated from the option specs (`harness/options.py`, each subject's options, the preprocessing "
           "registry) and the comment above each field. *axis*: whether a list of values makes a grid axis. "
           "The same specs make the JSON Schema (`harness schema`).", ""]
    for name, cls in SECTIONS.items():
        out += [f"## `{name}:`", "", (inspect.getdoc(cls) or "").split("\n\n")[0], "", *head,
                *_option_rows(cls, f"{name}."), ""]
    for name in BUILTIN:
        cls = get_subject(name)
        out += [f"## `scene:` with `type: {name}`", "", (inspect.getdoc(cls) or "").split("\n\n")[0], "", *head,
                *_option_rows(cls.Options, "scene."), ""]
    out += ["## `preprocess:` operations", "", "| operation | parameter | accepted | default | description |",
            "|---|---|---|---|---|"]
    for name, op in sorted(OPS.items()):
        for key, p in op.params.items():
            default = "required" if p.required else f"`{json.dumps(p.default)}`"
            out.append(f"| `{name}` | `{key}` | {_cell(p.accepted())} | {default} | {_cell(p.doc)} |")
    return "\n".join(out) + "\n"


def columns_markdown() -> str:
    out = ["# Results-table columns", "",
           "Generated from the column registry (`harness/engine/columns.py`). `<L>` is a length's name, `<face>` "
           "a plane's, `<part>` a subject's part, `<name>` a scale bar's, `<k>` a sphere's index, `<t>` a "
           "threshold, `<path>` a swept key path with its dots and brackets as underscores.", "",
           "| columns | unit | meaning |", "|---|---|---|"]
    for patterns, unit, text in COLUMNS:
        out.append(f"| {', '.join(f'`{p}`' for p in patterns)} | {unit} | {_cell(text)} |")
    return "\n".join(out) + "\n"


def commands_markdown() -> str:
    """Every command's usage and arguments, wrapped at 100 columns whatever the terminal is."""
    import os

    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps usage to the terminal's width
    try:
        return _commands_markdown()
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved


def _commands_markdown() -> str:
    from harness.cli.parser import DESCRIPTION, build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    helps = {a.dest: a.help for a in sub._choices_actions}
    out = ["# Commands", "", "Generated from the argument parser (`harness/cli/parser.py`).", "", "```text",
           DESCRIPTION.strip(), "```", ""]
    for name, command in sub.choices.items():
        out += [f"## `harness {name}`", "", _cell(helps.get(name, "")), "", "```text",
                command.format_usage().replace("usage: ", "").strip(), "```", "",
                "| argument | meaning |", "|---|---|"]
        for action in command._actions:
            if action.dest == "help":
                continue
            flags = ", ".join(action.option_strings) or action.dest
            out.append(f"| `{flags}` | {_cell(action.help or '')} |")
        out.append("")
    return "\n".join(out) + "\n"


def undocumented() -> list[str]:
    """Options, operation parameters and columns without a description."""
    missing = []
    for name, cls in SECTIONS.items():
        docs = attribute_docs(cls)
        missing += [f"{name}.{f.name}" for f in dataclasses.fields(cls) if not docs.get(f.name)]
    for name in BUILTIN:
        cls = get_subject(name).Options
        docs = attribute_docs(cls)
        missing += [f"scene ({name}).{f.name}" for f in dataclasses.fields(cls) if not docs.get(f.name)]
    missing += [f"preprocess {name}.{key}" for name, op in OPS.items() for key, p in op.params.items() if not p.doc]
    missing += [f"column {patterns}" for patterns, _, text in COLUMNS if not text]
    return missing


def write_reference(folder: Path) -> list[Path]:
    """Write the reference pages into ``folder`` (the docs build calls this); returns them."""
    folder.mkdir(parents=True, exist_ok=True)
    pages = {"options.md": options_markdown(), "columns.md": columns_markdown(), "commands.md": commands_markdown()}
    out = []
    for name, text in pages.items():
        path = folder / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        out.append(path)
    return out
