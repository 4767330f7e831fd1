"""The wheel's build step beyond pyproject.toml: copy the repository's shipped sweeps, scene
presets and rigs (and the meshes, photographs and targets they name) into the package as
harness/_shipped/, where harness.shipped finds them once installed."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

SHIPPED = ("sweeps", "scenes", "rigs")


class BuildWithShipped(build_py):
    def run(self):
        super().run()
        root = Path(__file__).resolve().parent
        for kind in SHIPPED:
            target = Path(self.build_lib) / "harness" / "_shipped" / kind
            shutil.rmtree(target, ignore_errors=True)
            shutil.copytree(root / kind, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": BuildWithShipped})
