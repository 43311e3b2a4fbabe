"""The photometric-stereo and integration examples of issue 10 run and give what their
headers state: uncalibrated PS within 2x calibrated least squares with a residual GBR of
the identity, sbl and l1 beating least squares on the shadowed shiny scene, a normal map
from a PNG integrated by poisson (the crack smeared) and by edge_preserving (kept)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hjvision.pipeline import run_pipeline

pytestmark = pytest.mark.slow  # each example runs its pipeline (1-4 s)

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples"


def metrics(name, method=None, monkeypatch=None):
    config = yaml.safe_load((EXAMPLES / f"{name}.yaml").read_text())
    if method is not None:
        config["steps"][1]["method"] = {"use": method}
    monkeypatch.chdir(ROOT)  # the data paths of the examples are relative to the root
    return run_pipeline(config, write=False, record=False, show_progress=False).metrics


def test_uncalibrated_within_twice_least_squares_and_the_gbr_resolved(monkeypatch):
    m = metrics("ps_uncalibrated_bumps", monkeypatch=monkeypatch)
    calibrated = metrics("ps_uncalibrated_bumps", "least_squares", monkeypatch)
    error = m["evaluate.normals.mean_angular_error_deg"]
    reference = calibrated["evaluate.normals.mean_angular_error_deg"]
    assert 0.3 < reference < 0.5  # noise 0.005 on 8 images: measured 0.422
    assert error < 2 * reference  # measured 0.428
    assert abs(m["evaluate.lights.gbr_mu"]) < 0.015 and abs(m["evaluate.lights.gbr_nu"]) < 0.015
    assert abs(m["evaluate.lights.gbr_lambda"] - 1) < 0.02
    assert m["evaluate.lights.mean_angular_error_deg"] < 0.5  # measured 0.072


def test_robust_methods_beat_least_squares_on_the_shadowed_scene(monkeypatch):
    errors = {method: metrics("ps_robust_shadows", method, monkeypatch)
              for method in ("sbl", "l1", "least_squares")}
    mean = {k: v["evaluate.normals.mean_angular_error_deg"] for k, v in errors.items()}
    assert 1.4 < mean["least_squares"] < 1.5  # measured 1.468: cast shadows, highlights
    assert mean["sbl"] < 0.67 and mean["l1"] < 0.78  # measured 0.637, 0.742
    depth = {k: v["evaluate.depth.rmse_relative"] for k, v in errors.items()}
    assert depth["sbl"] < 0.5 * depth["least_squares"]  # measured 0.25 % vs 1.09 %


def test_normal_map_integration_smears_the_crack_edge_preserving_keeps_it(monkeypatch):
    plain = metrics("integrate_normal_map", monkeypatch=monkeypatch)
    edge = metrics("integrate_edge_preserving_crack", monkeypatch=monkeypatch)
    assert plain["scene.normals.pixels"] == 128 * 128
    assert plain["scene.normals.nonunit_normals"] == 0  # 16-bit coding within 1e-4
    assert 5.5 < plain["evaluate.depth.rmse"] < 6.5  # pixels; measured 5.963
    assert edge["evaluate.depth.rmse"] < 0.2  # measured 0.158
