"""Every column of the results table, described once: the registry the documentation's column
reference is generated from, and that a test holds every committed table to (a column without a
description fails it). A column is matched by a pattern; ``<L>`` is a length's name, ``<face>``
a plane's, ``<part>`` a subject's part, ``<name>`` a scale bar's, ``<k>`` a sphere's index,
``<path>`` a swept key path with its dots and brackets as underscores."""

from __future__ import annotations

import re

#: (patterns, unit, description), in the order the documentation lists them.
COLUMNS: tuple[tuple[tuple[str, ...], str, str], ...] = (
    (("cell_id",), "", "the cell's position, swept values, seed and configuration hash (its folder's name)"),
    (("config_hash",), "", "hash of the cell's whole configuration (a file the scene names counts by its content, not its path)"),
    (("seed",), "", "the seed of the sensor noise, the drifts and RANSAC"),
    (("scene", "rig"), "", "the scene's label (a list of scenes) and the rig"),
    (("trial_vary",), "", "a sweep with trials: what each seed draws besides RANSAC (placement, start_angle, lights, "
                          "texture, sensor)"),
    (("trial_placement_x_mm", "trial_placement_y_mm", "trial_yaw_deg"), "mm, deg",
     "the trial's placement of the subject on the turntable (its offset from the axis) and its turn"),
    (("trial_start_angle_deg",), "deg", "the turntable's angle at the trial's first view"),
    (("trial_lamp", "trial_softboxes", "trial_softbox_balance"), "",
     "the trial's lamp and soft-box levels and the boxes' imbalance (left 1 + it, right 1 - it)"),
    (("trial_texture_seed", "trial_sensor_seed"), "", "the trial's texture instance and the sensor's noise seed"),
    (("angle_step", "n_views", "preprocess", "matcher", "num_threads"), "",
     "the capture's angle step (degrees) and views, the preprocessing as text, the matcher, COLMAP's threads"),
    (("status",), "", "ok or failed"),
    (("failure_stage", "failure_kind", "failure_reason"), "",
     "where a failed cell stopped (capture, preprocess, extraction, mapping, measurement, timeout, crash), the "
     "kind (scientific: the images did not reconstruct or measure; process: its process timed out or died) and why"),
    (("first3_features", "first3_putative", "first3_inliers"), "count",
     "mean SIFT features of the first three images (COLMAP's max_num_features is a soft limit: whole scale levels "
     "are kept and a keypoint with two orientations counts twice); mean putative and verified matches of pairs 0-1 "
     "and 1-2"),
    (("first3_pct_matched", "first3_pct_inliers"), "%", "100 putative / features; 100 inliers / putative"),
    (("first3_coverage_pct",), "%", "the share of an 8 x 6 grid's cells over each of the first three images holding a "
                                    "verified inlier of pair 0-1 or 1-2, averaged over the three"),
    (("first3_mini_registered", "first3_mini_points", "first3_mini_reproj_px", "first3_mini_track_length"), "",
     "the first three images mapped alone (the cell's mapping options): registered of 3, points, mean "
     "reprojection error (px), mean track length"),
    (("first3_tri_angle_deg",), "deg", "median over that mini-reconstruction's points of the widest angle between "
                                       "the rays to the cameras that see it"),
    (("all_features", "all_putative", "all_inliers", "all_pct_matched", "all_pct_inliers"), "",
     "the same over every consecutive pair around the ring"),
    (("pose_rotation_error_median_deg", "pose_rotation_error_max_deg"), "deg",
     "photographs with a truth model: rotation error of the registered cameras after the similarity alignment"),
    (("pose_centre_error_median_mm", "pose_centre_error_max_mm"), "mm",
     "camera centre error after the alignment, in the truth's units converted to mm"),
    (("pose_auc_<t>deg",), "", "area under the relative-pose error curve up to t degrees (1, 2, 5)"),
    (("pose_alignment", "pose_alignment_cameras"), "", "the alignment (least_squares or robust) and its cameras"),
    (("baselines", "baselines_mean_abs_pct_error", "baselines_max_abs_pct_error"), "%",
     "Eq. 6 on the camera baselines 90 degrees or more apart: how many, their mean and max |%E|"),
    (("colmap_rotation_error_median_deg", "colmap_rotation_error_max_deg", "colmap_centre_error_median_mm",
      "colmap_centre_error_max_mm", "colmap_images_compared"), "",
     "COLMAP's own comparison (pycolmap.compare_reconstructions, camera-centre alignment) with the truth model"),
    (("photos_given",), "count", "photographs in the folder (n_views: those in the capture)"),
    (("cloud_accuracy_median_mm", "cloud_completeness_pct_<t>mm", "cloud_points", "cloud_points_all"), "",
     "with a reference scan: the points' median distance to it, the share of the scan within t mm of a point, "
     "and the points kept after cropping to the scan's region"),
    (("camera_prior_note",), "", "why the photographs' EXIF focal length was not used as the prior"),
    (("registered", "n_models", "initial_pair"), "", "registered views, models made (>1: a split), the mapper's first pair"),
    (("points3D", "mean_reproj_error_px", "mean_track_length"), "", "the measured model's points, reprojection error, track length"),
    (("tracks_2", "tracks_3", "tracks_4_6", "tracks_7_11", "tracks_12plus"), "count", "points by track length"),
    (("length_<L>_mm",), "mm", "a length of the subject after scaling to the reference"),
    (("pct_error_<L>",), "%", "Eq. 6: 100 (measured - true) / true for that length"),
    (("points_<part>",), "count", "reconstructed points on a part (a cuboid's face, a dragonfly's marker)"),
    (("mean_abs_pct_error",), "%", "mean |%E| of the cell's lengths, the reference excluded: what every analysis ranks by"),
    (("reference_length", "measure_notes"), "", "the length the model is scaled to; why a length is NaN"),
    (("bar_<name>_mm", "bar_<name>_pct_error"), "", "a scale bar's measured length (mm) and Eq. 6 error (%)"),
    (("bars_mean_abs_pct_error", "bars_reference", "bars_notes"), "", "the bars' mean |%E|, the reference bar, notes"),
    (("targets_markers_detected", "targets_corners_triangulated", "targets_corner_views", "targets_reprojection_px"), "",
     "coded targets: markers detected, corners triangulated, views per corner, reprojection error"),
    (("targets_corner_error_mm", "targets_detection_error_px"), "", "rendered targets: corner and detection errors against the truth"),
    (("flatness_<face>_mm", "flatness_<face>_rms_mm", "flatness_<face>_pct", "flatness_<face>_rms_pct", "flatness_max_pct"), "",
     "VDI/VDE 2634-2 flatness error of each face: range and RMS of the residuals to its plane, mm and % of its diagonal"),
    (("sphere_<k>_form_mm", "sphere_<k>_size_mm", "sphere_<k>_points", "sphere_spacing_<k>_<k>_mm"), "",
     "VDI/VDE 2634-2 probing errors of form and size of each sphere, and the spacing error of each pair"),
    (("dense_backend", "dense_points"), "", "the dense stage's back end (sgbm, patchmatch) and its points"),
    (("dense_coverage_<part>_pct",), "%", "share of a part's true surface with a dense point within 1 % of the diagonal"),
    (("aligned_points", "rms_point_error_pct_diag", "median_point_error_pct_diag", "alignment_inlier_pct"), "",
     "robust similarity alignment of the points to the truth; errors as % of the subject's diagonal"),
    (("mean_rotation_error_deg", "max_rotation_error_deg", "mean_centre_error_mm"), "", "camera errors after that alignment"),
    (("seconds_<stage>",), "s", "time per stage in the cell (render, capture, preprocess, extract, match, map, dense, measure, cell)"),
    (("images_extracted", "pairs_matched"), "count", "SIFT and matching work the cell did (the rest came from the cache)"),
    (("render_dir", "capture_key", "model_dir", "image_width", "image_height"), "",
     "where the capture and the measured model are; the image size after preprocessing"),
    (("harness_version", "pycolmap_version", "mitsuba_version", "mitsuba_variant", "python_version", "numpy_version",
      "opencv_version"), "", "provenance: the versions that made the row"),
    (("cpu_model", "cpu_level", "pinned", "drjit_llvm_target", "blas_coretype", "extract_device", "match_device"), "",
     "the machine and the code paths that decide the numbers (see Reproducibility)"),
    (("reconstruction_<option>",), "", "a reconstruction option the table records because a sweep set it"),
    (("dense_<column>",), "", "every measurement column above, measured on the dense cloud instead of the sparse points"),
    # Last: a swept key path's column (a dense option's, dense_enabled, only where no measurement matches).
    (("<path>",), "", "one column per swept key path, e.g. capture_angle_step, preprocess_1_clip_limit"),
)

_PLACEHOLDERS = {"<path>": r"(?:capture|preprocess|reconstruction|dense|measurement|scene)_[A-Za-z0-9_+-]+",
                 "<column>": r".+", "<option>": r"[a-z0-9_]+", "<stage>": r"[a-z_]+", "<t>": r"[0-9.]+",
                 "<k>": r"[0-9]+"}


def _regex(pattern: str) -> re.Pattern:
    out = re.escape(pattern)
    for name in re.findall(r"<[A-Za-z]+>", pattern):
        out = out.replace(re.escape(name), _PLACEHOLDERS.get(name, r"[A-Za-z0-9_+.-]+"), 1)
    return re.compile(out)


_COMPILED = [(_regex(p), unit, text) for patterns, unit, text in COLUMNS for p in patterns]


def describe(column: str) -> tuple[str, str] | None:
    """``(unit, description)`` of a table column, or None when the registry has no entry for it."""
    for regex, unit, text in _COMPILED:
        if regex.pattern.startswith("dense_") and ".+" in regex.pattern:
            own = describe(column[len("dense_"):]) if column.startswith("dense_") else None
            if own is not None:
                return own[0], f"on the dense cloud: {own[1]}"
            continue
        if regex.fullmatch(column):
            return unit, text
    return None
