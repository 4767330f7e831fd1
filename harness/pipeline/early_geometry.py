"""The geometry of the first images: candidate early predictors beside the paper's counts (issue 32).

The paper's rule reads feature and match counts of the first three images. What those images
also say, in a second or so and still without mapping the capture:

* ``first3_coverage_pct``: how much of each image the verified matches of pairs 0-1 and 1-2
  cover, as the percentage of the cells of an 8 x 6 grid over the image holding at least one
  inlier keypoint, averaged over the first three images (matches bunched on one corner
  constrain a pose less than as many spread over the frame);
* a **three-view mini-reconstruction**: COLMAP's incremental mapper on the first three images
  alone (the cell's own mapping options and seed), read as ``first3_mini_registered`` (of 3),
  ``first3_mini_points``, ``first3_mini_reproj_px`` (mean reprojection error),
  ``first3_mini_track_length`` (mean images per point) and ``first3_tri_angle_deg``, the
  median over its points of the widest angle between the rays from the point to the cameras
  that see it (COLMAP's triangulation angle: the depth a baseline resolves).

The triangulation angle is read from the mini-reconstruction, not from the database's two-view
geometry: on a planar-looking first pair COLMAP keeps a homography, whose decomposition is
ambiguous (measured on the paper rig's cuboid: 41 degrees from the homography against 8.7 in
the reconstruction, for a 9-degree step).

:func:`grid_coverage` and :func:`max_ray_angle_deg` are pure functions with hand-worked tests;
:func:`model_geometry` reads zero reprojection error on an exact synthetic model and
:func:`first_images_geometry` recovers a synthetic dataset's triangulation angles
(tests/pipeline/test_early_geometry.py).
"""

from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

import numpy as np

#: Columns x rows of the coverage grid over each image.
GRID = (8, 6)
COLUMNS = ("first3_coverage_pct", "first3_mini_registered", "first3_mini_points", "first3_mini_reproj_px",
           "first3_mini_track_length", "first3_tri_angle_deg")


def grid_coverage(xy, width: float, height: float, grid: tuple[int, int] = GRID) -> float:
    """Percent of the ``grid`` cells (columns x rows over a ``width`` x ``height`` image) holding
    at least one of the points ``xy`` (N x 2, pixels); points outside the image are ignored."""
    if width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive, got {width} x {height}")
    xy = np.asarray(xy, float).reshape(-1, 2)
    inside = (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)
    col = np.floor(xy[inside, 0] * grid[0] / width).astype(int)
    row = np.floor(xy[inside, 1] * grid[1] / height).astype(int)
    return 100.0 * len(set(zip(col.tolist(), row.tolist()))) / (grid[0] * grid[1])


def max_ray_angle_deg(point, centres) -> float:
    """The widest angle (degrees) at ``point`` between the rays to any two of ``centres``; NaN
    with fewer than two centres."""
    rays = np.asarray(centres, float).reshape(-1, 3) - np.asarray(point, float)
    if len(rays) < 2:
        return math.nan
    unit = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    cos = np.clip(unit @ unit.T, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos.min())))


def model_geometry(rec, prefix: str = "first3_mini") -> dict:
    """A (mini-)reconstruction's registered images, points, mean reprojection error, mean track
    length and median triangulation angle; zeros and NaN for ``None`` or an empty model."""
    out = {f"{prefix}_registered": 0, f"{prefix}_points": 0, f"{prefix}_reproj_px": math.nan,
           f"{prefix}_track_length": math.nan, "first3_tri_angle_deg": math.nan}
    if rec is None:
        return out
    out[f"{prefix}_registered"] = rec.num_reg_images()
    points = list(rec.points3D.values())
    if not points:
        return out
    centres = {i: rec.images[i].projection_center() for i in rec.reg_image_ids()}
    angles = [max_ray_angle_deg(p.xyz, [centres[e.image_id] for e in p.track.elements]) for p in points]
    out.update({f"{prefix}_points": len(points),
                f"{prefix}_reproj_px": float(rec.compute_mean_reprojection_error()),
                f"{prefix}_track_length": float(np.mean([p.track.length() for p in points])),
                "first3_tri_angle_deg": float(np.nanmedian(angles))})
    return out


def _inlier_coverage(db, images) -> float:
    """Mean coverage of the first images by the verified inliers of their consecutive pairs."""
    points: dict[int, list] = {im.image_id: [] for im in images}
    for a, b in zip(images, images[1:]):
        if not db.exists_two_view_geometry(a.image_id, b.image_id):
            continue
        m = db.read_two_view_geometry(a.image_id, b.image_id).inlier_matches
        if len(m):
            points[a.image_id].append(db.read_keypoints(a.image_id)[m[:, 0], :2])
            points[b.image_id].append(db.read_keypoints(b.image_id)[m[:, 1], :2])
    values = []
    for im in images:
        cam = db.read_camera(im.camera_id)
        xy = np.concatenate(points[im.image_id]) if points[im.image_id] else np.zeros((0, 2))
        values.append(grid_coverage(xy, cam.width, cam.height))
    return float(np.mean(values)) if values else math.nan


def first_images_geometry(database: Path, mapping_options=None, n_first: int = 3) -> dict:
    """The coverage and the mini-reconstruction of the first ``n_first`` images (name order) of a
    COLMAP database that holds their features and verified matches. ``mapping_options``: the
    cell's pycolmap ``IncrementalPipelineOptions`` (its seed and threads), or those of a cell with
    default options and seed 0. The database is read, never changed."""
    import pycolmap

    db = pycolmap.Database.open(str(database))
    try:
        images = sorted(db.read_all_images(), key=lambda im: im.name)[:n_first]
        coverage = _inlier_coverage(db, images) if images else math.nan
    finally:
        db.close()
    out = {"first3_coverage_pct": coverage}
    if mapping_options is None:
        from harness.options import ReconstructionOptions
        from harness.pipeline.reconstruct import mapping_options as cell_mapping

        mapping_options = cell_mapping(ReconstructionOptions(), 0)  # a default cell's: one thread, seed 0
    options = copy.deepcopy(mapping_options)  # the cell's own options stay as they were
    options.image_names = [im.name for im in images]
    options.extract_colors = False  # the mapper reads no image
    with tempfile.TemporaryDirectory(prefix="harness-mini-") as tmp:
        models = pycolmap.incremental_mapping(str(database), tmp, tmp, options) if len(images) >= 2 else {}
    best = max(models.values(), key=lambda r: (r.num_reg_images(), r.num_points3D()), default=None)
    out.update(model_geometry(best))
    return out
