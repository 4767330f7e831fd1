"""Class 6 of the reliability issue: a value that would fail every cell is refused before any
work, with exit 2, the key path and what is accepted; nothing is written."""

import pytest
from conftest import snapshot

from harness.cli import main
from harness.sweep.parser import load_sweep

BASE = "name: s\nscene: {type: cuboid}\n"


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def refused(sandbox, capsys, text, *extra, binary=False):
    p = sandbox / "s.yaml"
    p.write_bytes(text) if binary else p.write_text(text)
    before = snapshot(sandbox)
    code = main(["sweep", str(p), "--no-progress", *extra])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert snapshot(sandbox) == before  # nothing written: no results/, no cache
    return err


@pytest.mark.parametrize("text, fragments", [
    (BASE + "capture: {distance_mm: 1e300}\n", ["capture.distance_mm: 1e+300 is not accepted", "(1, 100000]"]),
    (BASE + "seeds: [1e23]\n", ["seeds[0]: 1e+23 is not accepted", "[0, 2147483647]"]),
    (BASE + "seeds: [0.5]\n", ["seeds[0]"]),
    (BASE + "reconstruction: {sift: {octave_resolution: 0}}\n",
     ["reconstruction.sift.octave_resolution: 0 rejected by pycolmap: octave_resolution > 0"]),
    (BASE + "reconstruction: {sift: {octave_resolution: [3, 0]}}\n",
     ["reconstruction.sift.octave_resolution: 0 rejected by pycolmap"]),
    (BASE + "reconstruction: {max_num_features: 1e12}\n", ["reconstruction.max_num_features", "[16, 1000000]"]),
    (BASE + "reconstruction: {sift: {max_num_features: 1e12}}\n", ["reconstruction.sift.max_num_features"]),
    (BASE + "reconstruction: {mapper: {min_model_size: -5}}\n", ["reconstruction.mapper.min_model_size",
                                                                  "min_model_size >= 0"]),
    (BASE + "reconstruction: {verification: {min_inlier_ratio: 3}}\n",
     ["reconstruction.verification.min_inlier_ratio: 3 is not accepted", "[0, 1]"]),
    ("name: s\nscene: {type: cuboid}\nscene: {type: dragonfly}\n", ["duplicate key 'scene'", "line 2"]),
    ("name: s\nscene: {type: cuboid, albedo: 0.5, albedo: 0.7}\n", ["duplicate key 'albedo'"]),
    ("name: s\nscene:\n", ["scene: missing or empty"]),
    ("name: s\nscene: []\n", ["scene: missing or empty"]),
    ("name: s\nscene: {size_mm: [60, 40, 30]}\n", ["scene.type: missing"]),
    (BASE + "capture: {noise: '1e-3'}\n", ["capture.noise: '1e-3' is not accepted; expected a number"]),
    (BASE + "preprocess:\n  - {op: gaussian_blur, kernel: 100001}\n", ["preprocess[0].kernel", "255"]),
    (BASE + "preprocess:\n  - {op: resize, factor: 1e-9}\n", ["preprocess[0].factor", "[0.01, 1]"]),
    ("name: " + "x" * 300 + "\nscene: {type: cuboid}\n", ["name:", "up to 100"]),
    (BASE + "capture: {resolution: [160, 120]}\npreprocess:\n  - {op: resize, factor: [1.0, 0.1]}\n",
     ["preprocess[0].factor: 0.1 shrinks a 120-pixel side below 16 pixels"]),
])
def test_values_that_would_fail_every_cell(sandbox, capsys, text, fragments):
    err = refused(sandbox, capsys, text)
    for fragment in fragments:
        assert fragment in err, err
    assert err.startswith(str(sandbox / "s.yaml"))


def test_1e_minus_3_is_a_number_as_in_yaml_1_2(sandbox):
    (sandbox / "s.yaml").write_text(BASE + "capture: {noise: 1e-3, full_well: 2E4}\n")
    c = load_sweep(sandbox / "s.yaml").cells[0].config.capture
    assert c.noise == 0.001 and c.full_well == 20000.0


def test_a_non_utf8_file(sandbox, capsys):
    err = refused(sandbox, capsys, b"name: s\xff\xfe\nscene: {type: cuboid}\n", binary=True)
    assert "not UTF-8 text" in err


@pytest.mark.parametrize("override, fragment", [
    ("capture..angle_step=3", "is not a key path"),
    (".capture=3", "is not a key path"),
    ("capture.angle_step[x]=3", "is not a key path"),
    ("capture.angle_step", "expected KEY.PATH=VALUE"),
    ("capture.angle_step=[1, 2", "not valid YAML"),
    ("capture.angle_step=0.001", "360000 views"),
    ("preprocess[3].factor=0.5", "[3] is not in the sweep file"),
    ("scene={type: cuboid, type: cuboid}", "duplicate key"),
])
def test_malformed_set_overrides(sandbox, capsys, override, fragment):
    err = refused(sandbox, capsys, BASE + "capture: {angle_step: 15}\n", "--set", override)
    assert fragment in err, err


@pytest.mark.parametrize("flags, fragment", [
    (["--jobs", "0"], "--jobs 0: expected an integer >= 1"),
    (["--jobs", "-3"], "--jobs -3"),
    (["--cell-timeout", "nan"], "--cell-timeout nan"),
    (["--cell-timeout", "0"], "--cell-timeout 0"),
    (["--backend", "dask"], "--backend dask needs --scheduler"),
])
def test_bad_run_options_are_refused_even_with_dry_run(sandbox, capsys, flags, fragment):
    err = refused(sandbox, capsys, BASE, "--dry-run", *flags)
    assert fragment in err, err


def test_a_folder_or_a_missing_file_as_the_sweep_file(sandbox, capsys):
    assert main(["sweep", str(sandbox)]) == 2
    assert "is a folder; expected a sweep file" in capsys.readouterr().err
    assert main(["sweep", str(sandbox / "nope.yaml")]) == 2
    assert "cannot read: No such file or directory" in capsys.readouterr().err
