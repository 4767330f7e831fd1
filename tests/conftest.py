import os

# The test process runs sweeps in process as the command line does: OpenBLAS pinned before numpy
# loads (the command line and the workers pin; importing harness alone does not).
from harness.machine import pin_blas

pin_blas()

import pytest  # noqa: E402

from harness.options import CaptureOptions  # noqa: E402
from harness.store.layout import Layout  # noqa: E402
from harness.subjects.cuboid import CuboidOptions  # noqa: E402


@pytest.fixture(scope="session")
def tiny_scene():
    return CuboidOptions(size_mm=(60.0, 40.0, 30.0))


@pytest.fixture(scope="session")
def tiny_capture():
    # 12 views of 200 x 150: enough for ground-truth checks, a second or two to render.
    return CaptureOptions(angle_step=30.0, resolution=(200, 150), spp=2, noise=0.0, full_well=0.0)


@pytest.fixture(scope="session")
def cache_layout(tmp_path_factory):
    root = tmp_path_factory.mktemp("harness")
    return Layout(root / "results", root / "cache")


@pytest.fixture(scope="session")
def tiny_render(cache_layout, tiny_scene, tiny_capture):
    from harness.render.capture import make_capture

    return make_capture(cache_layout, tiny_scene, tiny_capture, seed=0)


#: Fixtures that render with Mitsuba: a test that uses one (directly or through another) is slow.
#: (Fixtures of module or session scope are set up before the fast tier's guard, so a fixture that
#: renders or runs a sweep must be named here.)
RENDERING_FIXTURES = {"tiny_render", "render", "two_scenes", "video", "captured", "rig", "photographed", "dino_six"}


def pytest_addoption(parser):
    parser.addoption("--all", action="store_true",
                     help="run every test, the slow ones (renders, sweeps) too: what CI runs")


def pytest_collection_modifyitems(config, items):
    """Tiers: ``pytest`` runs the fast tier (pure functions, tiny cells, no renders), ``pytest
    --all`` everything, ``pytest -m slow`` the slow tier alone (a ``-m`` expression decides)."""
    for item in items:
        if RENDERING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
    if config.getoption("--all") or config.option.markexpr:
        return
    slow = [item for item in items if item.get_closest_marker("slow")]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if not item.get_closest_marker("slow")]


@pytest.fixture(autouse=True)
def _fast_tier_guard(request, monkeypatch):
    """A test not marked slow that renders a view or runs a sweep's cell fails by itself, naming
    the fix: the fast tier stays fast because it cannot grow a render unnoticed. (A sweep
    refused before any work, or a tiny reconstruction of images a test made, is fast.)"""
    if request.node.get_closest_marker("slow"):
        return
    import harness.engine.cell
    import harness.engine.schedule
    import harness.render.rig

    def refuse(*args, **kwargs):
        pytest.fail("this test renders or runs a sweep's cell but is not marked slow: add @pytest.mark.slow "
                    "(or use a fixture in conftest.RENDERING_FIXTURES)", pytrace=False)

    monkeypatch.setattr(harness.render.rig.Renderer, "__init__", refuse)
    monkeypatch.setattr(harness.engine.cell, "run_cell", refuse)  # a cell in this process
    monkeypatch.setattr(harness.engine.schedule, "run_isolated", refuse)  # a cell in a child process


def pytest_configure(config):
    # One thread per library keeps numbers reproducible and the 2-core machine responsive.
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def snapshot(root):
    """Every file under ``root`` with its size and content hash: what a command must not touch."""
    import hashlib
    from pathlib import Path

    out = {}
    for p in sorted(Path(root).rglob("*")):
        if p.is_file():
            out[p.relative_to(root).as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture
def user_folder(tmp_path):
    """A researcher's folder with files of their own, named like harness's stage folders."""
    home = tmp_path / "thesis"
    for rel, text in {"chapter1.tex": "\\section{Intro}", "features/notes.txt": "my features",
                      "captures/photo_list.txt": "IMG_0001.JPG", "results.csv": "a,b\n1,2\n",
                      "sweep.yaml": "# mine"}.items():
        (home / rel).parent.mkdir(parents=True, exist_ok=True)
        (home / rel).write_text(text)
    return home


TINY_SWEEP = """
name: tiny
scene: {type: cuboid, size_mm: [60, 40, 30]}
capture: {angle_step: 15, resolution: [320, 240], spp: 2, noise: 0.005}
seeds: [0]
"""


def part_ids(subject: str) -> dict[str, int]:
    """Label values of a subject's parts (and the rig's) by name."""
    from harness.subjects import get_subject

    return get_subject(subject).part_ids()


def comparable_table(table_file):
    """A results table without what legitimately differs between runs of the same sweep:
    timings, the folders it was written to, and how much work the cache saved."""
    import pandas as pd

    df = pd.read_csv(table_file)
    drop = [c for c in df.columns if c.startswith("seconds_") or c in (
        "render_dir", "model_dir", "images_extracted", "pairs_matched")]
    return df.drop(columns=drop)
