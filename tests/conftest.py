import os

import pytest

from harness.config import CaptureOptions, SceneOptions
from harness.layout import Layout


@pytest.fixture(scope="session")
def tiny_scene():
    return SceneOptions(size_mm=(60.0, 40.0, 30.0))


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
    from harness.capture import make_capture

    return make_capture(cache_layout, tiny_scene, tiny_capture, seed=0)


def pytest_configure(config):
    # One thread per library keeps numbers reproducible and the 2-core machine responsive.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
