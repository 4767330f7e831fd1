"""The stage cache: entries round-trip, keys follow content and options, locks exclude, and a
reconstruction from cached features and matches equals one computed from scratch."""

import numpy as np
import pytest

from harness.options import ReconstructionOptions
from harness.pipeline.reconstruct import main as reconstruct
from harness.pipeline.sfm_stats import database_statistics, model_statistics
from harness.store.cache import StageCache, file_digest, lock
from harness.store.keys import feature_key, match_key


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
    from harness.options import CaptureOptions
    from harness.render.capture import make_capture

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


@pytest.mark.slow
def test_a_pairs_matches_do_not_depend_on_the_batch(cache_layout, tiny_scene, tmp_path):
    """A pair matched alone, inside its ring's batch and in reverse batch order gives the same
    putative matches and the same verified geometry, byte for byte: so a cached pair (matched in
    another cell's batch) stands for the pair recomputed in this one. Matching with more threads
    is not promised to reproduce (it once differed in CI), so it is keyed apart instead."""
    import shutil

    import pycolmap

    from harness.options import CaptureOptions
    from harness.pipeline.reconstruct import _matching_identity, extract, match_pairs, ring_pairs
    from harness.render.capture import make_capture

    capture = CaptureOptions(angle_step=15.0, resolution=(320, 240), spp=4, noise=0.005)
    images = make_capture(cache_layout, tiny_scene, capture, seed=0).path / "images"
    names = sorted(p.name for p in images.glob("*.png"))[:8]
    features = tmp_path / "features.db"
    extract(features, images, names, ReconstructionOptions())
    ring = ring_pairs(names, 3)

    def matched(pairs, tag):
        db = tmp_path / f"{tag}.db"
        shutil.copy(features, db)
        match_pairs(db, pairs, tmp_path / f"{tag}.txt", ReconstructionOptions(), seed=0)
        d = pycolmap.Database.open(str(db))
        try:
            ids = {im.name: im.image_id for im in d.read_all_images()}
            out = {}
            for a, b in pairs:
                g = d.read_two_view_geometry(ids[a], ids[b])
                out[a, b] = (d.read_matches(ids[a], ids[b]).tobytes(), g.inlier_matches.tobytes(), int(g.config),
                             np.asarray(g.F).tobytes())
            return out
        finally:
            d.close()

    def differences(got, want):  # which pair and which field, not pages of bytes
        fields = ("matches", "inlier matches", "configuration", "F")
        return [(pair, f) for pair in want for f, x, y in zip(fields, got[pair], want[pair]) if x != y]

    batch = matched(ring, "batch")
    assert sum(len(m[1]) > 0 for m in batch.values()) >= len(ring) // 2, "too few verified pairs to test"
    assert differences(matched(ring[::-1], "reverse"), batch) == []
    one, two = (_matching_identity(ReconstructionOptions(num_threads=n), 0) for n in (1, 2))
    assert one == _matching_identity(ReconstructionOptions(), 0) and "num_threads" not in one
    assert match_key("a", "b", one, "4.2.1") != match_key("a", "b", two, "4.2.1")
    for i, pair in enumerate((ring[0], ring[len(ring) // 2])):
        assert differences(matched([pair], f"alone{i}"), {pair: batch[pair]}) == []
