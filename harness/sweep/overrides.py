"""``--set KEY.PATH=VALUE`` overrides applied to a sweep document before it is parsed.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

from harness.errors import ConfigError
from harness.userfiles import check_size, load_yaml, show_value

_KEY_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*|\[\d+\])*")


def apply_overrides(document: Any, overrides: list[str], source: str = "--set") -> Any:
    """Apply command-line ``KEY.PATH=YAML`` overrides to a loaded sweep document.

    The layers are fixed: built-in defaults < the sweep file < these overrides, e.g.
    ``capture.resolution=[640, 480]``, ``seeds=[0]``, ``preprocess[0].kernel=3``,
    ``name=angle-640``. The result is validated like any sweep file.

    An override that changes the values of a labelled axis (``labels:``), or of any key path
    zipped with it, drops that axis's labels unless ``labels`` is set too: they named the file's
    values, and would name the new ones wrongly in every figure and report.
    """
    import copy

    doc = copy.deepcopy(document) if isinstance(document, dict) else {}
    if isinstance(doc.get("scene"), str):  # a preset's path: overrides go beside it
        doc["scene"] = {"preset": doc["scene"]}
    problems, changed = [], []
    for item in overrides:
        key = item.partition("=")[0].strip()
        before = copy.deepcopy(_value_at(doc, key))
        problem = _apply_one(doc, item, source)
        if problem:
            problems.append(f"{source} {show_value(item)}: {problem}")
        elif _value_at(doc, key) != before:
            changed.append(key)
    if problems:
        raise ConfigError(problems)
    if not any(k == "labels" or k.startswith(("labels.", "labels[")) for k in changed):
        _drop_stale_labels(doc, changed)
    return doc


def _tokens(key: str) -> list[str]:
    return re.findall(r"[^.\[\]]+|\[\d+\]", key.strip())


def _value_at(doc: Any, key: str) -> Any:
    """The value at a key path of ``doc``, or None where there is none."""
    node = doc
    for tok in _tokens(key):
        if tok.startswith("[") and isinstance(node, list) and int(tok[1:-1]) < len(node):
            node = node[int(tok[1:-1])]
        elif not tok.startswith("[") and isinstance(node, dict) and tok in node:
            node = node[tok]
        else:
            return None
    return node


def _drop_stale_labels(doc: dict, changed: list[str]) -> None:
    """Remove the labels of every axis whose values (or whose zip partners' values) ``changed``."""
    labels = doc.get("labels")
    if not isinstance(labels, dict) or not changed:
        return
    groups = [[str(k) for k in g] for g in doc.get("zip") or [] if isinstance(g, list)]
    for path in list(labels):
        together = {str(path)}.union(*[set(g) for g in groups if str(path) in g])
        if together & set(changed):
            del labels[path]
    if not labels:
        del doc["labels"]


def _apply_one(doc: dict, item: str, source: str) -> str | None:
    """Apply one ``KEY.PATH=YAML`` to ``doc`` in place; what is wrong with it, or None."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        return "expected KEY.PATH=VALUE, e.g. capture.resolution=[640,480]"
    if not _KEY_PATH.fullmatch(key.strip()):
        return (f"{show_value(key)} is not a key path; expected names joined by '.' with [N] for list items, "
                f"e.g. capture.angle_step or preprocess[0].kernel")
    try:
        value = load_yaml(text)
        check_size(value, f"{source} {show_value(item)}")
    except yaml.YAMLError as exc:
        return f"value is not valid YAML: {' '.join(str(exc).split())}"
    tokens = _tokens(key)
    node = doc
    for tok, nxt in zip(tokens[:-1], tokens[1:]):  # down to the last key's container, made where missing
        if tok.startswith("["):
            if not isinstance(node, list) or int(tok[1:-1]) >= len(node):
                return f"{tok} is not in the sweep file"
            node = node[int(tok[1:-1])]
        elif not isinstance(node, dict):
            return f"{tok} is not a section"
        else:
            node = node.setdefault(tok, [] if nxt.startswith("[") else {})
    last = tokens[-1]
    if last.startswith("["):
        if not isinstance(node, list) or int(last[1:-1]) >= len(node):
            return f"{last} is not in the sweep file"
        node[int(last[1:-1])] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        return f"{last} is not in a section"
    return None
