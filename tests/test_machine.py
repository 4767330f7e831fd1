"""The machine provenance and the pinned code paths (harness.machine, harness.render.variant)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from harness import machine

V2 = {"sse2", "sse4_1", "sse4_2", "ssse3", "popcnt"}
V3 = V2 | {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "movbe"}
V4 = V3 | {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}


@pytest.mark.parametrize("flags, expected", [
    (set(), ""), ({"sse2"}, "x86-64"), (V2, "x86-64-v2"), (V3, "x86-64-v3"), (V4, "x86-64-v4"),
    (V4 - {"fma"}, "x86-64-v2"),  # AVX-512 without FMA is not v3, so not v4
    (V3 - {"sse4_2"}, "x86-64"),  # each level needs every level below it
])
def test_level_from_cpu_flags(flags, expected):
    assert machine.level(flags) == expected


def test_pinning_follows_the_environment_and_the_cpu(monkeypatch):
    from harness.errors import ConfigError

    monkeypatch.setattr(machine, "cpu", lambda: {"model": "m", "level": "x86-64-v3", "flags": frozenset(V3)})
    monkeypatch.setenv(machine.PIN_ENV, "v3")
    monkeypatch.delenv(machine.PIN_ENV)
    assert machine.pin_level() == "x86-64-v3" and machine.llvm_pin_target()[0] == "haswell"
    for off in ("0", "false", "off"):
        monkeypatch.setenv(machine.PIN_ENV, off)
        assert not machine.pinned() and machine.llvm_pin_target() is None
    monkeypatch.setenv(machine.PIN_ENV, "v4")
    assert machine.pin_level() == "x86-64-v3", "v4 on an AVX2-only CPU falls back to v3"
    monkeypatch.setattr(machine, "cpu", lambda: {"model": "m", "level": "x86-64-v4", "flags": frozenset(V4)})
    assert machine.pin_level() == "x86-64-v4" and machine.llvm_pin_target()[2] == 16
    monkeypatch.setenv(machine.PIN_ENV, "v3")
    assert machine.pin_level() == "x86-64-v3" and machine.llvm_pin_target()[2] == 8
    monkeypatch.setenv(machine.PIN_ENV, "v5")
    with pytest.raises(ConfigError, match="HARNESS_PIN"):
        machine.pin_level()
    monkeypatch.setenv(machine.PIN_ENV, "1")
    monkeypatch.setattr(machine, "cpu", lambda: {"model": "m", "level": "x86-64-v2", "flags": frozenset(V2)})
    assert not machine.pinned(), "a CPU without AVX2 cannot run the pinned code"


def test_render_code_keys_renders_by_variant_and_target(monkeypatch):
    monkeypatch.setattr(machine, "cpu", lambda: {"model": "Xeon", "level": "x86-64-v4", "flags": frozenset(V4)})
    monkeypatch.setenv(machine.PIN_ENV, "v3")
    assert machine.render_code("scalar_rgb") == "scalar_rgb"
    assert machine.render_code("cuda_ad_rgb") == "cuda_ad_rgb"
    pinned = machine.render_code("llvm_ad_rgb")
    assert pinned == "llvm_ad_rgb:haswell/8"
    monkeypatch.setenv(machine.PIN_ENV, "0")
    host = machine.render_code("llvm_ad_rgb")
    assert host != pinned and "Xeon" in host and "x86-64-v4" in host
    monkeypatch.setenv(machine.PIN_ENV, "v4")
    assert machine.render_code("llvm_ad_rgb") == "llvm_ad_rgb:skylake-avx512/16"
    monkeypatch.setenv(machine.PIN_ENV, "0")
    row = machine.provenance("llvm_ad_rgb")
    assert row["cpu_model"] == "Xeon" and row["cpu_level"] == "x86-64-v4" and row["pinned"] is False


def test_the_command_line_pins_openblas_before_pycolmap_loads():
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", machine.PIN_ENV)}
    code = "import harness.cli, os, pycolmap; print(os.environ.get('OPENBLAS_CORETYPE'))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    expected = machine.TARGETS[machine.pin_level()][1] if machine.pinned() else "None"
    assert out.stdout.strip() == expected
    front_door = "import harness, os, pycolmap; print(os.environ.get('OPENBLAS_CORETYPE'))"
    out = subprocess.run([sys.executable, "-c", front_door], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "None"  # importing harness itself sets nothing
    env["OPENBLAS_CORETYPE"] = "Zen"  # a user's own choice is kept
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "Zen"


@pytest.mark.slow
def test_mitsuba_compiles_for_the_pinned_target():
    """In a child (the probe may set DRJIT_LIBLLVM_PATH): after harness.render.variant.mitsuba(), Dr.Jit's
    LLVM back end compiles for the pinned target; HARNESS_PIN=0 leaves it at the host's."""
    code = ("from harness.render.variant import mitsuba, choose_variant; from harness import machine; mitsuba(); "
            "fns = machine._drjit_core(); print(choose_variant(), f\"{fns['cpu']().decode()}/{fns['width']()}\")")
    env = {k: v for k, v in os.environ.items() if k not in (machine.PIN_ENV, "HARNESS_MITSUBA_VARIANT")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    variant, _, target = out.stdout.strip().partition(" ")
    if variant != "llvm_ad_rgb":
        pytest.skip(f"Mitsuba runs {variant} here")
    name, _, width = machine.llvm_pin_target()
    assert target == f"{name}/{width}"
    env[machine.PIN_ENV] = "0"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip().partition(" ")[2] != f"{name}/{width}"
    if machine.cpu()["level"] == "x86-64-v4":
        env[machine.PIN_ENV] = "v4"
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert out.stdout.strip().partition(" ")[2] == "skylake-avx512/16"


def test_sample_chunks_are_powers_of_two_that_fit_a_block(monkeypatch):
    from harness.render import variant as rig

    monkeypatch.setattr(machine, "llvm_block_size", lambda: 16384)
    assert rig.sample_chunks(16, "llvm_ad_rgb") == [16]
    assert rig.sample_chunks(12, "llvm_ad_rgb") == [8, 4]
    assert rig.sample_chunks(7, "llvm_ad_rgb") == [4, 2, 1]
    assert rig.sample_chunks(1, "llvm_ad_rgb") == [1]
    assert sum(rig.sample_chunks(4095, "llvm_ad_rgb")) == 4095
    assert rig.sample_chunks(4, "cuda_ad_rgb") == [1, 1, 1, 1], "GPU atomics: one-sample passes"
    assert rig.sample_chunks(5, "scalar_rgb") == [4, 1]
    monkeypatch.setattr(machine, "llvm_block_size", lambda: 0)
    assert rig.sample_chunks(3, "llvm_ad_rgb") == [1, 1, 1], "an unknown block size: passes"
    monkeypatch.setattr(machine, "llvm_block_size", lambda: 4)
    assert rig.sample_chunks(16, "llvm_ad_rgb") == [4, 4, 4, 4]


def test_sift_device_follows_cuda_and_keys_name_only_a_gpu(monkeypatch):
    from harness.options import ReconstructionOptions
    from harness.pipeline import reconstruct
    from harness.pipeline.reconstruct import StageError, _extraction_identity, _matching_identity, device_name

    auto, cpu, cuda = (ReconstructionOptions(device=d) for d in ("auto", "cpu", "cuda"))
    monkeypatch.setattr(reconstruct, "cuda_available", lambda: False)
    assert device_name(auto) == device_name(cpu) == "cpu"
    with pytest.raises(StageError, match="pycolmap-cuda12"):
        device_name(cuda)
    cpu_keys = (_extraction_identity(auto), _matching_identity(auto, 0))
    assert "device" not in cpu_keys[0] and "device" not in cpu_keys[1], "CPU entries keep their old keys"
    monkeypatch.setattr(reconstruct, "cuda_available", lambda: True)
    assert device_name(auto) == device_name(cuda) == "cuda" and device_name(cpu) == "cpu"
    assert _extraction_identity(auto)["device"] == "cuda" and _matching_identity(auto, 0)["device"] == "cuda"


def test_cuda_probe_never_raises_on_a_cpu_build():
    import pycolmap

    from harness.pipeline.reconstruct import cuda_available

    assert cuda_available() == (bool(getattr(pycolmap, "has_cuda", False)) and pycolmap.get_num_cuda_devices() > 0)


def test_sift_on_cuda_without_it_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    from harness.cli import main
    from harness.pipeline import reconstruct

    monkeypatch.setattr(reconstruct, "cuda_available", lambda: False)
    sweep = tmp_path / "gpu.yaml"
    sweep.write_text("name: gpu\nscene: {type: cuboid}\ncapture: {resolution: [64, 48], angle_step: 90}\n"
                     "reconstruction: {device: cuda}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--cache", str(tmp_path / "cache")]) == 2
    err = capsys.readouterr().err
    assert "reconstruction.device: 'cuda' needs pycolmap built with CUDA" in err and "Traceback" not in err
    assert not out.exists() and not (tmp_path / "cache").exists()
    sweep.write_text(sweep.read_text().replace("cuda", "tpu"))
    assert main(["sweep", str(sweep), "--out", str(out), "--cache", str(tmp_path / "cache")]) == 2
    assert "tpu" in capsys.readouterr().err


def test_a_bad_pin_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    from harness.cli import main

    monkeypatch.setenv(machine.PIN_ENV, "v9")
    sweep = tmp_path / "pin.yaml"
    sweep.write_text("name: pin\nscene: {type: cuboid}\ncapture: {resolution: [64, 48], angle_step: 90}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--cache", str(tmp_path / "cache")]) == 2
    err = capsys.readouterr().err
    assert "HARNESS_PIN='v9'" in err and "Traceback" not in err
    assert not out.exists() and not (tmp_path / "cache").exists()


def test_the_cuda_variant_is_probed_first_where_a_driver_is_loaded(monkeypatch):
    from harness import machine as m
    from harness.render import variant

    tried = []
    monkeypatch.delenv("HARNESS_MITSUBA_VARIANT", raising=False)
    monkeypatch.setattr(variant, "_probe", lambda v, env: tried.append(v) or v == "llvm_ad_rgb")
    monkeypatch.setattr(variant, "find_libllvm", lambda: "/usr/lib/libLLVM.so.19")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", os.environ.get("DRJIT_LIBLLVM_PATH", ""))  # restored after
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH")
    for gpu, expected in ((True, ["cuda_ad_rgb", "llvm_ad_rgb"]), (False, ["llvm_ad_rgb"])):
        tried.clear()
        variant.choose_variant.cache_clear()
        monkeypatch.setattr(m, "gpu_present", lambda gpu=gpu: gpu)
        assert variant.choose_variant() == "llvm_ad_rgb" and tried == expected
    tried.clear()
    variant.choose_variant.cache_clear()
    monkeypatch.setattr(m, "gpu_present", lambda: True)
    monkeypatch.setattr(variant, "_probe", lambda v, env: tried.append(v) or v == "cuda_ad_rgb")
    assert variant.choose_variant() == "cuda_ad_rgb" and tried == ["cuda_ad_rgb"]
    variant.choose_variant.cache_clear()


def test_a_target_that_fails_its_probe_falls_back_to_the_host_then_scalar(monkeypatch):
    from harness import machine as m
    from harness.render import variant

    monkeypatch.delenv("HARNESS_MITSUBA_VARIANT", raising=False)
    # setenv, not delenv: the fallback writes os.environ itself, and monkeypatch must restore
    # the variable as it was (a leaked HARNESS_PIN=0 would unpin every later child process).
    monkeypatch.setenv(m.PIN_ENV, os.environ.get(m.PIN_ENV, "1"))
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", os.environ.get("DRJIT_LIBLLVM_PATH", ""))  # restored after
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH")
    monkeypatch.setattr(m, "gpu_present", lambda: False)
    monkeypatch.setattr(m, "pinned", lambda: os.environ.get(m.PIN_ENV, "1") != "0")
    monkeypatch.setattr(variant, "find_libllvm", lambda: "/usr/lib/libLLVM.so.19")
    monkeypatch.setattr(variant, "_probe", lambda v, env: env.get(m.PIN_ENV) == "0")  # only the host target works
    variant.choose_variant.cache_clear()
    assert variant.choose_variant() == "llvm_ad_rgb" and os.environ[m.PIN_ENV] == "0"
    monkeypatch.setenv(m.PIN_ENV, "1")
    monkeypatch.setattr(variant, "_probe", lambda v, env: False)
    variant.choose_variant.cache_clear()
    assert variant.choose_variant() == "scalar_rgb"
    variant.choose_variant.cache_clear()


def test_no_test_leaves_the_pin_turned_off():
    """Runs after the fallback test above: the process environment is as it was."""
    assert os.environ.get("HARNESS_PIN", "1") != "0"


@pytest.mark.slow
def test_a_multi_sample_render_has_the_same_bits_with_any_thread_count():
    import drjit as dr

    from harness.options import CaptureOptions
    from harness.render.rig import Renderer, sample_chunks
    from harness.subjects import subject_for
    from harness.subjects.cuboid import CuboidOptions

    renderer = Renderer(subject_for(CuboidOptions()), CaptureOptions(resolution=(96, 72), spp=12))
    try:
        if not renderer.mi.variant().startswith("llvm"):
            pytest.skip(f"Mitsuba runs {renderer.mi.variant()} here")
        assert sample_chunks(12, renderer.mi.variant()) == [8, 4]
        scene = renderer.mi.load_dict(renderer.scene_dict(30.0))
        threads = dr.thread_count()
        images = []
        try:
            for n in (1, 3, threads):
                dr.set_thread_count(n)
                images.append(renderer.radiance(scene, 30.0))
        finally:
            dr.set_thread_count(threads)
        assert images[0].std() > 0.01
        assert all(np.array_equal(images[0], im) for im in images[1:])
    finally:
        renderer.close()


def test_blas_coretype_names_the_one_core_or_each_copy_s():
    assert machine.blas_coretype({"numpy": "Haswell", "scipy": "Haswell"}) == "Haswell"
    assert machine.blas_coretype({"scipy": "Haswell", "numpy": "SkylakeX"}) == "numpy:SkylakeX,scipy:Haswell"


def test_blas_cores_reads_the_maps_of_the_process(tmp_path):
    assert machine.blas_cores(tmp_path / "missing") == {}
    maps = tmp_path / "maps"  # a copy that is not loaded here is skipped, never loaded
    maps.write_text("7f00-7f01 r-xp 00000000 08:01 1 /nowhere/numpy.libs/libscipy_openblas64_-x.so\n")
    assert machine.blas_cores(maps) == {}
    import numpy  # noqa: F401 (loads numpy's copy, if not loaded)

    cores = machine.blas_cores()
    assert cores.get("numpy") and all(cores.values())


def test_importing_harness_changes_nothing_and_the_command_line_pins():
    """``import harness`` (a notebook's) pins nothing and warns of nothing, whatever came first;
    the command line (``harness.cli``) and the worker pin OpenBLAS before they load numpy. Where
    numpy was loaded before the pin its copy runs the host's kernels, the row says so, and the
    pin warns (on a CPU whose own core is the pinned one, the two agree and nothing is said)."""
    if not machine.pinned():
        pytest.skip("nothing is pinned on this CPU")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", machine.PIN_ENV)}
    host = subprocess.run([sys.executable, "-c", "import numpy, harness.machine as m, json; "
                           "print(json.dumps(m.blas_cores()))"], env=env, capture_output=True, text=True,
                          check=True)
    own = json.loads(host.stdout)["numpy"]
    pin = machine.TARGETS[machine.pin_level()][1]

    def run(before: str, during: str):
        code = (f"import warnings, json\n{before}\nwith warnings.catch_warnings(record=True) as w:\n"
                f"    warnings.simplefilter('always')\n    import harness, harness.machine as m\n    {during}\n"
                "print(json.dumps([m.blas_cores(), m.provenance('scalar_rgb')['blas_coretype'], "
                "[str(x.message) for x in w]]))")
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        return json.loads(out.stdout)

    cores, column, warned = run("", "import numpy")  # a notebook: nothing pinned, nothing said
    assert cores["numpy"] == own and column == own and warned == []
    cores, column, warned = run("import numpy", "import cv2")
    assert cores["numpy"] == own and warned == []
    cores, column, warned = run("", "import harness.cli, numpy")  # the command line pins first
    assert cores["numpy"] == pin and column == pin and warned == []
    cores, column, warned = run("import numpy", "import harness.cli, cv2")  # OpenCV's copy loads after the pin
    assert cores["numpy"] == own and cores["opencv_contrib_python_headless"] == pin
    if own.lower() == pin.lower():
        assert column == pin and warned == []
    else:
        assert column == f"numpy:{own},opencv_contrib_python_headless:{pin}" and len(warned) == 1
        assert f"numpy's runs {own}" in warned[0] and f"OPENBLAS_CORETYPE={pin}" in warned[0]


def test_a_notebook_imports_numpy_then_harness_without_a_warning():
    """The order every notebook has, with warnings as errors; matplotlib's backend and style are
    the caller's after a figure is drawn."""
    code = ("import numpy, matplotlib\nmatplotlib.use('pdf')\nimport harness\n"
            "from harness.analysis.plot import new_figure, styled\n"
            "@styled\ndef draw():\n    fig = new_figure((2, 2))\n    fig.subplots().plot([0, 1])\n"
            "    return fig\n"
            "draw()\nassert matplotlib.get_backend() == 'pdf', matplotlib.get_backend()\n"
            "assert matplotlib.rcParams['font.size'] == 10.0\nprint('ok')")
    out = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
