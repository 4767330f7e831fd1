"""The package's shape, enforced: imports run down the layers (function-local imports included),
no module imports itself round a cycle, and functions and modules stay short enough to read,
except where a stated reason says why not.

The layers, lowest first (a module may import its own layer and those below it):

0. the foundation: ``errors``, ``userfiles``, ``shipped``, ``geometry``, ``metrics``, ``machine``, ``options``
1. ``store``: every path, atomic writes, the cache, its keys, PLY files, COLMAP models
2. ``truth``: calibrated cameras and accuracy against them
3. ``targets``: coded targets and scale bars
4. ``subjects``: what is photographed
5. ``render``: the rig, the sensor, render and photograph folders
6. ``pipeline``: preprocess, reconstruct, statistics, dense, measure
7. ``sweep``: sweep files into cells
8. ``engine``: running cells
9. ``analysis``: results, findings, reports, figures, the advisor
10. ``assistant``: the capture assistant
11. the front door (``harness``) and ``cli``
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "harness"

FOUNDATION = ("_version", "errors", "userfiles", "shipped", "geometry", "metrics", "machine", "options")
LAYERS = (FOUNDATION, ("store",), ("truth",), ("targets",), ("subjects",), ("render",), ("pipeline",), ("sweep",),
          ("engine",), ("analysis",), ("assistant",), ("cli", ""))

#: Longer than the limits, each for a reason (a module's limit: 500 lines; a function's: 60).
LONG_MODULES = {
    "harness.subjects.dragonfly": "one subject: its geometry, textures, markers and truth are one model of one "
                                  "specimen, read together",
    "harness.pipeline.dense": "the dense stage is one algorithm (choose partners, rectify, match, fuse) whose steps "
                              "share its view and rectification types",
}
LONG_FUNCTIONS = {
    "harness.sweep.scenes.SceneSections.scene": "the scene section's checks in the order a reader meets them in the file",
    "harness.render.rig.Renderer.scene_dict": "one Mitsuba scene dictionary (sensor, film, AOVs, lights), built top to "
                                              "bottom from one camera transform; its parts mean nothing apart",
    "harness.subjects.dragonfly.shapes": "draws the specimen's patterns from one generator in a fixed order: split, "
                                         "the order must be threaded through every part, and any change alters "
                                         "every dragonfly render (the golden table)",
}
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60


def module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> int:
    """The layer of ``harness.x.y`` (ValueError for a module no layer names)."""
    top = module.split(".")[1] if "." in module else ""
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise ValueError(f"{module}: in no layer; add it to LAYERS in {Path(__file__).name}")


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", "")) == "TYPE_CHECKING":
            out.update(id(n) for n in ast.walk(node))
    return out


def import_edges(root: Path) -> dict[str, set[tuple[str, int]]]:
    """Every module of the package under ``root`` -> the package modules it imports, with the
    line, at module level or inside functions (``TYPE_CHECKING`` blocks excepted: they never run)."""
    modules = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    edges: dict[str, set[tuple[str, int]]] = {m: set() for m in modules}
    base = root.name
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        skip = _type_checking_nodes(tree)
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split(".")
                    target = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target != base and not target.startswith(base + "."):
                    continue
                for alias in node.names:  # `from harness.render import rig` imports the module rig
                    sub = f"{target}.{alias.name}"
                    edges[mod].add((sub if sub in modules else target, node.lineno))
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name == base or alias.name.startswith(base + "."):
                        edges[mod].add((alias.name, node.lineno))
    return edges


def upward_imports(edges: dict[str, set[tuple[str, int]]]) -> list[str]:
    """Each import of a higher layer, as ``module:line imports target (layer a -> b)``."""
    out = []
    for mod, targets in sorted(edges.items()):
        for target, line in sorted(targets, key=lambda t: (t[1], t[0])):
            if target.count(".") == 0:  # the front door itself (importing a submodule runs it anyway)
                continue
            if layer(target) > layer(mod):
                out.append(f"{mod}:{line} imports {target} (layer {layer(mod)} -> {layer(target)})")
    return out


def cycles(edges: dict[str, set[tuple[str, int]]]) -> list[list[str]]:
    """Groups of modules that import each other round a loop (Tarjan's strongly connected
    components of the import graph)."""
    graph = {m: {t for t, _ in ts if t in edges and t.count(".")} for m, ts in edges.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1 or v in graph[v]:
                found.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def long_definitions(root: Path) -> tuple[dict[str, int], dict[str, int]]:
    """Modules over MAX_MODULE_LINES and functions (methods by ``Class.name``) over
    MAX_FUNCTION_LINES, with their lengths in lines."""
    modules, functions = {}, {}
    for path in sorted(root.rglob("*.py")):
        mod = module_name(path, root)
        text = path.read_text()
        if len(text.splitlines()) > MAX_MODULE_LINES:
            modules[mod] = len(text.splitlines())

        def walk(node: ast.AST, prefix: str) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = child.end_lineno - child.lineno + 1
                    if n > MAX_FUNCTION_LINES:
                        functions[f"{prefix}.{child.name}"] = n
                    walk(child, f"{prefix}.{child.name}")
                elif isinstance(child, ast.ClassDef):
                    walk(child, f"{prefix}.{child.name}")

        walk(ast.parse(text), mod)
    return modules, functions


# --------------------------------------------------------------------------------------------


def test_every_module_is_in_a_layer():
    for mod in import_edges(PACKAGE):
        layer(mod)


def test_imports_run_down_the_layers():
    assert upward_imports(import_edges(PACKAGE)) == []


def test_no_import_cycles():
    assert cycles(import_edges(PACKAGE)) == []


def test_a_planted_upward_import_is_caught(tmp_path):
    """The checks can fail: an import of the engine from the store, at module level or hidden
    in a function, and a cycle between two modules, are each reported."""
    root = tmp_path / "harness"
    for rel, text in {"__init__.py": "", "errors.py": "", "store/__init__.py": "", "engine/__init__.py": "",
                      "store/layout.py": "from harness.errors import x\n",
                      "store/cache.py": "def f():\n    from harness.engine.cell import run\n",
                      "engine/cell.py": "from harness.store import layout\nfrom harness.engine import schedule\n",
                      "engine/schedule.py": "from .cell import run\n"}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    edges = import_edges(root)
    assert upward_imports(edges) == ["harness.store.cache:2 imports harness.engine.cell (layer 1 -> 8)"]
    assert cycles(edges) == [["harness.engine.cell", "harness.engine.schedule"]]
    (root / "engine" / "cell.py").write_text("import harness.store.layout\n")
    (root / "store" / "cache.py").write_text("if TYPE_CHECKING:\n    from harness.engine.cell import run\n")
    assert upward_imports(import_edges(root)) == [] and cycles(import_edges(root)) == []


def test_functions_and_modules_are_short_or_say_why():
    modules, functions = long_definitions(PACKAGE)
    assert {m: n for m, n in modules.items() if m not in LONG_MODULES} == {}
    assert {f: n for f, n in functions.items() if f not in LONG_FUNCTIONS} == {}
    # A reason for something no longer long is stale: remove it.
    assert sorted(set(LONG_MODULES) - set(modules)) == [] and sorted(set(LONG_FUNCTIONS) - set(functions)) == []


@pytest.mark.parametrize("public", ["harness.options", "harness.metrics", "harness.subjects", "harness.subjects.textures"])
def test_the_paths_a_user_subject_imports_are_kept(public):
    import importlib

    module = importlib.import_module(public)
    assert module.__name__ == public


def missing_names(root: Path, importers: list[Path]) -> list[str]:
    """Each ``from harness.x import name`` (in ``importers``, function-local ones included)
    whose module neither defines nor imports ``name``: a move that left an import behind."""
    modules = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    names: dict[str, set[str]] = {}
    for mod, path in modules.items():
        found = set()
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                found.add(node.name)
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                    found.update(n.id for n in ast.walk(target) if isinstance(n, ast.Name))
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                found.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, (ast.If, ast.Try)):  # optional imports and TYPE_CHECKING blocks
                for sub in ast.walk(node):
                    if isinstance(sub, (ast.Import, ast.ImportFrom)):
                        found.update((a.asname or a.name).split(".")[0] for a in sub.names)
        names[mod] = found
    out = []
    for path in importers:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and not node.level and node.module in modules:
                for alias in node.names:
                    if alias.name not in names[node.module] and f"{node.module}.{alias.name}" not in modules:
                        out.append(f"{path.name}:{node.lineno} {node.module} has no {alias.name}")
    return out


def test_every_imported_name_exists():
    """Function-local imports run only when their function does; check them all now."""
    tests = Path(__file__).resolve().parent
    importers = sorted(PACKAGE.rglob("*.py")) + sorted(tests.rglob("*.py"))
    importers += sorted((tests.parent / "benchmarks").glob("*.py")) + sorted((tests.parent / "scripts").glob("*.py"))
    assert missing_names(PACKAGE, importers) == []
