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
    """
    import copy

    doc = copy.deepcopy(document) if isinstance(document, dict) else {}
    if isinstance(doc.get("scene"), str):  # a preset's path: overrides go beside it
        doc["scene"] = {"preset": doc["scene"]}
    problems = []
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            problems.append(f"{source} {show_value(item)}: expected KEY.PATH=VALUE, e.g. capture.resolution=[640,480]")
            continue
        if not _KEY_PATH.fullmatch(key.strip()):
            problems.append(f"{source} {show_value(item)}: {show_value(key)} is not a key path; expected names joined "
                            f"by '.' with [N] for list items, e.g. capture.angle_step or preprocess[0].kernel")
            continue
        key = key.strip()
        try:
            value = load_yaml(text)
            check_size(value, f"{source} {show_value(item)}")
        except yaml.YAMLError as exc:
            problems.append(f"{source} {show_value(item)}: value is not valid YAML: {' '.join(str(exc).split())}")
            continue
        tokens = re.findall(r"[^.\[\]]+|\[\d+\]", key)
        node, ok = doc, True
        for tok, nxt in zip(tokens, tokens[1:] + [None]):
            index = int(tok[1:-1]) if tok.startswith("[") else None
            if nxt is None:
                break
            if index is not None:
                if not isinstance(node, list) or index >= len(node):
                    problems.append(f"{source} {show_value(item)}: {tok} is not in the sweep file")
                    ok = False
                    break
                node = node[index]
            else:
                if not isinstance(node, dict):
                    problems.append(f"{source} {show_value(item)}: {tok} is not a section")
                    ok = False
                    break
                node = node.setdefault(tok, {} if not nxt.startswith("[") else [])
        if not ok:
            continue
        last = tokens[-1]
        if last.startswith("["):
            i = int(last[1:-1])
            if not isinstance(node, list) or i >= len(node):
                problems.append(f"{source} {show_value(item)}: {last} is not in the sweep file")
                continue
            node[i] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            problems.append(f"{source} {show_value(item)}: {last} is not in a section")
    if problems:
        raise ConfigError(problems)
    return doc
