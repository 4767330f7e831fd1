"""Dense stage: depth maps of every registered view and their fusion into one point cloud.

The sparse model holds a few thousand points where SIFT found texture; a plain face may hold
none, and the paper measured on Meshroom's dense mesh instead (seed 001 II.A). This stage follows
the classic two-step dense pipeline (seed 002: dense matching of image pairs, then multi-view
fusion of the depth maps), on the reconstruction's own cameras and images:

1. **Depth of each view** from one neighbour around the ring (the registered view whose optical
   axis is nearest ``pair_angle_deg`` away): both images are rectified with
   ``cv2.stereoRectify`` on the model's poses, the resampling maps go through the model's camera
   (``Camera.img_from_cam``, so any COLMAP camera model's distortion is undone exactly), and
   OpenCV's semi-global matcher (``StereoSGBM``, 3-way) finds the disparities. Its
   ``disp12MaxDiff`` is OpenCV's left-right consistency check: a pixel whose disparity does not
   map back to itself from the right image is dropped. The disparity search range comes from the
   sparse points the view sees. The depth map is kept in the view's own (distorted) pixel grid.
2. **Fusion**: a view's pixel keeps its point when the depth maps of at least
   ``min_views - 1`` other views near it on the ring (``window`` each side) see the same
   surface there, within ``depth_tolerance`` relative depth; the point is the mean of the
   consistent estimates. Every ``stride``-th pixel in each direction is emitted.

Only the depth maps of a sliding window of views are held at once (plus the ring's first few,
needed again at its end), so memory does not grow with the number of views.

On a CUDA machine (``backend: auto`` with a CUDA build of pycolmap, or ``patchmatch``) COLMAP's
own PatchMatch stereo and fusion run instead; the output is the same kind of cloud.

The result is ``dense.ply`` (binary: x y z, colour, and the view and pixel each point came from,
which is how a render's labels tell which part a point belongs to) and a :class:`DenseCloud`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.options import DenseOptions
from harness.store.ply import DenseCloud, read_ply, write_ply

#: Part of the dense cache key: bump it with any change to what the stage computes.
PLY_NAME = "dense.ply"


class DenseError(RuntimeError):
    """The dense stage could not produce a cloud (too few registered views, no overlap)."""


# --------------------------------------------------------------------------------------------
# Cameras of the model


@dataclass
class _View:
    name: str
    camera: object  # pycolmap.Camera
    R: np.ndarray  # cam_from_world rotation
    t: np.ndarray
    sparse_xyz: np.ndarray  # world points this view observes

    @property
    def centre(self) -> np.ndarray:
        return -self.R.T @ self.t

    @property
    def axis(self) -> np.ndarray:
        return self.R[2]


def _views(rec) -> list[_View]:
    """The registered views in ring order (by name: a capture names its views by angle)."""
    out = []
    points = rec.points3D
    for im in sorted(rec.images.values(), key=lambda im: im.name):
        if not im.has_pose:
            continue
        pose = im.cam_from_world()
        ids = [p.point3D_id for p in im.points2D if p.has_point3D()]
        xyz = np.array([points[i].xyz for i in ids], float).reshape(-1, 3)
        out.append(_View(im.name, rec.cameras[im.camera_id], pose.rotation.matrix(),
                         np.asarray(pose.translation, float), xyz))
    return out


def _pixel_grid(width: int, height: int, stride: int = 1) -> np.ndarray:
    """Pixel centres (COLMAP: the top-left pixel's centre is (0.5, 0.5)), row-major, (N, 2)."""
    u, v = np.meshgrid(np.arange(0, width, stride) + 0.5, np.arange(0, height, stride) + 0.5)
    return np.stack([u.ravel(), v.ravel()], axis=1)


def _rays(camera, pixels: np.ndarray) -> np.ndarray:
    """Rays (x, y, 1) in the camera frame through ``pixels`` (distortion undone)."""
    xy = np.asarray(camera.cam_from_img(np.asarray(pixels, np.float64)), float)
    return np.concatenate([xy, np.ones((len(xy), 1))], axis=1)


def _project(view: _View, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of world points ``X`` in ``view`` and their depths (NaN pixels behind it)."""
    Xc = X @ view.R.T + view.t
    z = Xc[:, 2]
    front = z > 1e-12
    uv = np.full((len(X), 2), np.nan)
    if front.any():
        uv[front] = np.asarray(view.camera.img_from_cam(Xc[front]), float)
    return uv, z


# --------------------------------------------------------------------------------------------
# Pairs and rectification


def choose_partners(views: list[_View], angle_deg: float) -> list[int | None]:
    """For each view, the other view whose optical axis is nearest ``angle_deg`` from its own
    (ties: the next around the ring); None when no view is within 1-60 degrees."""
    axes = np.array([v.axis for v in views])
    angles = np.degrees(np.arccos(np.clip(axes @ axes.T, -1, 1)))
    n = len(views)
    out = []
    for i in range(n):
        best, cost = None, math.inf
        for k in range(1, n):
            j = (i + k) % n
            a = angles[i, j]
            if not 1.0 <= a <= 60.0:
                continue
            c = abs(a - angle_deg)
            if c < cost - 1e-9:
                best, cost = j, c
        out.append(best)
    return out


@dataclass
class _Rectified:
    """A rectified pair: rotations from each camera to its rectified frame, and the rectified
    cameras' shared focal length and rows, own principal points, and baseline (the second
    camera's x in the first's rectified frame, ``tx``). Disparity ``d = u1 - u2`` gives depth
    ``f * -tx / (d - (cx1 - cx2))``."""

    R1: np.ndarray
    R2: np.ndarray
    f: float
    cx1: float
    cx2: float
    cy: float
    tx: float
    size: tuple[int, int]

    def K(self, second: bool) -> np.ndarray:
        return np.array([[self.f, 0, self.cx2 if second else self.cx1], [0, self.f, self.cy], [0, 0, 1.0]])

    @property
    def mirrored(self) -> bool:
        """The partner is to the left: the pair is matched as mirrored images."""
        return self.tx > 0

    def depth(self, d: np.ndarray) -> np.ndarray:
        return self.f * -self.tx / (d - (self.cx1 - self.cx2))


def _ideal_K(camera) -> np.ndarray:
    f = camera.mean_focal_length()
    return np.array([[f, 0, camera.principal_point_x], [0, f, camera.principal_point_y], [0, 0, 1.0]])


def rectify(a: _View, b: _View) -> _Rectified:
    """Rectifying rotations of the pair (a, b) (``cv2.stereoRectify``) and rectified cameras of
    a's focal length and image size, each centred on the sparse points a sees, so the subject
    stays in frame and its disparities stay small on a converging turntable pair."""
    import cv2

    R = b.R @ a.R.T  # cam_b from cam_a
    T = b.t - R @ a.t
    size = (a.camera.width, a.camera.height)
    R1, R2, _, P2, _, _, _ = cv2.stereoRectify(_ideal_K(a.camera), np.zeros(5), _ideal_K(b.camera), np.zeros(5),
                                               size, R, T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY)
    if abs(P2[1, 3]) > abs(P2[0, 3]):
        raise DenseError(f"{a.name}, {b.name}: the baseline is vertical; a turntable ring's is horizontal")
    tx = P2[0, 3] / P2[0, 0]
    f = a.camera.mean_focal_length()
    w, h = size
    X = a.sparse_xyz @ a.R.T + a.t
    r1 = X @ R1.T
    r1 = r1[r1[:, 2] > 0]
    if len(r1) >= 8:
        x1 = f * r1[:, 0] / r1[:, 2]
        y1 = f * r1[:, 1] / r1[:, 2]
        x2 = f * (r1[:, 0] + tx) / r1[:, 2]
        mid = lambda q: 0.5 * sum(np.percentile(q, [2, 98]))  # noqa: E731
        cx1, cx2, cy = w / 2 - mid(x1), w / 2 - mid(x2), h / 2 - mid(y1)
    else:
        cx1 = cx2 = a.camera.principal_point_x
        cy = a.camera.principal_point_y
    return _Rectified(R1, R2, f, cx1, cx2, cy, tx, size)


#: COLMAP camera models whose distortion is OpenCV's (coefficients k1, k2, p1, p2 in that
#: order, zeros where the model has none): their maps are made by cv2.initUndistortRectifyMap.
_OPENCV_MODELS = {"SIMPLE_PINHOLE": (), "PINHOLE": (), "SIMPLE_RADIAL": ("k",), "RADIAL": ("k1", "k2"),
                  "OPENCV": ("k1", "k2", "p1", "p2")}


def _opencv_camera(camera) -> tuple[np.ndarray, np.ndarray] | None:
    """``(K, distortion)`` in OpenCV's conventions (pixel centres at integers) of a COLMAP camera
    whose model OpenCV shares; None for any other model."""
    model = camera.model.name
    if model not in _OPENCV_MODELS:
        return None
    fx, fy = camera.focal_length_x, camera.focal_length_y
    K = np.array([[fx, 0, camera.principal_point_x - 0.5], [0, fy, camera.principal_point_y - 0.5], [0, 0, 1.0]])
    names = camera.params_info.split(", ")
    dist = np.zeros(4)
    for k, key in enumerate(("k1", "k2", "p1", "p2")):
        alias = {"k1": ("k", "k1")}.get(key, (key,))
        for a in alias:
            if a in _OPENCV_MODELS[model] and a in names:
                dist[k] = camera.params[names.index(a)]
    return K, dist


def _rectify_maps(view: _View, R: np.ndarray, K: np.ndarray, size: tuple[int, int]):
    """cv2.remap maps from the rectified image (camera ``K``, rotation ``R`` from ``view``'s
    camera) to ``view``'s own (distorted) image: OpenCV's own for the models it shares with
    COLMAP, else through the model's ``img_from_cam``."""
    import cv2

    w, h = size
    shared = _opencv_camera(view.camera)
    if shared is not None:
        return cv2.initUndistortRectifyMap(shared[0], shared[1], R, K, (w, h), cv2.CV_32FC1)
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    M = R.T @ np.linalg.inv(K)  # rectified pixel (cv2 convention) -> ray in the view's camera
    rays = u.reshape(-1, 1) * M[:, 0] + v.reshape(-1, 1) * M[:, 1] + M[:, 2]
    uv = np.asarray(view.camera.img_from_cam(rays), float) - 0.5  # cv2 pixel centres are integers
    return uv[:, 0].reshape(h, w).astype(np.float32), uv[:, 1].reshape(h, w).astype(np.float32)


def _disparity_range(a: _View, rect: _Rectified) -> tuple[int, int] | None:
    """(minDisparity, numDisparities) of the matcher (on mirrored images when the partner is to
    the left) covering the sparse points view ``a`` sees, with a margin."""
    X = a.sparse_xyz @ a.R.T + a.t
    r1 = X @ rect.R1.T
    r1 = r1[r1[:, 2] > 0]
    if len(r1) < 8:
        return None
    d = rect.f * -rect.tx / r1[:, 2] + (rect.cx1 - rect.cx2)
    if rect.mirrored:
        d = -d
    lo, hi = np.percentile(d, [1, 99])
    margin = 0.15 * (hi - lo) + 4
    lo, hi = math.floor(lo - margin), math.ceil(hi + margin)
    num = max(16, int(math.ceil((hi - lo) / 16.0)) * 16)
    return lo, num


def _gray(path: Path) -> np.ndarray:
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DenseError(f"{path}: cannot read the image")
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.dtype != np.uint8:
        image = cv2.convertScaleAbs(image, alpha=255.0 / np.iinfo(image.dtype).max)
    return image


def noise_sigma(image: np.ndarray) -> float:
    """Standard deviation of an image's noise, by Immerkaer's estimator (1996) made robust: the
    response to a Laplacian-difference kernel cancels smooth image content and has 6 x the
    noise's standard deviation; its median absolute value (not the mean) keeps texture and edges
    from inflating the estimate where part of the image is plain."""
    import cv2

    kernel = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float64)
    r = cv2.filter2D(image.astype(np.float64), -1, kernel, borderType=cv2.BORDER_REFLECT)[1:-1, 1:-1]
    return float(1.4826 * np.median(np.abs(r)) / 6.0)


def textured(image: np.ndarray, window: int, sigma: float, factor: float) -> np.ndarray:
    """Pixels whose ``window``-square neighbourhood varies by more than ``factor`` x the noise
    ``sigma`` (standard deviation): where a matcher has signal to match, not only noise (the
    texture threshold of block matching, which SGBM lacks)."""
    import cv2

    x = image.astype(np.float64)
    mean = cv2.blur(x, (window, window))
    var = cv2.blur(x * x, (window, window)) - mean * mean
    return np.sqrt(np.maximum(var, 0)) > factor * sigma


#: Neighbouring pixels whose disparities differ by more than this are a depth discontinuity.
#: A smooth surface's step per pixel does not depend on the resolution; at the rig's 25 degrees
#: of elevation the turntable and the cuboid's top step by up to 2.6 px (99th percentile), a
#: silhouette by tens.
DISCONTINUITY_PX = 3.0


def near_discontinuity(disp: np.ndarray, rejected: np.ndarray, margin: int) -> np.ndarray:
    """Pixels within ``margin`` of a depth discontinuity (neighbours whose disparities differ by
    more than DISCONTINUITY_PX) or of a region the matcher rejected (``rejected``: occlusions
    beside a silhouette fail the left-right check; isolated pixels aside). Where a block
    straddles two surfaces SGBM gives the nearer one's disparity to pixels of the farther
    (foreground fattening), so a silhouette grows a fringe of points at the wrong depth.
    Pixels left unmatched for want of texture are not a discontinuity: a plain face's edges are
    where its only good points are."""
    import cv2

    known = np.isfinite(disp)
    d = np.where(known, disp, 0)
    step = np.zeros(disp.shape, bool)
    dx = (np.abs(np.diff(d, axis=1)) > DISCONTINUITY_PX) & known[:, 1:] & known[:, :-1]
    dy = (np.abs(np.diff(d, axis=0)) > DISCONTINUITY_PX) & known[1:] & known[:-1]
    step[:, 1:] |= dx
    step[:, :-1] |= dx
    step[1:] |= dy
    step[:-1] |= dy
    square = np.ones((3, 3), np.uint8)
    regions = cv2.morphologyEx(rejected.astype(np.uint8), cv2.MORPH_OPEN, square) > 0  # regions, not specks
    bad = (step | regions).astype(np.uint8)
    return cv2.dilate(bad, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8)) > 0


def normalised_grid(camera) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates (x, y) of every pixel centre of ``camera`` (distortion
    undone by the model), each ``(H, W)``; computed once per camera (every view of a capture
    shares one)."""
    key = (camera.model.name, tuple(camera.params), camera.width, camera.height)
    if key not in _GRIDS:
        xy = np.asarray(camera.cam_from_img(_pixel_grid(camera.width, camera.height)), float)
        _GRIDS.clear()  # one camera at a time: a capture's
        _GRIDS[key] = (xy[:, 0].reshape(camera.height, camera.width), xy[:, 1].reshape(camera.height, camera.width))
    return _GRIDS[key]


_GRIDS: dict = {}


def depth_map(a: _View, b: _View, image_a: np.ndarray, image_b: np.ndarray, options: DenseOptions) -> np.ndarray:
    """View ``a``'s depth (camera-frame z, NaN where unknown) in its own pixel grid, from the
    semi-global disparities of the rectified pair (a, b)."""
    import cv2

    rect = rectify(a, b)
    rng = _disparity_range(a, rect)
    w, h = rect.size
    if rng is None:
        return np.full((h, w), np.nan, np.float32)
    lo, num = rng
    ma = _rectify_maps(a, rect.R1, rect.K(False), rect.size)
    mb = _rectify_maps(b, rect.R2, rect.K(True), rect.size)
    left = cv2.remap(image_a, *ma, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    right = cv2.remap(image_b, *mb, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    valid = cv2.remap(np.full(image_a.shape[:2], 255, np.uint8), *ma, cv2.INTER_NEAREST,
                      borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    if options.min_texture > 0:
        window = 2 * options.block_size + 1
        valid &= textured(left, window, noise_sigma(image_a), options.min_texture)
    if rect.mirrored:
        left, right, valid = left[:, ::-1].copy(), right[:, ::-1].copy(), valid[:, ::-1]
    bs = options.block_size
    sgbm = cv2.StereoSGBM_create(minDisparity=lo, numDisparities=num, blockSize=bs, P1=8 * bs * bs,
                                 P2=32 * bs * bs, disp12MaxDiff=1, uniquenessRatio=options.uniqueness,
                                 speckleWindowSize=options.speckle_window, speckleRange=2,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    disp = sgbm.compute(left, right).astype(np.float32) / 16.0
    rejected = (disp < lo) & valid  # SGBM marks a pixel it rejects (occluded, ambiguous) lo - 1
    disp[(disp < lo) | ~valid] = np.nan
    if options.edge_margin:
        disp[near_discontinuity(disp, rejected, options.edge_margin)] = np.nan
    if rect.mirrored:
        disp = disp[:, ::-1]
    # Each own pixel's ray (x, y, 1) -> R1 -> its place in the rectified image -> the disparity
    # there -> depth along the rectified axis; the point is the ray scaled by z_rect / (R1 ray)_z.
    x, y = normalised_grid(a.camera)
    R1 = rect.R1
    rz = R1[2, 0] * x + R1[2, 1] * y + R1[2, 2]
    col = np.rint(rect.f * (R1[0, 0] * x + R1[0, 1] * y + R1[0, 2]) / rz + rect.cx1)  # cv2 convention
    row = np.rint(rect.f * (R1[1, 0] * x + R1[1, 1] * y + R1[1, 2]) / rz + rect.cy)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h) & (rz > 0)
    d = np.full((h, w), np.nan, np.float32)
    d[inside] = disp[row[inside].astype(np.intp), col[inside].astype(np.intp)]
    if rect.mirrored:
        d = -d
    depth = (rect.depth(d) / rz).astype(np.float32)
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    return depth


# --------------------------------------------------------------------------------------------
# Fusion


def _lookup(depth: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Depth at the pixels containing ``uv`` (NaN outside the image)."""
    h, w = depth.shape
    out = np.full(len(uv), np.nan, np.float32)
    ok = np.all(np.isfinite(uv), axis=1)
    col = np.floor(uv[ok, 0]).astype(int)
    row = np.floor(uv[ok, 1]).astype(int)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    idx = np.flatnonzero(ok)[inside]
    out[idx] = depth[row[inside], col[inside]]
    return out


def fuse_view(i: int, views: list[_View], depths: dict[int, np.ndarray], neighbours: list[int],
              options: DenseOptions) -> tuple[np.ndarray, np.ndarray]:
    """View ``i``'s points confirmed by its neighbours' depth maps: ``(xyz (M, 3), pixel (M, 2))``."""
    a = views[i]
    h, w = depths[i].shape
    s = options.stride
    pix = _pixel_grid(w, h, s)
    d = depths[i][::s, ::s].ravel()
    keep = np.isfinite(d)
    pix, d = pix[keep], d[keep].astype(float)
    x, y = normalised_grid(a.camera)
    rays = np.stack([x[::s, ::s].ravel()[keep], y[::s, ::s].ravel()[keep], np.ones(len(d))], axis=1)
    X = (rays * d[:, None] - a.t) @ a.R  # world = R^T (x_cam - t)
    total = X.copy()
    agree = np.ones(len(X), int)
    for k in neighbours:
        b = views[k]
        uv, z = _project(b, X)
        dk = _lookup(depths[k], uv).astype(float)
        ok = np.isfinite(dk) & (np.abs(z - dk) <= options.depth_tolerance * dk)
        if ok.any():
            rk = _rays(b.camera, uv[ok])
            total[ok] += (rk * dk[ok, None] - b.t) @ b.R
            agree[ok] += 1
    sel = agree >= options.min_views
    return total[sel] / agree[sel, None], pix[sel]


def ring_neighbours(n: int, i: int, window: int) -> list[int]:
    """Views within ``window`` of ``i`` each way around a ring of ``n`` (``i`` excluded)."""
    out = []
    for k in range(1, min(window, (n - 1) // 2 + 1) + 1):
        for j in ((i - k) % n, (i + k) % n):
            if j != i and j not in out:
                out.append(j)
    return out


def sgbm_cloud(rec, image_dir: Path, options: DenseOptions) -> DenseCloud:
    """The CPU pipeline: SGBM depth maps of each registered view, fused (see the module)."""
    import cv2

    views = _views(rec)
    n = len(views)
    if n < max(3, options.min_views):
        raise DenseError(f"{n} registered views; the dense stage needs at least {max(3, options.min_views)}")
    partners = choose_partners(views, options.pair_angle_deg)
    seconds = {"dense_depth": 0.0, "dense_fusion": 0.0}
    grays: dict[int, np.ndarray] = {}
    depths: dict[int, np.ndarray] = {}
    needed_last = {j for i in range(n - options.window, n) for j in ring_neighbours(n, i, options.window)}

    def image(k: int) -> np.ndarray:
        if k not in grays:
            grays[k] = _gray(image_dir / views[k].name)
        return grays[k]

    def depth(k: int) -> np.ndarray:
        if k not in depths:
            t0 = time.perf_counter()
            j = partners[k]
            if j is None:
                depths[k] = np.full((views[k].camera.height, views[k].camera.width), np.nan, np.float32)
            else:
                depths[k] = depth_map(views[k], views[j], image(k), image(j), options)
            seconds["dense_depth"] += time.perf_counter() - t0
        return depths[k]

    xyz, pixels, view_ids, colours = [], [], [], []
    for i in range(n):
        neighbours = ring_neighbours(n, i, options.window)
        for k in [i, *neighbours]:
            depth(k)
        t0 = time.perf_counter()
        X, pix = fuse_view(i, views, depths, neighbours, options)
        colour = cv2.imread(str(image_dir / views[i].name), cv2.IMREAD_COLOR)
        rgb = colour[(pix[:, 1] - 0.5).astype(int), (pix[:, 0] - 0.5).astype(int), ::-1]
        xyz.append(X)
        pixels.append(pix.astype(np.float32))
        view_ids.append(np.full(len(X), i, np.int32))
        colours.append(rgb.astype(np.uint8))
        seconds["dense_fusion"] += time.perf_counter() - t0
        # Keep only what later views need: the window ahead, and the ring's start for its end.
        keep = set(ring_neighbours(n, i + 1, options.window)) | {(i + 1) % n} | needed_last
        for k in [k for k in depths if k not in keep]:
            del depths[k]
        for k in [k for k in grays if k not in keep]:
            del grays[k]
    cam = views[0].camera
    return DenseCloud(np.concatenate(xyz), np.concatenate(colours), np.concatenate(view_ids),
                      np.concatenate(pixels), tuple(v.name for v in views), (cam.width, cam.height),
                      seconds, "sgbm")


# --------------------------------------------------------------------------------------------
# COLMAP's PatchMatch (CUDA builds of pycolmap only)


def patchmatch_available() -> bool:
    """True when this pycolmap was built with CUDA and a device answers (PatchMatch needs one)."""
    from harness.machine import cuda_available

    return cuda_available()


def choose_backend(options: DenseOptions) -> str:
    """``sgbm`` or ``patchmatch``: ``auto`` takes PatchMatch only where it can run."""
    if options.backend == "auto":
        return "patchmatch" if patchmatch_available() else "sgbm"
    if options.backend == "patchmatch" and not patchmatch_available():
        raise DenseError("dense.backend patchmatch needs pycolmap built with CUDA and a CUDA device "
                         "(pip install 'harness[cuda]'); backend auto falls back to sgbm")
    return options.backend


def patchmatch_cloud(model_dir: Path, image_dir: Path, work: Path) -> DenseCloud:
    """COLMAP's undistortion, PatchMatch stereo (geometric consistency) and fusion, in
    ``work/mvs``; its ``fused.ply`` records no source pixel, so each point is given the nearest
    registered view that sees it (where a render's labels are read)."""
    import pycolmap

    t0 = time.perf_counter()
    mvs = Path(work) / "mvs"
    pycolmap.undistort_images(str(mvs), str(model_dir), str(image_dir))
    pycolmap.patch_match_stereo(str(mvs))
    seconds = {"dense_depth": time.perf_counter() - t0}
    t0 = time.perf_counter()
    pycolmap.stereo_fusion(str(mvs / "fused.ply"), str(mvs))
    fused = read_ply(mvs / "fused.ply")
    seconds["dense_fusion"] = time.perf_counter() - t0
    views = _views(pycolmap.Reconstruction(str(model_dir)))
    view, pixel = nearest_views(views, fused.xyz)
    cam = views[0].camera
    return DenseCloud(fused.xyz, fused.rgb, view, pixel, tuple(v.name for v in views), (cam.width, cam.height),
                      seconds, "patchmatch")


def nearest_views(views: list[_View], X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points with no recorded source, the view facing each most directly that sees it in
    frame, and its pixel there."""
    best = np.full(len(X), -1, np.int32)
    pixel = np.full((len(X), 2), np.nan, np.float32)
    score = np.full(len(X), -np.inf)
    for k, v in enumerate(views):
        uv, z = _project(v, X)
        inside = (z > 0) & np.all(np.isfinite(uv), axis=1) & (uv[:, 0] >= 0) & (uv[:, 1] >= 0) \
            & (uv[:, 0] < v.camera.width) & (uv[:, 1] < v.camera.height)
        s = -np.linalg.norm(X - v.centre, axis=1)
        better = inside & (s > score)
        best[better], pixel[better], score[better] = k, uv[better], s[better]
    return best, pixel


def cloud_arrays(cloud: DenseCloud) -> dict[str, np.ndarray]:
    return {"xyz": cloud.xyz, "rgb": cloud.rgb, "view": cloud.view, "pixel": cloud.pixel,
            "names": np.array(cloud.names), "image_size": np.array(cloud.image_size, np.int64),
            "backend": np.array(cloud.backend)}


def cloud_from_arrays(z: dict[str, np.ndarray]) -> DenseCloud:
    xyz = np.asarray(z["xyz"], float).reshape(-1, 3)
    n = len(xyz)
    rgb, view, pixel = z["rgb"].reshape(-1, 3), z["view"].reshape(-1), z["pixel"].reshape(-1, 2)
    names = tuple(str(s) for s in np.atleast_1d(z["names"]))
    if len(rgb) != n or len(view) != n or len(pixel) != n or (n and (view.min() < -1 or view.max() >= len(names))):
        raise ValueError("the arrays of the cloud do not agree")
    w, h = (int(x) for x in z["image_size"])
    return DenseCloud(xyz, rgb.astype(np.uint8), view.astype(np.int32), pixel.astype(np.float32), names, (w, h),
                      backend=str(z["backend"]))


def dense_key(model_dir: Path, image_key: str, options: DenseOptions, backend: str) -> str:
    """Cache key of a model's cloud (:func:`harness.store.keys.dense_key`): the model's cameras
    and poses, its images and the options."""
    import cv2

    from harness.options import to_jsonable
    from harness.store import keys
    from harness.store.cache import file_digest

    model = {n: file_digest(Path(model_dir) / f"{n}.bin") for n in ("cameras", "images", "points3D")}
    return keys.dense_key(model, image_key, to_jsonable(options), backend, cv2.__version__)


def main(rec, model_dir: Path, image_dir: Path, cell_dir: Path, options: DenseOptions, image_key: str,
         cache=None) -> DenseCloud:
    """The dense cloud of the model in ``model_dir`` (pycolmap ``rec``), from the stage cache
    (a :class:`harness.store.cache.StageCache`, or None) when the same model, images and options were
    densified before; writes ``<cell_dir>/dense.ply``."""
    backend = choose_backend(options)
    t0 = time.perf_counter()
    key = dense_key(model_dir, image_key, options, backend) if cache is not None else None
    cloud = cache.get("dense", key, cloud_from_arrays) if cache is not None else None
    if cloud is not None:
        cloud.seconds = {"dense_load": time.perf_counter() - t0}
    else:
        if backend == "patchmatch":
            cloud = patchmatch_cloud(Path(model_dir), Path(image_dir), Path(cell_dir))
        else:
            cloud = sgbm_cloud(rec, Path(image_dir), options)
        if cache is not None:
            cache.put("dense", key, cloud_arrays(cloud))
    write_ply(Path(cell_dir) / PLY_NAME, cloud)
    return cloud
