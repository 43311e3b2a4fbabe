"""Step scene.image: one image file to segment, its ground truth, bad input."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import tifffile

from hjvision.errors import InputError
from hjvision.pipeline import run_pipeline
from hjvision.plugins.scenes.images import load_image, pixel_grid
from hjvision.plugins.steps.scene_image import SceneImage

skimage_data = pytest.importorskip("skimage.data")


def _coins(tmp_path):
    raw = skimage_data.coins()
    cv2.imwrite(str(tmp_path / "coins.png"), raw)
    return raw


def _horse(tmp_path):
    """The horse (black on white) and its silhouette as the ground truth (255 inside)."""
    horse = skimage_data.horse()  # True off the horse
    cv2.imwrite(str(tmp_path / "horse.png"), horse.astype(np.uint8) * 255)
    cv2.imwrite(str(tmp_path / "horse_mask.png"), (~horse).astype(np.uint8) * 255)
    return ~horse


def test_formats_give_gray_in_unit_range(tmp_path):
    raw = _coins(tmp_path)
    loaded = load_image(tmp_path / "coins.png")
    np.testing.assert_array_equal(loaded.image, raw / 255.0)
    wide = (raw.astype(np.uint16) * 257)
    cv2.imwrite(str(tmp_path / "coins16.png"), wide)
    tifffile.imwrite(tmp_path / "coins16.tif", wide)
    np.save(tmp_path / "coins.npy", raw / 255.0)
    for name in ("coins16.png", "coins16.tif", "coins.npy"):
        np.testing.assert_allclose(load_image(tmp_path / name).image, raw / 255.0,
                                   rtol=0, atol=1e-15, err_msg=name)
    assert loaded.notes == [] and loaded.truth is None


def test_pixel_grid_is_in_pixels_with_y_up():
    grid = pixel_grid((4, 6))
    assert (grid.dx, grid.dy) == (1.0, 1.0)
    np.testing.assert_array_equal(grid.x, np.arange(6))
    np.testing.assert_array_equal(grid.y, [3, 2, 1, 0])  # row 0 is the top
    assert pixel_grid((4, 6), (0.5, 2.0)).y0 == 6.0


def test_rgb_is_converted_with_a_note_and_a_warning(tmp_path):
    rgb = np.zeros((20, 30, 3), dtype=np.uint8)
    rgb[..., 0] = 30
    rgb[..., 1] = 60
    rgb[..., 2] = 90
    cv2.imwrite(str(tmp_path / "rgb.png"), rgb[..., ::-1])  # OpenCV writes BGR
    loaded = load_image(tmp_path / "rgb.png")
    np.testing.assert_allclose(loaded.image, 60 / 255.0)
    assert "RGB image: converted to grey" in loaded.notes[0]
    config = {"version": 1, "name": "rgb", "steps": [
        {"use": "scene.image", "path": str(tmp_path / "rgb.png")}]}
    with pytest.warns(UserWarning, match="converted to grey"):
        run_pipeline(config, write=False)


def test_bad_input_is_refused(tmp_path):
    np.save(tmp_path / "volume.npy", np.zeros((5, 20, 20)))
    with pytest.raises(InputError, match=r"shape \(5, 20, 20\).*one 2D grey"):
        load_image(tmp_path / "volume.npy")
    tifffile.imwrite(tmp_path / "stack.tif", np.zeros((4, 20, 20), dtype=np.uint8))
    with pytest.raises(InputError, match="a volume or a stack"):
        load_image(tmp_path / "stack.tif")
    np.save(tmp_path / "image.npy", np.eye(20))
    for bad in (0, -1.0, [1.0, 0.0], float("nan")):
        with pytest.raises(InputError, match="spacing must be one positive number"):
            SceneImage(path=str(tmp_path / "image.npy"), spacing=bad)
    np.save(tmp_path / "empty.npy", np.zeros((20, 20)))
    np.save(tmp_path / "full.npy", np.ones((20, 20)))
    with pytest.raises(InputError, match="mask .* is empty"):
        load_image(tmp_path / "image.npy", truth=tmp_path / "empty.npy")
    with pytest.raises(InputError, match="full"):
        load_image(tmp_path / "image.npy", truth=tmp_path / "full.npy")
    np.save(tmp_path / "small.npy", np.eye(5))
    with pytest.raises(InputError, match="has shape"):
        load_image(tmp_path / "image.npy", truth=tmp_path / "small.npy")
    with pytest.raises(InputError, match="not found"):
        load_image(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="cannot read image"):
        load_image(tmp_path / "junk.png")


def test_front_outside_the_image_is_refused(tmp_path):
    np.save(tmp_path / "image.npy", np.eye(40))
    config = {"version": 1, "name": "outside", "steps": [
        {"use": "scene.image", "path": str(tmp_path / "image.npy")},
        {"use": "segment", "front": [{"type": "circle", "center": [100.0, 100.0],
                                      "radius": 5.0}]}]}
    with pytest.raises(InputError, match="outside the image"):
        run_pipeline(config, write=False)


@pytest.mark.slow
def test_horse_with_its_mask_scores_dice_and_without_it_does_not(tmp_path):
    """The horse in pixel units: shrinking from the border with c~ on the sparse field,
    edges at |grad(G * I)| ~ 0.02 per pixel (mu 4). Dice 0.946 (measured)."""
    truth = _horse(tmp_path)
    segment = {"use": "segment", "direction": "shrink", "sigma": 1.0, "mu": 4.0,
               "edge_scale": 0.02, "extended": True, "sparse_field": True,
               "max_iterations": 5000}
    config = {"version": 1, "name": "horse", "output": str(tmp_path / "run"), "steps": [
        {"use": "scene.image", "path": str(tmp_path / "horse.png"),
         "truth": str(tmp_path / "horse_mask.png")}, segment]}
    result = run_pipeline(config, show_progress=False)
    assert result.metrics["segment.converged"] is True
    assert result.metrics["segment.dice"] > 0.94
    np.testing.assert_array_equal(result.artifacts["gt_mask"], truth)
    saved = json.loads((result.output / "metrics.json").read_text())["metrics"]
    assert saved["segment.dice"] == result.metrics["segment.dice"]
    config["steps"][0].pop("truth")
    bare = run_pipeline(config, write=False)
    assert "dice" not in bare.metrics and "p_err_rel" not in bare.metrics
    np.testing.assert_array_equal(bare.artifacts["segmentation"],
                                  result.artifacts["segmentation"])


@pytest.mark.slow
def test_coins_in_pixels_equal_coins_on_a_width_4_grid(tmp_path):
    """Lengths scale out: edge_scale = dx of the width-4 grid gives the same velocity,
    and the stopping rule per unit time is scale-free."""
    _coins(tmp_path)
    common = {"use": "segment", "direction": "shrink", "sigma": 1.0, "mu": 4.0,
              "extended": True, "sparse_field": True, "max_iterations": 3000}
    pixels = run_pipeline({"version": 1, "name": "px", "steps": [
        {"use": "scene.image", "path": str(tmp_path / "coins.png")},
        {**common, "edge_scale": 4.0 / 383}]}, write=False)
    width = run_pipeline({"version": 1, "name": "w4", "steps": [
        {"use": "scene.skimage", "image": "coins", "width": 4.0}, common]}, write=False)
    differ = np.count_nonzero(pixels.artifacts["segmentation"]
                              != width.artifacts["segmentation"])
    assert differ <= 0.001 * pixels.artifacts["segmentation"].size
    assert pixels.metrics["segment.iterations"] == pytest.approx(
        width.metrics["segment.iterations"], rel=0.02)


@pytest.mark.slow  # a subprocess
def test_cli_bad_spacing_exits_2(tmp_path):
    from hjvision.testing import run_cli

    np.save(tmp_path / "image.npy", np.eye(20))
    config = tmp_path / "c.yaml"
    config.write_text(f"version: 1\nname: s\nsteps:\n  - use: scene.image\n"
                      f"    path: {tmp_path / 'image.npy'}\n    spacing: -1\n")
    proc = run_cli("validate", str(config))
    assert proc.returncode == 2 and "spacing" in proc.stderr + proc.stdout
    assert "Traceback" not in proc.stderr
