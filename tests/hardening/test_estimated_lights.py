"""Uncalibrated photometric stereo in a config run: the step provides the lights it
estimates (``estimated_lights``) and ``evaluate`` reports their errors and the residual
GBR against the scene's lights.

Scene: the noise-free Lambertian ``bumps`` (64 x 64, albedo 0.8) under 8 distant lights
30 degrees off the axis, every pixel lit by every light, so the images are exactly of
rank 3 and the only errors are those of the integrability step's central differences.
Measured: lights 0.021 degrees mean, 0.031 max; GBR (mu, nu, lambda) = (1.8e-4, -3.3e-4,
0.99999), misfit 3.7e-4; normals 0.021 degrees.
"""

from __future__ import annotations

import numpy as np

from hjvision.pipeline import run_pipeline


def ring(k=8, slant=30.0):
    t = 2 * np.pi * np.arange(k) / k + 0.3
    s = np.deg2rad(slant)
    return np.stack([np.sin(s) * np.cos(t), np.sin(s) * np.sin(t), np.full(k, np.cos(s))], 1)


def config(method):
    return {"version": 1, "name": "lights", "steps": [
        {"use": "scene.synthetic", "surface": "bumps", "shape": [64, 64],
         "reflectance": {"use": "lambert", "albedo": 0.8},
         "lights": {"use": "directional", "directions": ring().tolist()}},
        {"use": "photometric_stereo", "method": {"use": method}},
        {"use": "evaluate"}]}


def test_uncalibrated_run_reports_small_light_errors_and_no_residual_gbr(tmp_path):
    result = run_pipeline(config("uncalibrated"), output=tmp_path / "run", record=False,
                          show_progress=False)
    m = result.metrics
    assert m["evaluate.lights.mean_angular_error_deg"] < 0.05
    assert m["evaluate.lights.max_angular_error_deg"] < 0.1
    assert abs(m["evaluate.lights.gbr_mu"]) < 2e-3 and abs(m["evaluate.lights.gbr_nu"]) < 2e-3
    assert abs(m["evaluate.lights.gbr_lambda"] - 1.0) < 2e-3
    assert m["evaluate.lights.gbr_misfit"] < 2e-3
    assert m["evaluate.normals.mean_angular_error_deg"] < 0.05
    # the artifact is saved: one light per image, pointing the way of the true ones
    estimated = np.load(tmp_path / "run" / "estimated_lights.npy")
    assert estimated.shape == (8, 3)
    cosines = np.sum(estimated * ring(), 1) / np.linalg.norm(estimated, axis=1)
    assert np.degrees(np.arccos(np.clip(cosines, -1, 1))).max() < 0.1


def test_calibrated_run_has_no_estimated_lights():
    result = run_pipeline(config("least_squares"), write=False, show_progress=False)
    assert "estimated_lights" not in result.artifacts
    assert not any(name.startswith("evaluate.lights.") for name in result.metrics)
    assert result.metrics["evaluate.normals.mean_angular_error_deg"] < 1e-9
