"""Step ``evaluate``: errors of estimated normals and depth against the ground truth.

The measures are :func:`hjvision.plugins.scenes.evaluation.evaluate_reconstruction`'s:
angular error of the normals, depth RMSE after removing what integration leaves free
(an offset for height, a scale for perspective log-depth), per connected piece.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.plugin import Light, Params, Step
from hjvision.plugins.scenes.evaluation import (  # noqa: F401 - public names of this module
    aligned_depth_residual,
    angular_errors,
    camera_alignment,
    evaluate_reconstruction,
)


class Evaluate(Step):
    """Angular error of the normals and depth RMSE against the ground truth.

    Every pair present is evaluated (normals with gt_normals, depth with gt_depth) on the
    mask where both are finite. Metrics (each ``evaluate.<name>`` in a run):
    ``normals.mean_angular_error_deg``,
    ``normals.median_angular_error_deg``, ``normals.missing_pixels`` (mask pixels without
    an estimate), ``depth.rmse``, ``depth.rmse_relative``, ``depth.missing_pixels``;
    for a perspective camera ``depth.mean_abs_error`` (after the median-ratio scale) and
    ``depth.mean_abs_error_relative``; with ``estimated_lights`` (uncalibrated methods)
    and the true ``lights`` (distant ones), the ``lights.*`` errors and residual GBR of
    :func:`~hjvision.plugins.scenes.evaluation.light_errors`.

    References
    ----------
    .. [1] Y. Queau, J.-D. Durou, J.-F. Aujol, "Normal integration: a survey", Journal of
       Mathematical Imaging and Vision 60 (2018) 576-593. doi:10.1007/s10851-017-0773-x
       (RMSE after removing what integration leaves free)
    """

    name = "evaluate"
    summary = "Angular error of normals and aligned depth RMSE against the ground truth"
    references = (
        "Y. Queau, J.-D. Durou, J.-F. Aujol, Normal integration: a survey, Journal of "
        "Mathematical Imaging and Vision 60 (2018) 576-593. doi:10.1007/s10851-017-0773-x",
    )
    uses = ("normals", "gt_normals", "depth", "gt_depth", "mask", "grid", "camera",
            "lights", "estimated_lights")

    class Params(Params):
        depth_alignment: Literal["auto", "offset", "scale"] = Field(
            "auto", description="What is removed from the depth before the RMSE, per "
            "connected piece: offset (height), scale (perspective log-depth), or auto "
            "(ask the camera).")

    def run(self, ctx):
        def get(name):
            return ctx.get(name) if ctx.has(name) else None

        mask = get("mask")
        estimated, true = get("estimated_lights"), get("lights")
        if true is not None and estimated is not None:
            from hjvision.plugins.schemes.photometric_stereo import light_matrix

            if isinstance(true, Light) and not true.distant:
                ctx.warn(f"evaluate: no light errors: the true lights ({true.name}) are "
                         "not distant, the estimated ones are")
                estimated = true = None
            else:
                true = light_matrix(true)
        result = evaluate_reconstruction(
            get("normals"), get("gt_normals"), get("depth"), get("gt_depth"),
            None if mask is None else np.asarray(mask, dtype=bool),
            alignment=self.params.depth_alignment, camera=get("camera"), grid=get("grid"),
            lights=estimated, gt_lights=true)
        for name, value in result.metrics.items():
            ctx.metric(name, value)
        if not result.compared:
            ctx.warn("evaluate: nothing to compare (needs normals with gt_normals, or depth "
                     "with gt_depth, on a common finite region)")
        return {}
