"""Ground-truth positions stored as quantised depth: what a view's pixels see, in 1 MB, not 37.

A view's ground truth is the object-frame point at the centre of every pixel of a pinhole
camera (zero where nothing is hit). Every such point lies on its pixel's centre ray, so its
depth along the optical axis is all it takes to recover it, given the camera:

    X = R^T (z [(u + 0.5 - cx) / f, (v + 0.5 - cy) / f, 1] - t)

:func:`encode` keeps that depth as an integer number of ``quantum_mm`` (2^-14 mm, 0.06 um,
below the float32 resolution of a point 60 mm from the origin) with the camera beside it; the
integers' bytes are stored as four planes, so the deflate of ``save_npz`` finds the constant
high bytes. At 2048 x 1536 a view's positions take about 1 MB instead of 16 MB as compressed
float32, and encoding takes a fifth of the time.

Decoded points are on the exact pixel-centre rays: they differ from the renderer's float32 hit
points by its own ray-generation rounding (under 0.005 px laterally, 3e-4 mm at 300 mm, measured
on the paper cuboid) plus half a quantum in depth. Pure functions of arrays; no file access.
"""

from __future__ import annotations

import numpy as np

#: The depth step: fine enough to stay under float32's resolution at the rig's distances.
QUANTUM_MM = 2.0 ** -14
#: Depth codes stay below this, so a larger scene gets a coarser step (recorded per view).
MAX_CODE = 2 ** 30


def pixel_rays(width: int, height: int, f: float, cx: float, cy: float) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates ``(x, y)`` of every pixel centre, ``(H, W)`` each."""
    x = (np.arange(width, dtype=np.float64) + 0.5 - cx) / f
    y = (np.arange(height, dtype=np.float64) + 0.5 - cy) / f
    return np.broadcast_to(x, (height, width)), np.broadcast_to(y[:, None], (height, width))


def encode(position: np.ndarray, R: np.ndarray, t: np.ndarray, f: float, cx: float, cy: float) -> dict:
    """The arrays that store ``position`` ``(H, W, 3)`` (object frame, 0 = no hit) seen by the
    pinhole ``(R, t, f, cx, cy)``: ``depth_planes`` (uint8, the four byte planes of the int32
    depth codes), ``depth_quantum_mm``, ``cam_from_object`` (3 x 4) and ``pinhole`` (f, cx, cy).

    ValueError when a hit point is not in front of the camera (then it was not seen by it).
    """
    position = np.asarray(position)
    if position.ndim != 3 or position.shape[2] != 3:
        raise ValueError(f"positions must be (H, W, 3), not {position.shape}")
    R, t = np.asarray(R, np.float64), np.asarray(t, np.float64).reshape(3)
    hit = np.any(position != 0, axis=-1)
    z = np.einsum("hwj,j->hw", position.astype(np.float64), R[2]) + t[2]
    z = np.where(hit, z, 0.0)
    if np.any(z[hit] <= 0):
        raise ValueError("a hit point lies behind the camera: positions and pose disagree")
    quantum = QUANTUM_MM
    zmax = float(z.max(initial=0.0))
    while zmax / quantum >= MAX_CODE:
        quantum *= 2.0
    code = np.rint(z / quantum).astype(np.int32)
    code[hit & (code == 0)] = 1  # a hit never reads as empty
    planes = np.ascontiguousarray(code.view(np.uint8).reshape(*code.shape, 4).transpose(2, 0, 1))
    return {"depth_planes": planes, "depth_quantum_mm": np.float64(quantum),
            "cam_from_object": np.hstack([R, t[:, None]]), "pinhole": np.array([f, cx, cy], np.float64)}


def decode(arrays) -> np.ndarray:
    """The ``(H, W, 3) float32`` positions that :func:`encode` stored (0 where nothing is hit).

    ValueError when the arrays are not an encoding (missing keys, wrong shapes or types)."""
    try:
        planes = np.asarray(arrays["depth_planes"])
        quantum = float(arrays["depth_quantum_mm"])
        Rt = np.asarray(arrays["cam_from_object"], np.float64)
        f, cx, cy = (float(v) for v in np.asarray(arrays["pinhole"], np.float64))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"not a depth encoding ({exc})") from None
    if planes.dtype != np.uint8 or planes.ndim != 3 or planes.shape[0] != 4 or Rt.shape != (3, 4) \
            or not quantum > 0 or not f > 0:
        raise ValueError("not a depth encoding (shapes or values)")
    h, w = planes.shape[1:]
    code = np.ascontiguousarray(planes.transpose(1, 2, 0)).view(np.int32)[..., 0]
    z = code * quantum
    x, y = pixel_rays(w, h, f, cx, cy)
    R, t = Rt[:, :3], Rt[:, 3]
    cam = np.stack([x * z, y * z, z], axis=-1) - t
    position = (cam @ R).astype(np.float32)  # R^T (X_cam - t), row-wise
    position[code == 0] = 0.0
    return position
