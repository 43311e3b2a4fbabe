"""Step segment: the adapter of hjvision.segment in a pipeline (params, files, recording).

The algorithm itself is tested in tests/plugins/levelset.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from hjvision.errors import InputError
from hjvision.pipeline import run_pipeline
from hjvision.plugins.levelset import segment
from hjvision.plugins.steps.scene_shapes import SceneShapes
from hjvision.plugins.steps.segment import Segment
from hjvision.testing import rrd_entities

START = [{"type": "circle", "center": [0.0, 0.0], "radius": 0.25}]
ROOT = Path(__file__).resolve().parents[3]


def _config(tmp_path, segment=None, scene=None):
    return {"version": 1, "name": "seg", "output": str(tmp_path / "run"),
            "steps": [{"use": "scene.shapes", "shape": [52, 52], **(scene or {})},
                      {"use": "segment", "sigma": 0.0, "front": START, **(segment or {})}]}


@pytest.mark.parametrize("solver", [{}, {"sparse_field": False}])
def test_step_gives_the_library_result(tmp_path, solver):
    """By default the step runs on the sparse field; ``sparse_field: false`` pins the
    full grid, the default of the library function."""
    params = {"extended": True, "mu": 2.0, "tol": 0.2}
    result = run_pipeline(_config(tmp_path, {**params, **solver}), write=False)
    images, grid, gt = SceneShapes(shape=(52, 52)).generate()
    direct = segment(images[0], START, grid=grid, sigma=0.0, truth=gt,
                     sparse_field=solver.get("sparse_field", True), **params)
    np.testing.assert_array_equal(result.artifacts["levelset"], direct.levelset)
    np.testing.assert_array_equal(result.artifacts["segmentation"], direct.segmentation)
    for name in ("iterations", "converged", "dt", "E_inf", "E_1", "p_err_rel", "dice"):
        assert result.metrics[f"segment.{name}"] == direct.metrics[name], name
    assert type(result.metrics["segment.iterations"]) is int
    assert type(result.metrics["segment.converged"]) is bool


@pytest.mark.parametrize(("params", "sparse"), [
    ({}, True), ({"scheme": {"use": "llf"}}, True), ({"sparse_field": False}, False),
    ({"scheme": {"use": "weno5"}}, False), ({"boundary": "extrapolate"}, False),
    ({"narrow_band": True}, False), ({"reinitialize": 10}, False),
    ({"sparse_field": True, "curvature": 0.01}, True),
])
def test_default_solver_is_the_sparse_field_unless_a_full_grid_option_is_set(params,
                                                                             sparse):
    step = Segment(front=START, **params)
    scheme = params.get("scheme", {"use": "llf"})["use"]
    assert step.sparse_field(scheme) is sparse
    assert step.arguments((52, 52), scheme)["sparse_field"] is sparse


def test_front_mask_file_is_the_front(tmp_path):
    images, grid, _ = SceneShapes(shape=(52, 52)).generate()
    X, Y = grid.mesh()
    inside = np.hypot(X, Y) < 0.25
    np.save(tmp_path / "front.npy", inside)
    config = _config(tmp_path, {"front": None, "front_mask": str(tmp_path / "front.npy"),
                                "max_iterations": 5})
    with pytest.warns(UserWarning, match="did not converge"):
        result = run_pipeline(config, write=False)
    direct = segment(images[0], inside, grid=grid, sigma=0.0, max_iterations=5,
                     sparse_field=True)
    np.testing.assert_array_equal(result.artifacts["levelset"], direct.levelset)
    np.save(tmp_path / "empty.npy", np.zeros((52, 52), bool))
    with pytest.raises(InputError, match="empty"):
        run_pipeline(_config(tmp_path, {"front": None,
                                        "front_mask": str(tmp_path / "empty.npy")}),
                     write=False)
    with pytest.raises(InputError, match="has shape"):
        np.save(tmp_path / "small.npy", np.ones((5, 5), bool))
        run_pipeline(_config(tmp_path, {"front": None,
                                        "front_mask": str(tmp_path / "small.npy")}),
                     write=False)


def test_params_are_checked_before_running():
    with pytest.raises(InputError, match="not both"):
        Segment(front=START, front_mask="x.npy")
    with pytest.raises(InputError, match="empty list"):
        Segment(front=[])
    with pytest.raises(InputError, match="parameters of velocity c2"):
        Segment(velocity="c1", M1=1.0)


def test_image_index_outside_the_images_is_refused(tmp_path):
    with pytest.raises(InputError, match="image_index 3"):
        run_pipeline(_config(tmp_path, {"image_index": 3}), write=False)


@pytest.mark.slow
@pytest.mark.parametrize("scheme", [
    {"use": "weno5"},
    {"use": "adaptive_filtered", "monotone": {"use": "llf"}, "high_order": {"use": "lax_wendroff"}},
])
def test_high_order_schemes_segment_with_c_tilde(tmp_path, scheme):
    """Any HJ scheme plugin drives the step; with c~ they stop on the same strip."""
    result = run_pipeline(_config(tmp_path, {"extended": True, "scheme": scheme}),
                          write=False)
    assert result.metrics["segment.converged"] is True
    grid = result.artifacts["grid"]
    assert result.metrics["segment.p_err_rel"] < 6.0 * max(grid.dx, grid.dy) / 2.25  # one cell


def test_cfl_above_the_schemes_bound_is_refused(tmp_path):
    with pytest.raises(InputError, match="above the stable bound"):
        run_pipeline(_config(tmp_path, {"cfl": 1.5}), write=False)


def test_iteration_cap_keeps_results_marks_not_converged_and_warns(tmp_path):
    with pytest.warns(UserWarning, match="did not converge.*max_iterations = 3"):
        result = run_pipeline(_config(tmp_path, {"max_iterations": 3}),
                              show_progress=False)
    assert result.metrics["segment.converged"] is False
    assert result.metrics["segment.iterations"] == 3
    assert any("did not converge" in w for w in result.warnings)
    out = result.output
    assert (out / "segmentation.npy").exists() and (out / "levelset.npy").exists()
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["metrics"]["segment.converged"] is False
    assert "segment.p_err_rel" in saved["metrics"] and "segment.dice" in saved["metrics"]


def test_pipeline_records_front_phi_and_stopping_errors(tmp_path):
    result = run_pipeline(_config(tmp_path, {"extended": True, "log_every": 5,
                                             "phi_every": 20}), show_progress=False)
    assert result.metrics["segment.converged"] is True
    seg = np.load(result.output / "segmentation.npy")
    assert seg.dtype == bool and seg.shape == (52, 52)
    rows = rrd_entities(result.output / "run.rrd")
    n = result.metrics["segment.iterations"]
    # the front at iteration 0, every 5th and the last, v every 20th; E_inf and E_1 at
    # every iteration, and their last values once more as the step's summary metrics.
    assert rows["/levelset/front"] == len({0, n, *range(5, n + 1, 5)})
    assert rows["/levelset/phi"] == len({0, n, *range(20, n + 1, 20)})
    png = cv2.imread(str(result.output / "segmentation.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(png, seg.astype(np.uint8) * 255)
    assert rows["/metrics/segment.E_inf"] == rows["/metrics/segment.E_1"] == n + 1
    for path in ("/metrics/segment.dice", "/ground_truth/mask", "/input/images/0",
                 "/estimate/segmentation"):
        assert path in rows, path


# ------------------------------------------------- blow-up and false convergence (CLI)


@pytest.mark.slow  # a subprocess each
def test_cli_blow_up_exits_2_and_writes_no_nan(tmp_path):
    """examples/segment_rhombus.yaml with c and Lax-Wendroff at cfl 0.7 blew up to
    E_inf = 7.8e148 and wrote NaN into metrics.json with exit 0."""
    from hjvision.testing import run_cli

    out = tmp_path / "run"
    proc = run_cli("run", "examples/segment_rhombus.yaml", "-o", str(out), "--no-record",
                   "--set", "steps[1].extended=false", "--set",
                   "steps[1].scheme={use: lax_wendroff}", "--set", "steps[1].cfl=0.7",
                   "--set", "steps[1].max_iterations=3000", cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert "diverged" in proc.stderr and "lower cfl" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (out / "metrics.json").exists()


@pytest.mark.slow
def test_cli_small_cfl_does_not_converge_after_one_iteration(tmp_path):
    """cfl 0.02 reported 'converged' after 1 iteration with Dice 0.16 (E_inf per step)."""
    from hjvision.testing import run_cli

    out = tmp_path / "run"
    proc = run_cli("run", "examples/segment_rhombus.yaml", "-o", str(out), "--no-record",
                   "--set", "steps[1].cfl=0.02", "--set", "steps[1].max_iterations=20000",
                   cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    # 25x the 164 iterations of cfl 0.5, on the same edge
    assert metrics["segment.converged"] is True
    assert 0.95 * 25 * 164 < metrics["segment.iterations"] < 1.05 * 25 * 164
    assert metrics["segment.dice"] > 0.98
