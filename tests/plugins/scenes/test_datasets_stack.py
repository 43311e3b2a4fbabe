"""scene.load's reading: each image divided and averaged as it is read gives the values of
the whole-stack formula bit for bit, and the load holds little more than its result."""

import tracemalloc

import cv2
import numpy as np
import pytest

from hjvision.plugins.scenes import datasets


def rgb_folder(tmp_path, k=6, shape=(20, 26), seed=0):
    rng = np.random.default_rng(seed)
    raw = rng.integers(0, 65536, size=(k, *shape, 3), dtype=np.uint16)
    for i in range(k):
        assert cv2.imwrite(str(tmp_path / f"{i:02d}.png"), raw[i])  # stored as BGR
    directions = np.tile([0.0, 0.0, 1.0], (k, 1))
    gains = rng.uniform(0.2, 1.5, size=(k, 3))  # some below 0.5: the stack is rescaled
    np.savetxt(tmp_path / "lights.txt", np.column_stack([directions, gains]))
    mask = np.zeros(shape, bool)
    mask[3:-2, 4:-5] = True
    assert cv2.imwrite(str(tmp_path / "mask.png"), mask.astype(np.uint8) * 255)
    return raw[..., ::-1], gains, mask


@pytest.mark.parametrize("color", ["gray", "rgb"])
def test_per_image_division_equals_the_whole_stack_formula(tmp_path, color):
    rgb, gains, mask = rgb_folder(tmp_path)
    expected = (rgb / 65535.0) / gains[:, None, None, :]
    if color == "gray":
        expected = expected.mean(axis=-1)
    expected[:, ~mask] = 0.0
    peak = expected[:, mask].max()
    assert peak > 1.0  # the rescaling is exercised
    got = datasets.load_images(tmp_path, color=color)
    assert got.images.dtype == np.float64 and got.images.shape == expected.shape
    assert got.intensity_scale == 1.0 / peak
    np.testing.assert_array_equal(got.images, expected * (1.0 / peak))
    np.testing.assert_array_equal(got.mask, mask)


def test_the_load_holds_little_more_than_the_loaded_stack(tmp_path):
    rgb_folder(tmp_path, k=24, shape=(64, 80), seed=1)
    datasets.load_images(tmp_path)  # imports and first-call caches outside the count
    tracemalloc.start()
    try:
        data = datasets.load_images(tmp_path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # a float64 RGB copy of the files alone would be 3x the gray stack
    assert data.images.nbytes == 24 * 64 * 80 * 8
    assert peak < 1.25 * data.images.nbytes
