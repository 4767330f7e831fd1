"""The sensor model: what a camera does to the renderer's radiance (lens distortion, vignetting,
chromatic aberration, noise, exposure, Bayer demosaicing, JPEG).
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from harness.geometry import Camera, undistort
from harness.options import CaptureOptions

#: 16-bit PNG code per unit radiance in a render's linear images: headroom for 4x over white.
RADIANCE_SCALE = 16384.0


@functools.lru_cache(maxsize=4)
def _distortion_maps(cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """For each pixel of the distorted image, where to sample the pinhole render (made once per
    camera: every view of a capture, and every read of its positions, shares them)."""
    u, v = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    xy_d = np.stack([(u - cam.cx) / cam.f, (v - cam.cy) / cam.f], axis=-1).reshape(-1, 2)
    xy = undistort(xy_d, *cam.coefficients).reshape(cam.height, cam.width, 2)
    map_x = (cam.f * xy[..., 0] + cam.cx - 0.5).astype(np.float32)
    map_y = (cam.f * xy[..., 1] + cam.cy - 0.5).astype(np.float32)
    map_x.setflags(write=False)
    map_y.setflags(write=False)
    return map_x, map_y


def srgb_encode(x: np.ndarray) -> np.ndarray:
    """Linear [0, 1] to sRGB [0, 1], in ``x``'s float type."""
    one = x.dtype.type(1) if x.dtype.kind == "f" else 1.0
    return np.where(x <= 0.0031308, one * 12.92 * x, one * 1.055 * np.power(np.maximum(x, 0), one / 2.4) - one * 0.055)


@functools.lru_cache(maxsize=4)
def vignetting_gain(cam: Camera, cos4: bool, strength: float) -> np.ndarray:
    """Per-pixel irradiance gain ``(H, W)``: cos^4 of the angle off the optical axis (natural
    vignetting) when ``cos4``, times the lens term ``1 - strength (r / r_corner)^2``. Made once
    per camera (every view of a capture shares it) and read-only."""
    u, v = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    r2 = (u - cam.cx) ** 2 + (v - cam.cy) ** 2
    gain = np.ones_like(r2)
    if cos4:
        gain = gain * (cam.f ** 2 / (cam.f ** 2 + r2)) ** 2  # cos^2 = f^2 / (f^2 + r^2)
    if strength:
        corner = max((x - cam.cx) ** 2 + (y - cam.cy) ** 2 for x in (0, cam.width) for y in (0, cam.height))
        gain = gain * (1.0 - strength * r2 / corner)
    gain.setflags(write=False)
    return gain


@functools.lru_cache(maxsize=4)
def _magnify_maps(cam: Camera, m: float) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(np.arange(cam.width, dtype=np.float64), np.arange(cam.height, dtype=np.float64))
    cx, cy = cam.cx - 0.5, cam.cy - 0.5  # OpenCV's pixel centres are integers
    return (cx + (u - cx) / m).astype(np.float32), (cy + (v - cy) / m).astype(np.float32)


def magnify(channel: np.ndarray, cam: Camera, m: float) -> np.ndarray:
    """One channel as a lens with magnification ``m`` about the principal point would form it
    (the maps made once per camera and magnification)."""
    return cv2.remap(channel.astype(np.float32), *_magnify_maps(cam, m), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def bayer_demosaic(linear_rgb: np.ndarray) -> np.ndarray:
    """The image an RGGB sensor records of ``linear_rgb`` in [0, 1] (one colour per photosite,
    16 bits), as OpenCV's demosaicing reconstructs it."""
    h, w = linear_rgb.shape[:2]
    raw = np.empty((h, w), np.float32)
    raw[0::2, 0::2] = linear_rgb[0::2, 0::2, 0]  # R
    raw[0::2, 1::2] = linear_rgb[0::2, 1::2, 1]  # G
    raw[1::2, 0::2] = linear_rgb[1::2, 0::2, 1]  # G
    raw[1::2, 1::2] = linear_rgb[1::2, 1::2, 2]  # B
    raw16 = np.rint(np.clip(raw, 0, 1) * 65535).astype(np.uint16)
    # OpenCV names a pattern by its second row's first two pixels: RGGB is its BayerBG.
    rgb = cv2.demosaicing(raw16, cv2.COLOR_BayerBG2RGB)
    return rgb.astype(np.float32) / np.float32(65535)


def jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    """An 8-bit RGB image after JPEG compression at ``quality`` and decoding."""
    ok, data = cv2.imencode(".jpg", image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("OpenCV could not encode a JPEG")
    return cv2.imdecode(data, cv2.IMREAD_COLOR)[..., ::-1]


def sensor(radiance: np.ndarray, capture: CaptureOptions, rng: np.random.Generator, cam: Camera | None = None,
           drift_rng: np.random.Generator | None = None) -> np.ndarray:
    """The sensor model, pure given its generators: exposure (with its per-view drift from
    ``drift_rng``) and white balance, vignetting, lateral chromatic aberration, shot and read
    noise, clipping, the Bayer filter and demosaicing, sRGB, 8 bits, JPEG. ``cam``: the
    intrinsics, needed by vignetting and chromatic aberration. Each effect off at its default
    leaves the image as the model without it made it, to the bit.

    Arithmetic is float32 (the 8-bit output needs a fraction of its precision). Shot noise
    (Poisson, approximated as Gaussian with variance = electrons) and read noise (Gaussian,
    ``noise`` x full scale) are independent Gaussians, so they are drawn as one, of the summed
    variance: the same distribution for half the draws.
    """
    x = np.maximum(radiance.astype(np.float32) * np.float32(capture.exposure), np.float32(0))
    if capture.exposure_drift or capture.white_balance_drift:
        d, b = capture.exposure_drift, capture.white_balance_drift
        gains = drift_rng.uniform(1 - d, 1 + d) * np.array([drift_rng.uniform(1 - b, 1 + b), 1.0,
                                                            drift_rng.uniform(1 - b, 1 + b)])
        x = x * gains.astype(np.float32)
    if capture.cos4_falloff or capture.vignetting:
        x = x * vignetting_gain(cam, capture.cos4_falloff, capture.vignetting).astype(np.float32)[..., None]
    if capture.chromatic_aberration:
        c = capture.chromatic_aberration
        x = np.stack([magnify(x[..., 0], cam, 1 + c), x[..., 1], magnify(x[..., 2], cam, 1 - c)], axis=-1)
    variance = None
    if capture.full_well > 0:  # electrons / full_well^2, in units of full scale squared
        variance = x / np.float32(capture.full_well)
    if capture.noise > 0:
        read = np.float32(capture.noise) ** 2
        variance = read if variance is None else variance + read
    if variance is not None:
        x = x + rng.standard_normal(x.shape, dtype=np.float32) * np.sqrt(variance)
    x = np.clip(x, 0.0, 1.0)
    if capture.bayer:
        x = bayer_demosaic(x)
    image = np.rint(srgb_encode(x) * np.float32(255)).astype(np.uint8)
    if capture.jpeg_quality:
        image = jpeg(image, capture.jpeg_quality)
    return image
