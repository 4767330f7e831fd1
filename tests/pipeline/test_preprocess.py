import cv2
import numpy as np
import pytest

from harness.pipeline.preprocess import OPS, clahe, convolution, gaussian_blur, high_pass, resize

DTYPES = [np.uint8, np.uint16, np.float32, np.float64]


def image(dtype, shape=(40, 50, 3), seed=0):
    x = np.random.default_rng(seed).random(shape)
    if dtype == np.uint8:
        return (x * 255).astype(np.uint8)
    if dtype == np.uint16:
        return (x * 65535).astype(np.uint16)
    return x.astype(dtype)


CALLS = [
    (gaussian_blur, {"kernel": 5}),
    (high_pass, {"kernel": 5}),
    (convolution, {"kernel": -3}),
    (convolution, {"kernel": 3}),
    (clahe, {"clip_limit": 2.0}),
]


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("func, kw", CALLS)
@pytest.mark.parametrize("shape", [(40, 50, 3), (40, 50)])
def test_shape_and_dtype_preserved(func, kw, dtype, shape):
    x = image(dtype, shape)
    y = func(x, **kw)
    assert y.shape == x.shape and y.dtype == x.dtype
    if dtype in (np.float32, np.float64):
        assert 0.0 <= y.min() and y.max() <= 1.0


@pytest.mark.parametrize("dtype", DTYPES)
def test_kernel_one_is_identity(dtype):
    x = image(dtype)
    for func in (gaussian_blur, high_pass):
        np.testing.assert_array_equal(func(x, kernel=1), x)
    np.testing.assert_array_equal(convolution(x, kernel=1), x)
    np.testing.assert_array_equal(convolution(x, kernel=-1), x)


@pytest.mark.parametrize("func, kw", CALLS[:4])
def test_constant_image_is_unchanged_by_filters(func, kw):
    x = np.full((30, 30, 3), 0.4, np.float32)
    np.testing.assert_allclose(func(x, **kw), x, atol=1e-6)


def test_high_pass_is_image_plus_residual():
    x = image(np.float64) * 0.5 + 0.25  # stays inside [0, 1] after sharpening
    blur = cv2.GaussianBlur(x.astype(np.float32), (5, 5), 0, borderType=cv2.BORDER_REFLECT_101)
    expected = np.clip(2 * x.astype(np.float32) - blur, 0, 1)
    np.testing.assert_allclose(high_pass(x, kernel=5), expected, atol=1e-6)


def test_blur_lowers_and_sharpen_raises_local_contrast():
    x = image(np.float32, (64, 64))
    base = np.std(np.diff(x, axis=1))
    assert np.std(np.diff(convolution(x, kernel=-5), axis=1)) < base
    assert np.std(np.diff(convolution(x, kernel=5), axis=1)) > base


def test_convolution_sign_selects_filter():
    x = image(np.uint8)
    np.testing.assert_array_equal(convolution(x, kernel=-7), gaussian_blur(x, kernel=7))
    np.testing.assert_array_equal(convolution(x, kernel=7), high_pass(x, kernel=7))


def test_resize_area_shape_and_mean():
    x = image(np.uint8, (100, 80, 3))
    y = resize(x, factor=0.5)
    assert y.shape == (50, 40, 3) and y.dtype == np.uint8
    assert abs(float(y.mean()) - float(x.mean())) < 1.0
    # 2 x 2 block average, exactly, for area interpolation at factor 1/2
    z = resize(np.array([[0, 2], [4, 6]], np.float32), factor=0.5)
    assert z.shape == (1, 1) and z[0, 0] == pytest.approx(3.0)
    assert resize(x, factor=0.7).shape == (70, 56, 3)


def test_clahe_keeps_gray_gray_and_raises_contrast():
    rng = np.random.default_rng(1)
    g = (100 + 20 * rng.random((64, 64))).astype(np.uint8)
    rgb = np.repeat(g[..., None], 3, axis=2)
    y = clahe(rgb, clip_limit=3.0)
    # No hue shift: channels stay (nearly) equal on a gray image.
    assert np.abs(y[..., 0].astype(int) - y[..., 2].astype(int)).max() <= 2
    assert y[..., 0].std() > g.std()
    # Higher clip limit, more contrast.
    assert clahe(rgb, clip_limit=4.0).std() >= clahe(rgb, clip_limit=1.0).std()


def test_regression_pinned_values():
    x = np.arange(25, dtype=np.uint8).reshape(5, 5) * 10
    assert int(gaussian_blur(x, kernel=3)[2, 2]) == 120
    assert int(high_pass(x, kernel=3)[0, 0]) == 0
    assert int(high_pass(x, kernel=3)[2, 2]) == 120


@pytest.mark.parametrize("call", [
    lambda x: gaussian_blur(x, kernel=4),
    lambda x: high_pass(x, kernel=0),
    lambda x: clahe(x, clip_limit=-1),
    lambda x: resize(x, factor=1.2),
    lambda x: convolution(x, kernel=2),
])
def test_bad_parameters_raise_value_error(call):
    with pytest.raises(ValueError):
        call(image(np.uint8))


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_clahe_clip_limit_zero_is_the_unchanged_baseline(dtype):
    x = image(dtype)
    y = clahe(x, clip_limit=0)
    assert y.dtype == x.dtype and np.array_equal(y, x) and y is not x


def test_bad_image_raises_value_error():
    with pytest.raises(ValueError):
        gaussian_blur(np.zeros((4, 4, 2), np.uint8), kernel=3)
    with pytest.raises(ValueError):
        gaussian_blur(np.zeros((4, 4), np.int32), kernel=3)


def test_registry_names():
    assert {"resize", "gaussian_blur", "high_pass", "convolution", "clahe"} <= set(OPS)
