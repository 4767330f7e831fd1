"""Choosing Mitsuba's variant without risking the process.

``llvm_ad_rgb`` is several times faster than ``scalar_rgb`` on a CPU, but Dr.Jit's LLVM backend
needs libLLVM >= 16; with an older library it aborts the whole process inside LLVM rather than
raising (as it does for a kernel its target cannot compile). So the choice is probed in a child
process first, and only a variant that rendered a tiny scene there is used here. In order:
``cuda_ad_rgb`` where an NVIDIA driver is loaded, ``llvm_ad_rgb`` with the pinned target of
:mod:`harness.machine`, ``llvm_ad_rgb`` for the host CPU (pinning then turned off, with a
warning), ``scalar_rgb``. ``HARNESS_MITSUBA_VARIANT`` forces a variant.
"""

from __future__ import annotations

import functools
import glob
import logging
import os
import re
import subprocess
import sys

logger = logging.getLogger(__name__)


MIN_LLVM = 16

_PROBE = """
import mitsuba as mi
mi.set_variant({variant!r})
if {variant!r}.startswith("llvm"):
    from harness.machine import apply_llvm_target
    apply_llvm_target()
scene = mi.load_dict({{"type": "scene", "i": {{"type": "path"}}, "s": {{"type": "sphere"}},
    "e": {{"type": "constant"}},
    "c": {{"type": "perspective", "film": {{"type": "hdrfilm", "width": 8, "height": 8}}}}}})
img = mi.render(scene, spp=4)
import numpy as np
assert np.isfinite(np.array(img)).all()
print("ok")
"""


def find_libllvm(min_version: int = MIN_LLVM) -> str | None:
    """Path of the newest libLLVM shared library with major version >= ``min_version``."""
    candidates = []
    patterns = [
        "/usr/lib/*/libLLVM*.so*",
        "/usr/lib/llvm-*/lib/libLLVM*.so*",
        "/usr/lib/libLLVM*.so*",
        "/usr/local/lib/libLLVM*.so*",
    ]
    for pattern in patterns:
        for path in glob.glob(pattern):
            m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
            if m is None:
                m = re.search(r"llvm-(\d+)", path)
            if m and int(m.group(1)) >= min_version:
                candidates.append((int(m.group(1)), path))
    if not candidates:
        return None
    return max(candidates)[1]


def _probe(variant: str, env: dict) -> bool:
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE.format(variant=variant)],
            env=env, capture_output=True, text=True, timeout=180,
        )
    except (subprocess.TimeoutExpired, OSError):
        return False
    return proc.returncode == 0 and "ok" in proc.stdout


@functools.lru_cache(maxsize=1)
def choose_variant() -> str:
    """Return the Mitsuba variant to use, setting ``DRJIT_LIBLLVM_PATH`` when llvm is chosen.

    Must run before Mitsuba is first imported in this process.
    """
    from harness.machine import PIN_ENV, gpu_present, pinned

    forced = os.environ.get("HARNESS_MITSUBA_VARIANT")
    if forced:
        return forced
    env = dict(os.environ)
    if gpu_present() and _probe("cuda_ad_rgb", env):
        logger.info("Mitsuba runs cuda_ad_rgb")
        return "cuda_ad_rgb"
    if "DRJIT_LIBLLVM_PATH" not in env:
        lib = find_libllvm()
        if lib is None:
            logger.info("no libLLVM >= %d found; Mitsuba runs scalar_rgb", MIN_LLVM)
            return "scalar_rgb"
        env["DRJIT_LIBLLVM_PATH"] = lib
    ok = _probe("llvm_ad_rgb", env)
    if not ok and pinned():
        env[PIN_ENV] = "0"
        ok = _probe("llvm_ad_rgb", env)
        if ok:
            os.environ[PIN_ENV] = "0"
            logger.warning("llvm_ad_rgb failed its probe with the pinned target; it runs for the host CPU, "
                           "so renders may differ on other machines")
    if ok:
        os.environ["DRJIT_LIBLLVM_PATH"] = env["DRJIT_LIBLLVM_PATH"]
        logger.info("Mitsuba runs llvm_ad_rgb with %s", env["DRJIT_LIBLLVM_PATH"])
        return "llvm_ad_rgb"
    logger.warning("llvm_ad_rgb failed its probe with %s; Mitsuba runs scalar_rgb",
                   env["DRJIT_LIBLLVM_PATH"])
    return "scalar_rgb"


def mitsuba():
    """Import Mitsuba with the chosen variant set, and return the module."""
    variant = choose_variant()
    import mitsuba as mi

    if mi.variant() != variant:
        mi.set_variant(variant)
    if variant.startswith("llvm"):
        _pin_llvm()
    return mi


@functools.lru_cache(maxsize=1)
def _pin_llvm() -> bool:
    """The pinned LLVM target, set once per process before the first kernel is compiled."""
    from harness.machine import apply_llvm_target

    return apply_llvm_target()


def sample_chunks(spp: int, variant: str) -> list[int]:
    """How a render of ``spp`` samples per pixel is split into calls that are each reproducible
    to the bit (see :meth:`harness.render.rig.Renderer.radiance`): powers of two, largest first, on a CPU back end
    whose thread blocks hold a whole number of any of them; one sample per call elsewhere."""
    from harness.machine import llvm_block_size

    if variant.startswith("cuda"):
        return [1] * spp
    if variant.startswith("llvm"):
        block = llvm_block_size()
        if not block or block & (block - 1):  # unknown, or not a power of two
            return [1] * spp
        cap = block
    else:  # scalar: each thread renders whole pixels, all their samples in order
        cap = spp
    chunks = [1 << b for b in range(spp.bit_length() - 1, -1, -1) if spp >> b & 1]
    return [c for chunk in chunks for c in ([chunk] if chunk <= cap else [cap] * (chunk // cap))]
