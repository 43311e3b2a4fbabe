"""Every bad input of the foundation, as a user meets it from the command line.

Each case: exit code 2, a message naming the problem, no traceback, and no output
folder left behind.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from hjvision.testing import run_cli

pytestmark = pytest.mark.slow  # every test here runs hjvision in a subprocess or builds

TILTED = [[0.0, 0.0, 1.0], [0.5, 0.0, 0.866], [0.0, 0.5, 0.866], [-0.5, -0.3, 0.8124]]


def scene(**changes):
    step = {"use": "scene.synthetic", "surface": "sphere", "shape": [24, 24],
            "lights": {"use": "directional", "directions": TILTED}}
    step.update(changes)
    return step


def ps_steps(first):
    return [first, {"use": "photometric_stereo"}, {"use": "integrate"}, {"use": "evaluate"}]


def write_folder(path: Path, n_images=4, shape=(6, 6), mask_shape=None, mask_value=255):
    path.mkdir(parents=True, exist_ok=True)
    for k in range(n_images):
        assert cv2.imwrite(str(path / f"img_{k}.png"), np.full(shape, 128, np.uint8))
    (path / "lights.txt").write_text("\n".join(" ".join(map(str, d)) for d in TILTED))
    if mask_shape is not None:
        assert cv2.imwrite(str(path / "mask.png"), np.full(mask_shape, mask_value, np.uint8))
    return path


CASES = {
    "unknown plugin": (lambda tmp: ps_steps(scene()) + [{"use": "export.mesh"}],
                       {"steps": {1: {"method": {"use": "least_sqares"}}}},
                       ["steps[1].method.use", "did you mean 'least_squares'"]),
    "negative albedo": (lambda tmp: ps_steps(scene(reflectance={"use": "lambert",
                                                               "albedo": -0.5})), {},
                        ["steps[0].reflectance.albedo", "-0.5"]),
    "light below the horizon": (lambda tmp: ps_steps(scene(lights={
        "use": "directional", "directions": [[0, 0, 1], [0.6, 0, 0.8], [0, 0.6, -0.8]]})), {},
        ["steps[0].lights", "z"]),
    "zero light vector": (lambda tmp: ps_steps(scene(lights={
        "use": "directional", "directions": [[0, 0, 1], [0.6, 0, 0.8], [0, 0, 0]]})), {},
        ["steps[0].lights", "zero"]),
    "two images": (lambda tmp: ps_steps(scene(lights={
        "use": "directional", "directions": [[0, 0, 1], [0.6, 0, 0.8]]})), {},
        ["least_squares", "3"]),
    "coplanar lights": (lambda tmp: ps_steps(scene(lights={
        "use": "directional", "directions": [[0.6, 0, 0.8], [0, 0.6, 0.8], [0.3, 0.3, 0.8]]})),
        {}, ["coplanar"]),
    "image and mask shapes": (lambda tmp: ps_steps({
        "use": "scene.load", "path": str(write_folder(tmp / "data", mask_shape=(7, 6))),
        "mask": "mask.png"}), {}, ["mask.png", "(7, 6)"]),
    "missing file": (lambda tmp: ps_steps({"use": "scene.load", "path": str(tmp / "nowhere")}),
                     {}, ["nowhere", "not found"]),
    "empty mask": (lambda tmp: ps_steps({
        "use": "scene.load", "path": str(write_folder(tmp / "data", mask_shape=(6, 6),
                                                      mask_value=0)),
        "mask": "mask.png"}), {}, ["mask", "empty"]),
    "wiring": (lambda tmp: [scene(), {"use": "integrate"}], {},
               ["steps[1] (integrate) needs 'normals'", "photometric_stereo"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_exits_2_with_a_clear_message(tmp_path, case):
    make_steps, patch, expected = CASES[case]
    steps = make_steps(tmp_path)
    for index, change in patch.get("steps", {}).items():
        steps[index].update(change)
    out = tmp_path / "out"
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump({"version": 1, "name": "bad", "output": str(out),
                                      "steps": steps}))
    result = run_cli("run", str(config))
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    message = result.stderr.lower()
    for text in expected:
        assert text.lower() in message, (text, result.stderr)
    assert not out.exists()
    assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_non_finite_pixels_are_excluded_counted_and_warned(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    for k in range(4):
        image = np.full((6, 6), 0.5, np.float32)
        if k == 1:
            image[2, 3] = np.nan
            image[0, 0] = np.inf
        assert cv2.imwrite(str(data / f"img_{k}.tiff"), image)
    (data / "lights.txt").write_text("\n".join(" ".join(map(str, d)) for d in TILTED))
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump({"version": 1, "name": "nan", "output": str(tmp_path / "o"),
                                      "steps": [{"use": "scene.load", "path": str(data),
                                                 "images": "*.tiff"},
                                                {"use": "photometric_stereo"}]}))
    result = run_cli("run", str(config), "--no-record")
    assert result.returncode == 0, result.stderr
    assert "warning:" in result.stderr and "2 pixels" in result.stderr
    normals = np.load(tmp_path / "o" / "normals.npy")
    assert np.isnan(normals[2, 3]).all() and np.isnan(normals[0, 0]).all()
    assert np.isfinite(normals).all(axis=-1).sum() == 34


def bump_normals(n=16):
    t = np.linspace(-1, 1, n)
    X, Y = np.meshgrid(t, -t)
    u = 3.0 * np.exp(-2 * (X**2 + Y**2))
    p, q = np.gradient(u, axis=1), -np.gradient(u, axis=0)
    normals = np.stack([-p, -q, np.ones_like(p)], -1)
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True)


def normal_map_run(tmp_path, normals, name, **options):
    np.save(tmp_path / f"{name}.npy", normals)
    out = tmp_path / name
    config = tmp_path / f"{name}.yaml"
    config.write_text(yaml.safe_dump({"version": 1, "name": name, "output": str(out), "steps": [
        {"use": "scene.normals", "path": str(tmp_path / f"{name}.npy"), **options},
        {"use": "integrate"}]}))
    return run_cli("run", str(config), "--no-record"), out


def test_nonunit_and_zero_normals_are_counted_renormalised_or_excluded_and_warned(tmp_path):
    unit = bump_normals()
    bad = unit.copy()
    bad[3, 4:11] *= 1.25   # 7 non-unit normals, same directions
    bad[8, 2:5] = 0.0      # 3 zero vectors
    reference, ref_out = normal_map_run(tmp_path, np.where(bad == 0, np.nan, unit), "ref")
    assert reference.returncode == 0, reference.stderr
    np.save(tmp_path / "mask.npy", np.ones((16, 16), np.uint8))
    for action, pixels in (("renormalize", 16 * 16 - 3), ("exclude", 16 * 16 - 10)):
        # Without a mask zero vectors are the map's background: counted, not warned
        # about; inside a given mask they are warned about.
        masked = {"mask": str(tmp_path / "mask.npy")} if action == "exclude" else {}
        proc, out = normal_map_run(tmp_path, bad, action, nonunit=action, **masked)
        assert proc.returncode == 0, proc.stderr
        assert "warning:" in proc.stderr and "7 non-unit normals" in proc.stderr
        assert ("3 zero" in proc.stderr) == bool(masked), proc.stderr
        assert ("renormalised" if action == "renormalize" else "left out") in proc.stderr
        metrics = json.loads((out / "metrics.json").read_text())["metrics"]
        assert metrics["scene.normals.zero_normals"] == 3
        assert metrics["scene.normals.nonunit_normals"] == 7
        assert metrics["scene.normals.pixels"] == pixels
        depth = np.load(out / "depth.npy")
        assert np.isnan(depth[8, 2:5]).all() and np.isfinite(depth).sum() == pixels
        if action == "renormalize":  # the directions were right: the same depth
            np.testing.assert_allclose(depth, np.load(ref_out / "depth.npy"), atol=1e-6)
        else:
            assert np.isnan(depth[3, 4:11]).all()


@pytest.mark.parametrize("case, message, fix", [
    ("nonunit", "7 normals are not unit vectors", "nonunit: renormalize"),
    ("all zero", "no usable normal is left", "check the file"),
])
def test_unusable_normal_maps_exit_2_with_the_fix_and_write_nothing(tmp_path, case, message,
                                                                     fix):
    normals = bump_normals()
    if case == "nonunit":
        normals[3, 4:11] *= 1.25
        options = {"nonunit": "error"}
    else:
        normals[:] = 0.0
        options = {}
    proc, out = normal_map_run(tmp_path, normals, "bad", **options)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert message in proc.stderr and fix in proc.stderr, proc.stderr
    assert not out.exists()
