"""Errors of reconstructed normals and depth against the ground truth.

Normals: the angle between estimate and truth, ``atan2(|n x m|, n . m)`` (accurate for
small angles, unlike ``arccos``), in degrees; its mean and median over the mask.

Depth: integration fixes depth only up to what the integrated variable leaves free, on
each connected piece (4-connectivity) of the evaluated region separately:

- ``offset`` (orthographic height): ``d + c``; c is the mean of ``gt - d`` on the piece.
- ``scale`` (perspective log-depth, ``d = exp(v)``, v free up to a constant): ``s d``;
  s = <d, gt> / <d, d> on the piece, the least-squares scale.
- ``auto`` asks the camera (``Camera.depth_alignment``).

``depth.rmse`` is the RMSE after alignment, ``depth.rmse_relative`` that RMSE divided by
the range (max - min) of the true depth on the evaluated pixels. With the ``scale``
alignment, ``depth.mean_abs_error`` (and ``_relative``, over the mean true depth) is the
mean absolute error after the median-ratio scale ``s = median(gt / d)`` per piece, the
measure of the perspective-integration literature, robust to outlying pixels.

Lights (uncalibrated methods): :func:`light_errors` gives the angles between estimated
and true directions and the residual generalized bas-relief transform ``G`` with
``S_est ~ S_true G^T`` up to a scale, ``G = [[1, 0, 0], [0, 1, 0], [mu, nu, lambda]]``:
(0, 0, 1) when the ambiguity was resolved.

References
----------
.. [1] Y. Queau, J.-D. Durou, J.-F. Aujol, "Normal integration: a survey", Journal of
   Mathematical Imaging and Vision 60 (2018) 576-593. doi:10.1007/s10851-017-0773-x
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hjvision.errors import InputError
from hjvision.lazy import lazy_module

ndimage = lazy_module("scipy.ndimage")


def angular_errors(normals, gt_normals, region) -> np.ndarray:
    """Angles in degrees between the two normal fields at the pixels of ``region``.

    Examples
    --------
    >>> import numpy as np
    >>> n = np.array([[[0.0, 0.0, 1.0]]]); m = np.array([[[0.0, 1.0, 1.0]]]) / np.sqrt(2)
    >>> angular_errors(n, m, np.ones((1, 1), bool)).round(12).tolist()
    [45.0]
    """
    n = np.asarray(normals, dtype=np.float64)[region]
    m = np.asarray(gt_normals, dtype=np.float64)[region]
    cross = np.linalg.norm(np.cross(n, m), axis=-1)
    dot = np.einsum("ij,ij->i", n, m)
    return np.degrees(np.arctan2(cross, dot))


def aligned_depth_residual(depth, gt_depth, region, alignment: str) -> np.ndarray:
    """``aligned(depth) - gt`` at the pixels of ``region``, aligned piece by piece."""
    labels, pieces = ndimage.label(region)
    labels = labels[region]
    d = np.asarray(depth, dtype=np.float64)[region]
    g = np.asarray(gt_depth, dtype=np.float64)[region]
    size = pieces + 1
    if alignment == "offset":
        count = np.bincount(labels, minlength=size)
        shift = np.bincount(labels, weights=g - d, minlength=size) / np.maximum(count, 1)
        return d + shift[labels] - g
    if alignment == "scale":
        dd = np.bincount(labels, weights=d * d, minlength=size)
        dg = np.bincount(labels, weights=d * g, minlength=size)
        scale = np.divide(dg, dd, out=np.zeros(size), where=dd > 0)
        return scale[labels] * d - g
    raise InputError(f"unknown depth alignment {alignment!r}", hint="use offset or scale")


def median_scaled_abs_error(depth, gt_depth, region) -> np.ndarray:
    """``|s d - gt|`` at the pixels of ``region``, ``s = median(gt / d)`` per piece."""
    labels, pieces = ndimage.label(region)
    labels = labels[region]
    d = np.asarray(depth, dtype=np.float64)[region]
    g = np.asarray(gt_depth, dtype=np.float64)[region]
    scale = np.ones(pieces + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = g / d
    for piece in range(1, pieces + 1):
        inside = (labels == piece) & np.isfinite(ratio)
        if inside.any():
            scale[piece] = np.median(ratio[inside])
    return np.abs(scale[labels] * d - g)


def light_errors(estimated, true) -> dict[str, float]:
    """Angles between estimated and true light directions, and the residual GBR.

    Metrics ``lights.mean_angular_error_deg``, ``lights.max_angular_error_deg``,
    ``lights.gbr_mu``, ``lights.gbr_nu``, ``lights.gbr_lambda`` (the best-fitting
    ``G = [[1, 0, 0], [0, 1, 0], [mu, nu, lambda]]`` with ``S_est ~ c S_true G^T``) and
    ``lights.gbr_misfit`` (relative residual of that fit: 0 when the estimate is a GBR
    transform of the truth).

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 0.87], [0.0, 0.5, 0.87], [0.3, 0.3, 0.9]])
    >>> G = np.array([[1.0, 0, 0], [0, 1.0, 0], [0.2, -0.1, 1.5]])
    >>> m = light_errors(2.0 * S @ G.T, S)
    >>> [round(m[k], 9) for k in ("lights.gbr_mu", "lights.gbr_nu", "lights.gbr_lambda")]
    [0.2, -0.1, 1.5]
    """
    est = np.asarray(estimated, dtype=np.float64)
    ref = np.asarray(true, dtype=np.float64)
    if est.shape != ref.shape or est.ndim != 2 or est.shape[1] != 3:
        raise InputError(f"estimated lights {est.shape} and true lights {ref.shape} differ",
                         hint="one (x, y, z) row per image in both")
    angles = angular_errors(est[None], ref[None], np.ones((1, len(est)), bool))
    # S_est = c S_true G^T: the first two rows of c G are (c, 0, 0), (0, c, 0)
    cg = np.linalg.lstsq(ref, est, rcond=None)[0].T
    c = 0.5 * (cg[0, 0] + cg[1, 1])
    gbr_fit = np.array([[c, 0, 0], [0, c, 0], cg[2]])
    misfit = np.linalg.norm(est - ref @ gbr_fit.T) / np.linalg.norm(est)
    g = cg[2] / c
    return {"lights.mean_angular_error_deg": float(angles.mean()),
            "lights.max_angular_error_deg": float(angles.max()),
            "lights.gbr_mu": float(g[0]), "lights.gbr_nu": float(g[1]),
            "lights.gbr_lambda": float(g[2]), "lights.gbr_misfit": float(misfit)}


def camera_alignment(camera, grid) -> str:
    """``offset`` or ``scale``: what the camera's integral leaves free in the depth."""
    return camera.depth_alignment(grid)


@dataclasses.dataclass
class Evaluation:
    """Metrics by name (``normals.*``, ``depth.*``) and whether any error was measured
    (False when no pair had a common finite region)."""

    metrics: dict[str, float | int]
    compared: bool


def evaluate_reconstruction(normals=None, gt_normals=None, depth=None, gt_depth=None,
                            mask=None, *, alignment="auto", camera=None, grid=None,
                            lights=None, gt_lights=None) -> Evaluation:
    """Angular error of the normals and aligned depth RMSE against the ground truth.

    Every pair given is evaluated (normals with gt_normals, depth with gt_depth) on the
    mask (default: everywhere) where both are finite. Metrics:
    ``normals.missing_pixels`` (mask pixels with a truth but no estimate),
    ``normals.mean_angular_error_deg``, ``normals.median_angular_error_deg``,
    ``depth.missing_pixels``, ``depth.rmse``, ``depth.rmse_relative``, with the scale
    alignment ``depth.mean_abs_error`` and ``depth.mean_abs_error_relative``; with
    ``lights`` (estimated) and ``gt_lights``, :func:`light_errors`. Pixel counts are
    integers.

    ``alignment`` is ``offset``, ``scale`` or ``auto``: the camera's
    ``depth_alignment(grid)`` when both are given, else ``offset``.

    References
    ----------
    .. [1] Y. Queau, J.-D. Durou, J.-F. Aujol, "Normal integration: a survey", Journal of
       Mathematical Imaging and Vision 60 (2018) 576-593. doi:10.1007/s10851-017-0773-x

    Examples
    --------
    >>> import numpy as np
    >>> gt = np.arange(12.0).reshape(3, 4)
    >>> result = evaluate_reconstruction(depth=gt + 5.0, gt_depth=gt)
    >>> result.compared, result.metrics["depth.rmse"]
    (True, 0.0)
    """
    metrics: dict[str, float] = {}
    compared = False
    mask = None if mask is None else np.asarray(mask, dtype=bool)
    if normals is not None and gt_normals is not None:
        inside = np.ones(gt_normals.shape[:2], bool) if mask is None else mask
        known = inside & np.isfinite(gt_normals).all(axis=-1)
        region = known & np.isfinite(normals).all(axis=-1)
        metrics["normals.missing_pixels"] = int(np.count_nonzero(known & ~region))
        if region.any():
            errors = angular_errors(normals, gt_normals, region)
            metrics["normals.mean_angular_error_deg"] = float(errors.mean())
            metrics["normals.median_angular_error_deg"] = float(np.median(errors))
            compared = True
    if depth is not None and gt_depth is not None:
        inside = np.ones(np.shape(gt_depth), bool) if mask is None else mask
        known = inside & np.isfinite(gt_depth)
        region = known & np.isfinite(depth)
        metrics["depth.missing_pixels"] = int(np.count_nonzero(known & ~region))
        if region.any():
            if alignment == "auto":
                alignment = ("offset" if camera is None or grid is None
                             else camera.depth_alignment(grid))
            residual = aligned_depth_residual(depth, gt_depth, region, alignment)
            rmse = float(np.sqrt(np.mean(residual**2)))
            span = float(np.ptp(np.asarray(gt_depth)[region]))
            metrics["depth.rmse"] = rmse
            metrics["depth.rmse_relative"] = rmse / span if span > 0 else np.nan
            if alignment == "scale":
                mae = float(median_scaled_abs_error(depth, gt_depth, region).mean())
                mean = float(np.mean(np.asarray(gt_depth)[region]))
                metrics["depth.mean_abs_error"] = mae
                metrics["depth.mean_abs_error_relative"] = mae / mean if mean else np.nan
            compared = True
    if lights is not None and gt_lights is not None:
        metrics.update(light_errors(lights, gt_lights))
        compared = True
    return Evaluation(metrics, compared)
