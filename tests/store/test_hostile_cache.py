"""Class 1 of the reliability issue: nothing in the cache can execute, and every entry carries a
checksum that is verified on read.

A hostile writer of a shared cache can at worst make harness recompute an entry: pickles are
never loaded, npz archives are read with allow_pickle=False, and a damaged entry is deleted."""

import io
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from harness.errors import CacheCorrupt
from harness.store.cache import StageCache, decode_matches, encode_matches
from harness.store.integrity import (
    load_npz,
    read_sealed_json,
    save_npz,
    verify_manifest,
    write_manifest,
    write_sealed_json,
)

PACKAGE = Path(__file__).resolve().parents[2] / "harness"


class _Payload:
    """Unpickling this would create a file: the proof that code ran."""

    def __init__(self, target):
        self.target = str(target)

    def __reduce__(self):
        return (Path.write_text, (Path(self.target), "code ran"))


def test_the_package_never_loads_anything_executable():
    """No pickle, no allow_pickle=True, no yaml.load without a safe loader, anywhere."""
    for src in PACKAGE.glob("*.py"):
        text = src.read_text()
        assert not re.search(r"^\s*(import pickle|from pickle|import cloudpickle)", text, re.M), src.name
        assert "pickle.load" not in text and "allow_pickle=True" not in text, src.name
        for call in re.findall(r"yaml\.load\([^)]*\)", text):
            assert "Loader=StrictLoader" in call, (src.name, call)
        assert "yaml.unsafe_load" not in text and "eval(" not in text, src.name


def test_a_pickle_planted_in_the_match_cache_does_not_run(tmp_path):
    cache = StageCache(tmp_path)
    proof = tmp_path / "pwned.txt"
    path = cache.match_path("ab" + "0" * 18)
    path.parent.mkdir(parents=True)
    path.write_bytes(pickle.dumps(_Payload(proof)))
    assert cache.get_matches("ab" + "0" * 18) is None  # treated as absent: recomputed
    assert not proof.exists()
    assert not path.exists()  # and the planted file is gone


def test_a_pickle_inside_an_npz_does_not_run(tmp_path):
    """An npz whose array is an object array (a pickle inside the zip) is refused, not loaded."""
    proof = tmp_path / "pwned.txt"
    buf = io.BytesIO()
    np.savez(buf, keypoints=np.array([_Payload(proof)], dtype=object))
    path = StageCache(tmp_path).feature_path("cd" + "0" * 18)
    path.parent.mkdir(parents=True)
    path.write_bytes(buf.getvalue())
    assert StageCache(tmp_path).get_features("cd" + "0" * 18) is None
    assert not proof.exists() and not path.exists()


def test_sealed_npz_round_trips_and_refuses_every_kind_of_damage(tmp_path):
    p = tmp_path / "a.npz"
    save_npz(p, x=np.arange(10, dtype=np.float32), name=np.array("SIFT"))
    z = load_npz(p)
    assert np.array_equal(z["x"], np.arange(10)) and str(z["name"]) == "SIFT"
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(CacheCorrupt, match="unreadable"):
        load_npz(p)
    # Same structure, different numbers (an edit that keeps the zip valid): checksum mismatch.
    buf = io.BytesIO()
    np.savez(buf, x=np.arange(10, dtype=np.float32) + 1, name=np.array("SIFT"),
             __sha256__=np.load(io.BytesIO(data))["__sha256__"])
    p.write_bytes(buf.getvalue())
    with pytest.raises(CacheCorrupt, match="checksum mismatch"):
        load_npz(p)
    np.savez(p, x=np.arange(3))  # written by something else: no checksum
    with pytest.raises(CacheCorrupt, match="no checksum"):
        load_npz(p)
    with pytest.raises(TypeError):
        save_npz(p, bad=np.array([object()], dtype=object))


def test_a_flipped_byte_anywhere_is_detected_or_harmless(tmp_path):
    """Flip each byte of a feature and a match entry in turn: the cache returns the original
    content exactly (the byte was zip metadata nothing reads) or nothing, never other numbers;
    a flip in the arrays themselves is always caught."""
    import pycolmap

    c = StageCache(tmp_path)
    kp, desc = np.arange(18, dtype=np.float32).reshape(3, 6), np.arange(384).reshape(3, 128).astype(np.uint8)
    g = pycolmap.TwoViewGeometry()
    g.config, g.F, g.inlier_matches = 2, np.eye(3), np.array([[0, 1]], np.uint32)
    m = np.array([[0, 1], [2, 2]], np.uint32)

    def put_f():
        c.put_features("k1", kp, desc, "SIFT")

    def same_f(got):
        return np.array_equal(got[0], kp) and np.array_equal(got[1], desc) and got[2] == "SIFT"

    def put_m():
        c.put_matches("m1", m, g)

    def same_m(got):
        return np.array_equal(got[0], m) and np.array_equal(got[1].F, np.eye(3)) and got[1].config == 2

    for put, path, get, same in ((put_f, c.feature_path("k1"), lambda: c.get_features("k1"), same_f),
                                 (put_m, c.match_path("m1"), lambda: c.get_matches("m1"), same_m)):
        put()
        clean = path.read_bytes()
        caught = 0
        for i in range(0, len(clean), 7):
            raw = bytearray(clean)
            raw[i] ^= 0xFF
            path.write_bytes(bytes(raw))
            got = get()
            assert got is None or same(got), (path.name, i)
            if got is None:
                caught += 1
                assert not path.exists()  # discarded, so it is recomputed
        assert caught > len(clean) // 7 // 2  # most bytes are content, and content is checked
        kpos = clean.find(kp.tobytes()[:24])
        path.write_bytes(clean[:kpos] + bytes([clean[kpos] ^ 1]) + clean[kpos + 1:]) if kpos > 0 else None
        if kpos > 0:
            assert get() is None


def test_a_feature_entry_naming_an_unknown_descriptor_type_is_discarded(tmp_path):
    c = StageCache(tmp_path)
    save_npz(c.feature_path("k2"), keypoints=np.ones((2, 6), np.float32), descriptors=np.ones((2, 128), np.uint8),
             type=np.array("__class__"))
    assert c.get_features("k2") is None


def test_a_zip_bomb_is_refused_before_it_is_inflated(tmp_path, monkeypatch):
    import harness.store.integrity as integrity

    p = tmp_path / "bomb.npz"
    save_npz(p, compress=True, zeros=np.zeros(10_000_000, np.uint8))  # 10 MB of zeros, ~10 kB on disk
    assert p.stat().st_size < 100_000
    monkeypatch.setattr(integrity, "MAX_ARCHIVE_BYTES", 1_000_000)
    with pytest.raises(CacheCorrupt, match="declares 10000"):
        load_npz(p)


def test_two_view_geometry_round_trips_field_by_field():
    import pycolmap

    g = pycolmap.TwoViewGeometry()
    g.config = 3
    g.E, g.F, g.H = np.eye(3) * 1.5, np.arange(9.0).reshape(3, 3), None
    q = np.array([0.1, 0.2, 0.3, 0.9]) / np.linalg.norm([0.1, 0.2, 0.3, 0.9])
    g.cam2_from_cam1 = pycolmap.Rigid3d(pycolmap.Rotation3d(q), np.array([1.0, -2.0, 0.5]))
    g.camera1 = pycolmap.Camera(model="SIMPLE_RADIAL", width=480, height=360, params=[94.4, 240, 180, 0.01],
                                camera_id=1)
    g.inlier_matches = np.array([[1, 2], [3, 4], [5, 9]], np.uint32)
    g.tri_angle = 0.25
    m = np.array([[1, 2], [3, 4], [5, 9], [7, 7]], np.uint32)
    m2, g2 = decode_matches({k: np.asarray(v) for k, v in encode_matches(m, g).items()})
    assert np.array_equal(m2, m)
    a, b = g.todict(), g2.todict()
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert np.array_equal(a[k], b[k]), k
        elif isinstance(a[k], dict):
            assert np.allclose(a[k]["params"], b[k]["params"]), k
        elif k in ("camera1", "camera2"):
            assert (a[k] is None) == (b[k] is None), k
        else:
            assert a[k] == b[k], k
    assert g2.camera1.model.name == "SIMPLE_RADIAL" and g2.camera1.width == 480
    assert decode_matches({k: np.asarray(v) for k, v in encode_matches(None, None).items()}) == (None, None)


def test_manifest_names_a_missing_resized_or_edited_file(tmp_path):
    (tmp_path / "images").mkdir()
    for i in range(3):
        (tmp_path / "images" / f"view_{i:03d}.png").write_bytes(bytes([i]) * 100)
    write_manifest(tmp_path, {"capture_key": "abc"})
    assert verify_manifest(tmp_path) == []
    (tmp_path / "images" / "view_000.png").unlink()
    (tmp_path / "images" / "view_001.png").write_bytes(b"x" * 50)
    (tmp_path / "images" / "view_002.png").write_bytes(b"y" * 100)
    problems = verify_manifest(tmp_path)
    assert any("view_000.png: missing" in p for p in problems)
    assert any("view_001.png: 50 bytes, 100 written" in p for p in problems)
    assert any("view_002.png: checksum mismatch" in p for p in problems)
    assert verify_manifest(tmp_path / "nowhere") == [f"{tmp_path / 'nowhere'}: incomplete (no manifest.json)"]


def test_sealed_json_detects_an_edit(tmp_path):
    p = tmp_path / "record.json"
    write_sealed_json(p, {"cell_id": "0000-x", "status": "ok", "mean_abs_pct_error": 0.3})
    assert read_sealed_json(p)["mean_abs_pct_error"] == 0.3
    p.write_text(p.read_text().replace("0.3", "0.1"))
    with pytest.raises(CacheCorrupt, match="checksum mismatch"):
        read_sealed_json(p)
    p.write_text("{not json")
    with pytest.raises(CacheCorrupt, match="not JSON"):
        read_sealed_json(p)
