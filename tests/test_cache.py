"""The stage cache: entries round-trip, keys follow content and options, locks exclude, and a
reconstruction from cached features and matches equals one computed from scratch."""

import numpy as np
import pytest

from harness.cache import StageCache, feature_key, file_digest, lock, match_key
from harness.config import ReconstructionOptions
from harness.reconstruct import main as reconstruct
from harness.stats import database_statistics, model_statistics


def test_features_and_matches_round_trip(tmp_path):
    import pycolmap

    c = StageCache(tmp_path)
    kp = np.arange(12, dtype=np.float32).reshape(2, 6)
    desc = np.arange(256, dtype=np.uint8).reshape(2, 128)
    assert c.get_features("k1") is None
    c.put_features("k1", kp, desc, "SIFT")
    got = c.get_features("k1")
    assert np.array_equal(got[0], kp) and np.array_equal(got[1], desc) and got[2] == "SIFT"
    geometry = pycolmap.TwoViewGeometry()
    geometry.inlier_matches = np.array([[0, 1]], np.uint32)
    c.put_matches("m1", np.array([[0, 1], [1, 0]], np.uint32), geometry)
    m, g = c.get_matches("m1")
    assert m.shape == (2, 2) and np.array_equal(g.inlier_matches, [[0, 1]])
    c.put_matches("m2", None, None)  # a pair with no matches is cached too
    assert c.get_matches("m2") == (None, None)
    assert not list(tmp_path.rglob("*.tmp"))


def test_keys_follow_content_and_options_only(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    a.write_bytes(b"same")
    b.write_bytes(b"same")
    assert file_digest(a) == file_digest(b)
    b.write_bytes(b"different")
    assert file_digest(a) != file_digest(b)
    k = feature_key("d", {"sift": ()}, "4.2.1")
    assert k == feature_key("d", {"sift": ()}, "4.2.1")
    assert k != feature_key("d", {"sift": (("peak_threshold", 0.01),)}, "4.2.1")
    assert k != feature_key("d", {"sift": ()}, "4.3.0")
    assert match_key("a", "b", {}, "4.2.1") != match_key("b", "a", {}, "4.2.1")  # ordered pairs


def test_lock_excludes_a_second_holder(tmp_path):
    with lock(tmp_path / "x.lock"):
        with pytest.raises(BlockingIOError):
            with lock(tmp_path / "x.lock", blocking=False):
                pass
    with lock(tmp_path / "x.lock", blocking=False):
        pass


@pytest.mark.slow
def test_cached_reconstruction_equals_uncached(cache_layout, tiny_scene, tmp_path):
    from harness.capture import make_capture
    from harness.config import CaptureOptions

    # 320 x 240 at 15 degrees: small, but enough for the mapper to make a model.
    capture = CaptureOptions(angle_step=15.0, resolution=(320, 240), spp=4, noise=0.005)
    images = make_capture(cache_layout, tiny_scene, capture, seed=0).path / "images"
    opts = ReconstructionOptions()
    cache = StageCache(tmp_path / "cache")
    runs = {}
    for name, c in (("none", None), ("cold", cache), ("warm", cache)):
        result = reconstruct(images, tmp_path / name, opts, seed=0, cache=c)
        import pycolmap

        rec = pycolmap.Reconstruction(str(result.model_dir))
        runs[name] = (database_statistics(tmp_path / name / "database.db"), model_statistics(rec), result.counts)
    assert runs["cold"][:2] == runs["none"][:2] == runs["warm"][:2]
    assert runs["cold"][2] == {"extracted": 24, "matched_pairs": 72}
    assert runs["warm"][2] == {"extracted": 0, "matched_pairs": 0}
