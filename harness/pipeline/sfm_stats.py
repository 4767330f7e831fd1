"""Statistics of one cell: the paper's early feature-matching figures and model diagnostics.

Early figures (paper Sec. II.A) are taken from COLMAP's database for the first three images in
turntable order and for all consecutive pairs around the ring (last view to first included):

* ``features``: mean keypoints extracted per image;
* ``putative``: mean descriptor matches per consecutive pair (images 0-1 and 1-2 for ``first3``);
* ``inliers``: mean geometrically verified matches per consecutive pair;
* ``pct_matched = 100 putative / features`` and ``pct_inliers = 100 inliers / putative``,
  ratios of the means.

Model diagnostics (seed 000): registered images, 3D points, mean reprojection error, mean track
length and the track-length histogram in bins 2, 3, 4-6, 7-11, 12+ images.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

TRACK_BINS = (("2", 2, 2), ("3", 3, 3), ("4_6", 4, 6), ("7_11", 7, 11), ("12plus", 12, None))


def match_percentages(features: float, putative: float, inliers: float) -> tuple[float, float]:
    """``(percent matched, percent inliers)``; NaN where the denominator is zero."""
    pct_matched = 100.0 * putative / features if features > 0 else math.nan
    pct_inliers = 100.0 * inliers / putative if putative > 0 else math.nan
    return pct_matched, pct_inliers


def summarise_pairs(features: list[int], pairs: list[tuple[int, int, int, int]], prefix: str) -> dict:
    """Mean features over ``features`` and mean putative / inliers over ``pairs``.

    ``pairs`` holds ``(i, j, putative, inliers)``. Keys are ``{prefix}_features`` etc.
    """
    f = float(np.mean(features)) if features else math.nan
    p = float(np.mean([q[2] for q in pairs])) if pairs else math.nan
    n = float(np.mean([q[3] for q in pairs])) if pairs else math.nan
    pm, pi = match_percentages(f, p, n) if pairs and features else (math.nan, math.nan)
    return {f"{prefix}_features": f, f"{prefix}_putative": p, f"{prefix}_inliers": n,
            f"{prefix}_pct_matched": pm, f"{prefix}_pct_inliers": pi}


def track_length_histogram(lengths) -> dict[str, int]:
    """Counts of 3D points per track-length bin (2, 3, 4-6, 7-11, 12+ images)."""
    lengths = np.asarray(list(lengths), int)
    out = {}
    for name, lo, hi in TRACK_BINS:
        sel = lengths >= lo if hi is None else (lengths >= lo) & (lengths <= hi)
        out[f"tracks_{name}"] = int(np.sum(sel))
    return out


def database_counts(database: Path, pairs: list[tuple[int, int]] | None = None):
    """Images in name order, keypoints per image, and ``(i, j, putative, inliers)`` per pair.

    ``pairs`` index the name-ordered images; by default every consecutive pair around the ring
    (last view to first included when there are more than two).
    """
    import pycolmap

    db = pycolmap.Database.open(str(database))
    try:
        images = sorted(db.read_all_images(), key=lambda im: im.name)
        features = [db.num_keypoints_for_image(im.image_id) for im in images]
        n = len(images)
        if pairs is None:
            pairs = [(i, (i + 1) % n) for i in range(n if n > 2 else n - 1)]
        counts = []
        for i, j in pairs:
            a, b = images[i].image_id, images[j].image_id
            putative = db.read_matches(a, b).shape[0] if db.exists_matches(a, b) else 0
            inliers = (db.read_two_view_geometry(a, b).inlier_matches.shape[0]
                       if db.exists_two_view_geometry(a, b) else 0)
            counts.append((i, j, putative, inliers))
    finally:
        db.close()
    return [im.name for im in images], features, counts


def database_statistics(database: Path, n_first: int = 3) -> dict:
    """Early feature/match statistics from a COLMAP database (images in name order)."""
    names, features, ring = database_counts(database)
    k = min(n_first, len(names))
    first = [p for p in ring if p[0] < k - 1 and p[1] == p[0] + 1]
    out = summarise_pairs(features[:k], first, "first3")
    out.update(summarise_pairs(features, ring, "all"))
    return out


def model_statistics(rec) -> dict:
    """Diagnostics of a pycolmap Reconstruction (NaN / 0 when ``rec`` is None)."""
    empty = {"registered": 0, "points3D": 0, "mean_reproj_error_px": math.nan,
             "mean_track_length": math.nan}
    empty.update(track_length_histogram([]))
    if rec is None:
        return empty
    lengths = [p.track.length() for p in rec.points3D.values()]
    out = {
        "registered": rec.num_reg_images(),
        "points3D": rec.num_points3D(),
        "mean_reproj_error_px": float(rec.compute_mean_reprojection_error()) if lengths else math.nan,
        "mean_track_length": float(np.mean(lengths)) if lengths else math.nan,
    }
    out.update(track_length_histogram(lengths))
    return out
