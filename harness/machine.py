"""The machine a cell runs on, and what is pinned so that its numbers do not depend on it.

Two libraries pick their code by the CPU they find, and so give different floating-point
results on two machines of the same kind:

- Dr.Jit's LLVM back end (Mitsuba's ``llvm_ad_rgb``) compiles every kernel for the host CPU's
  name, features and vector width (16 lanes with AVX-512, 8 with AVX2). The same scene then
  renders differently to the last bit, the sensor model quantises that into different 8-bit
  pixels here and there, and SIFT, matching and the final error follow. Pinned, kernels are
  compiled for a fixed target of :data:`TARGETS`, so the code and its results are the same on
  every CPU that runs it.
- OpenBLAS (inside pycolmap, used by FAISS's descriptor distances in matching; numpy, scipy and
  OpenCV each ship their own copy) chooses its kernels at load time; ``OPENBLAS_CORETYPE`` pins
  them. It must be set before a copy is loaded, so :func:`pin_blas` runs when ``harness`` is
  imported. A copy loaded earlier (numpy imported before harness, as a notebook does) keeps the
  host's kernels: :func:`pin_blas` warns, and :func:`provenance` records the kernels each loaded
  copy really runs (:func:`blas_cores`), not the variable.

``HARNESS_PIN`` chooses: ``v3`` (the default) pins x86-64-v3 (Haswell's AVX2 and FMA, 8 lanes),
which every x86 CPU since 2013 runs, so tables compare across all of them; ``v4`` pins x86-64-v4
(AVX-512, 16 lanes), about 1.5x faster to render where every machine involved has AVX-512, with
other numbers than v3; ``0`` compiles for the host (fastest; numbers then depend on the CPU). A
level the CPU lacks falls back to the one below it (none without AVX2 and FMA). What was in
effect is in every row (:func:`provenance`), beside the CPU's model and level.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import platform
import sys
import warnings
from pathlib import Path

PIN_ENV = "HARNESS_PIN"
_V3 = "+avx,+avx2,+bmi,+bmi2,+cx16,+f16c,+fma,+lzcnt,+movbe,+popcnt,+sse4.1,+sse4.2,+ssse3,+xsave"
#: Per pinned level: Dr.Jit's LLVM target (CPU name, features, vector width) and OpenBLAS's core.
TARGETS = {"x86-64-v3": (("haswell", _V3, 8), "Haswell"),
           "x86-64-v4": (("skylake-avx512", _V3 + ",+avx512f,+avx512bw,+avx512cd,+avx512dq,+avx512vl", 16),
                         "SkylakeX")}
_PIN_VALUES = {"v3": "x86-64-v3", "x86-64-v3": "x86-64-v3", "1": "x86-64-v3", "true": "x86-64-v3",
               "v4": "x86-64-v4", "x86-64-v4": "x86-64-v4"}
#: /proc/cpuinfo flags of each x86-64 micro-architecture level (the psABI's, abridged).
LEVELS = (("x86-64-v4", {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}),
          ("x86-64-v3", {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "movbe"}),
          ("x86-64-v2", {"sse4_1", "sse4_2", "ssse3", "popcnt"}))


@functools.lru_cache(maxsize=1)
def cpu() -> dict:
    """``{"model": ..., "level": "x86-64-v3", "flags": frozenset}`` of this machine's first CPU
    (level ``""`` where /proc/cpuinfo is missing or the CPU is not x86)."""
    fields: dict[str, str] = {}
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        text = ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    flags = frozenset(fields.get("flags", "").split())
    return {"model": fields.get("model name") or platform.processor() or platform.machine(),
            "level": level(flags), "flags": flags}


def level(flags) -> str:
    """The highest x86-64 micro-architecture level whose flags are all in ``flags``."""
    have = set(flags)
    best = "x86-64" if "sse2" in have else ""
    for name, needed in reversed(LEVELS):  # each level includes the ones below it
        if not needed <= have:
            break
        best = name
    return best


def pin_level() -> str | None:
    """The x86-64 level this process pins its code to (``HARNESS_PIN``, default v3, lowered to
    what the CPU runs), or None: not pinned. An unknown value is refused."""
    value = os.environ.get(PIN_ENV, "v3").strip().lower() or "v3"
    if value in ("0", "false", "no", "off", "host"):
        return None
    if value not in _PIN_VALUES:
        from harness.errors import ConfigError

        raise ConfigError([f"{PIN_ENV}={value!r}: expected v3 (the default), v4 or 0 (host-native code)"])
    levels = [lvl for lvl in TARGETS if lvl <= _PIN_VALUES[value]]  # x86-64-v3 < x86-64-v4
    have = cpu()["level"]
    runnable = [lvl for lvl in levels if have.startswith("x86-64-v") and have >= lvl]
    return max(runnable) if runnable else None


def pinned() -> bool:
    """Whether this process pins its code paths (see :func:`pin_level`)."""
    return pin_level() is not None


def llvm_pin_target() -> tuple[str, str, int] | None:
    """Dr.Jit's LLVM target (CPU name, features, vector width) when pinned, else None."""
    level = pin_level()
    return TARGETS[level][0] if level else None


def pin_blas() -> None:
    """Pin OpenBLAS's kernels for libraries loaded after this call (a value the user set stays;
    a bad ``HARNESS_PIN`` is reported where the pin is next read, not at import). Warns
    (:class:`~harness.errors.ReproducibilityWarning`) where a copy already loaded runs other
    kernels: its numbers in this process may then differ in the last bits from a sweep's."""
    from harness.errors import ConfigError, ReproducibilityWarning

    try:
        level = pin_level()
    except ConfigError:
        return
    if not level:
        return
    wanted = os.environ.setdefault("OPENBLAS_CORETYPE", TARGETS[level][1])
    if "numpy" not in sys.modules:  # nothing that ships OpenBLAS is loaded yet (the usual case)
        return
    other = {lib: core for lib, core in blas_cores().items() if core.lower() != wanted.lower()}
    if other:
        runs = ", ".join(f"{lib}'s runs {core}" for lib, core in sorted(other.items()))
        warnings.warn(ReproducibilityWarning(
            f"OpenBLAS was loaded before harness could pin it to {wanted} ({runs}): numbers "
            f"computed in this process may differ in the last bits from a sweep's cells. Run the "
            f"harness command (or import harness.cli before numpy), or set OPENBLAS_CORETYPE={wanted} "
            f"before Python starts"), stacklevel=2)


#: What each build of OpenBLAS calls its ``openblas_get_corename`` (scipy-openblas renames them).
_CORENAME_SYMBOLS = ("openblas_get_corename", "scipy_openblas_get_corename64_",
                     "scipy_openblas_get_corename", "openblas_get_corename64_")


def blas_cores(maps: Path = Path("/proc/self/maps")) -> dict[str, str]:
    """The kernels (OpenBLAS's core name, e.g. ``Haswell``) of every OpenBLAS loaded in this
    process, by the package that ships it (``numpy``, ``scipy``, ``opencv_contrib_python_headless``;
    a system library by its file name). Empty where the process's maps cannot be read."""
    try:
        lines = maps.read_text(errors="replace").splitlines()
    except OSError:
        return {}
    mapped = {Path(fields[-1]) for fields in map(str.split, lines) if len(fields) >= 6}
    cores = {}
    for path in sorted(p for p in mapped if "openblas" in p.name.lower()):
        try:  # RTLD_NOLOAD: the copy already in the process, never a new load
            lib = ctypes.CDLL(str(path), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        except OSError:
            continue
        fn = next((f for f in (getattr(lib, s, None) for s in _CORENAME_SYMBOLS) if f is not None), None)
        if fn is None:
            continue
        fn.restype = ctypes.c_char_p
        label = path.parent.name.removesuffix(".libs") if path.parent.name.endswith(".libs") else path.name
        cores[label] = (fn() or b"").decode(errors="replace").strip() or "unknown"
    return cores


def blas_coretype(cores: dict[str, str] | None = None) -> str:
    """The ``blas_coretype`` column: the one core every loaded OpenBLAS runs, or each copy's
    (``numpy:SkylakeX,scipy:Haswell``) where they differ; ``OPENBLAS_CORETYPE`` (or ``auto``)
    where none is loaded or can be asked."""
    cores = blas_cores() if cores is None else cores
    if not cores:
        return os.environ.get("OPENBLAS_CORETYPE", "auto")
    if len(set(cores.values())) == 1:
        return next(iter(cores.values()))
    return ",".join(f"{lib}:{core}" for lib, core in sorted(cores.items()))


# --------------------------------------------------------------------------------------------
# Dr.Jit's LLVM target, through drjit-core's C++ entry points (no Python binding exists).

_SYMBOLS = {"set": "_Z19jit_llvm_set_targetPKcS0_j", "cpu": "_Z19jit_llvm_target_cpuv",
            "features": "_Z24jit_llvm_target_featuresv", "width": "_Z21jit_llvm_vector_widthv",
            "block": "_Z19jit_llvm_block_sizev"}


@functools.lru_cache(maxsize=1)
def _drjit_core():
    """drjit-core's library with the target functions typed, or None where this Dr.Jit lacks
    them (then nothing is pinned and the target is recorded as unknown)."""
    try:
        import drjit

        lib = ctypes.CDLL(str(Path(drjit.__file__).parent / "libdrjit-core.so"))
        fns = {k: getattr(lib, name) for k, name in _SYMBOLS.items()}
    except (OSError, AttributeError, ImportError):
        return None
    fns["set"].argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint32]
    fns["set"].restype = None
    fns["cpu"].restype = fns["features"].restype = ctypes.c_char_p
    fns["width"].restype = fns["block"].restype = ctypes.c_uint32
    return fns


def apply_llvm_target() -> bool:
    """Compile Dr.Jit's LLVM kernels for the pinned target from now on, when pinned; True if
    it was set. Call after Mitsuba's llvm variant is set (the back end is then initialised)."""
    fns, target = _drjit_core(), llvm_pin_target()
    if target is None or fns is None:
        return False
    name, features, width = target
    fns["set"](name.encode(), features.encode(), width)
    return True


def llvm_block_size() -> int:
    """Samples per work block of Dr.Jit's LLVM back end (0 when unknown)."""
    fns = _drjit_core()
    return int(fns["block"]()) if fns is not None else 0


def render_code(variant: str) -> str:
    """What a render's bits depend on beyond the scene and Mitsuba's version: the variant and,
    for llvm, the target its kernels are compiled for (part of the render cache's key, so
    renders made for another target are never taken for this one's)."""
    if not variant.startswith("llvm"):
        return variant
    target = llvm_pin_target()
    if target is not None and _drjit_core() is not None:
        name, _, width = target
        return f"{variant}:{name}/{width}"
    c = cpu()
    return f"{variant}:host:{c['model']}:{c['level']}"


def gpu_present() -> bool:
    """Whether an NVIDIA driver is loaded here (cheap; whether it works is probed separately)."""
    return Path("/proc/driver/nvidia/version").exists() or Path("/dev/nvidia0").exists()


def provenance(variant: str) -> dict:
    """The machine columns of a row: CPU model and level, whether code paths were pinned, and
    the Dr.Jit target and the OpenBLAS kernels (those the loaded copies run) in effect for
    Mitsuba's ``variant``."""
    c = cpu()
    return {"cpu_model": c["model"], "cpu_level": c["level"], "pinned": pinned(),
            "drjit_llvm_target": render_code(variant).partition(":")[2],
            "blas_coretype": blas_coretype()}


def cuda_available() -> bool:
    """True when this pycolmap was built with CUDA and a device answers; never raises."""
    try:
        import pycolmap

        return bool(getattr(pycolmap, "has_cuda", False)) and pycolmap.get_num_cuda_devices() > 0
    except Exception:  # a CUDA build without a driver raises on the device query
        return False


@contextlib.contextmanager
def redirect_native_stderr(path: Path):
    """Send everything written to file descriptor 2 (glog included) to ``path``."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(path, "ab") as log:
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
