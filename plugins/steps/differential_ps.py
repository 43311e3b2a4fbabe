"""Step ``differential_ps``: depth straight from image pairs (differential photometric
stereo), two images with boundary data or three and more without."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.errors import InputError
from hjvision.plugin import Params, PluginSpec, Step, plugin_field
from hjvision.plugins.schemes.characteristics import (
    SCHEMES,
    blinn_phong_fit,
    differential_ps,
    from_normals,
    lambertian_fit,
)

METRICS = ("sweeps", "converged", "no_equation_pixels", "specular_pixels")


class DifferentialPS(Step):
    """Depth from k >= 2 images by the linear PDEs of image pairs
    (:func:`hjvision.differential_ps`), solved along their characteristics.

    Two images need Dirichlet data on the mask's edge (``boundary``: the scene's
    ``ground_truth``, or a ``file``); three or more under non-coplanar lights need none
    (``auto`` picks by the number of images). ``separation`` blends in the Blinn-Phong
    specular equations of exponent ``shininess``: ``ground_truth`` renders the
    specular part of a synthetic scene from its true normals (``k_s``, ``shininess``),
    ``lambertian_fit`` and ``blinn_phong_fit`` separate automatically (k >= 4).
    Metrics: ``differential_ps.sweeps``, ``differential_ps.converged``,
    ``differential_ps.no_equation_pixels``, ``differential_ps.specular_pixels``.

    References
    ----------
    .. [1] R. Mecca, M. Falcone, "Uniqueness and approximation of a photometric
       shape-from-shading model", SIAM Journal on Imaging Sciences 6(1) (2013) 616-659.
    .. [2] S. Tozza, R. Mecca, M. Duocastella, A. Del Bue, "Direct differential
       photometric stereo shape recovery of diffuse and specular surfaces", Journal of
       Mathematical Imaging and Vision 56(1) (2016) 57-76. doi:10.1007/s10851-016-0633-0
    """

    name = "differential_ps"
    summary = "Depth from image pairs by the characteristics of b . grad u = f (PS-SfS)"
    references = (
        "R. Mecca, M. Falcone, \"Uniqueness and approximation of a photometric "
        "shape-from-shading model\", SIAM Journal on Imaging Sciences 6(1) (2013) 616-659",
        "S. Tozza, R. Mecca, M. Duocastella, A. Del Bue, \"Direct differential photometric "
        "stereo shape recovery of diffuse and specular surfaces\", Journal of Mathematical "
        "Imaging and Vision 56(1) (2016) 57-76. doi:10.1007/s10851-016-0633-0",
    )
    needs = ("images", "lights", "mask", "grid")
    uses = ("camera", "gt_depth", "gt_normals")
    provides = ("depth", "normals")

    class Params(Params):
        method: Literal[SCHEMES] = Field(
            "sl_backward", description="sl_backward / sl_forward: semi-Lagrangian along "
            "rho = b/|b| (bilinear interpolation); upwind: finite-difference sweep.")
        reflectance: PluginSpec = plugin_field(
            "reflectance", "lambert", description="Model whose image ratios give the "
                                                  "(diffuse) pair equations.")
        images: list[int] | None = Field(
            None, min_length=2, description="Indices of the images (and lights) to use; "
                                            "default: all.")
        boundary: Literal["auto", "ground_truth", "file", "none"] = Field(
            "auto", description="Depth on the mask's edge: the scene's ground truth, a "
                                ".npy file (path), or none; auto: ground_truth for two "
                                "images, none for more.")
        path: str | None = Field(None, description="A .npy depth map (boundary: file).")
        separation: Literal["none", "ground_truth", "lambertian_fit",
                            "blinn_phong_fit"] = Field(
            "none", description="Diffuse/specular separation for the specular blend: the "
                                "synthetic scene's true components; automatic (k >= 4): "
                                "the Lambertian fit without each pixel's brightest image "
                                "(sharp lobes), or a fit of Lambert plus a Blinn-Phong "
                                "lobe of the given shininess (broad lobes).")
        shininess: float | None = Field(None, gt=0.0, le=1e4, description="Blinn-Phong "
                                        "exponent c of the highlights (with a separation).")
        k_s: float = Field(0.5, gt=0.0, le=1.0, description="Specular coefficient the "
                           "scene was rendered with (separation: ground_truth).")
        threshold: float = Field(0.02, ge=0.0, lt=1.0, description="Specular parts below "
                                 "this are zero; alpha = 0 where every image exceeds it.")
        tol: float = Field(1e-10, gt=0.0, description="Stop when four sweeps in a row change "
                                                      "the depth variable by less.")
        max_sweeps: int = Field(4000, ge=1, description="Cap on the sweeps.")

    def validate(self):
        p = self.params
        if p.separation != "none" and p.shininess is None:
            raise InputError("a specular blend needs the shininess c of the highlights",
                             hint="set shininess: 20 (the Blinn-Phong exponent), or "
                                  "separation: none", where="shininess")
        if p.boundary == "file" and not p.path:
            raise InputError("boundary: file needs a path", hint="set path: depth.npy",
                             where="path")
        if p.boundary == "none" and p.images is not None and len(p.images) == 2:
            raise InputError("two images need Dirichlet data on the mask's edge",
                             hint="boundary: ground_truth or file, or a third image",
                             where="boundary")

    def _boundary(self, ctx, k):
        p = self.params
        choice = p.boundary
        if choice == "auto":
            choice = "ground_truth" if k == 2 else "none"
        if choice == "none":
            return None
        if choice == "ground_truth":
            if not ctx.has("gt_depth"):
                raise InputError("boundary: ground_truth needs the scene's gt_depth",
                                 hint="use scene.synthetic, or boundary: file",
                                 where="boundary")
            return ctx.get("gt_depth")
        try:
            return np.load(p.path)
        except OSError as exc:
            raise InputError(f"cannot read the boundary depth {p.path!r}: {exc}",
                             hint="give a .npy file of the image's shape") from None

    def _separation(self, ctx, images, lights, mask, camera, grid):
        p = self.params
        if p.separation == "none":
            return None
        if p.separation == "lambertian_fit":
            return lambertian_fit(images, lights.directions(), mask, p.threshold)
        if p.separation == "blinn_phong_fit":
            return blinn_phong_fit(images, lights.directions(), mask, p.shininess,
                                   camera.view_directions(grid), p.threshold)
        if not ctx.has("gt_normals"):
            raise InputError("separation: ground_truth needs the scene's gt_normals",
                             hint="use scene.synthetic, or separation: lambertian_fit",
                             where="separation")
        return from_normals(images, ctx.get("gt_normals"), lights, camera, grid, mask,
                            p.k_s, p.shininess, p.threshold)

    def run(self, ctx):
        from hjvision.plugins.lights.directional import Directional

        p = self.params
        images = np.asarray(ctx.get("images"), dtype=np.float64)
        lights = ctx.get("lights")
        if p.images is not None:
            if max(p.images) >= len(images):
                raise InputError(f"image {max(p.images)} does not exist ({len(images)} "
                                 "images)", hint=f"indices 0 to {len(images) - 1}",
                                 where="images")
            scaled = np.asarray(lights.directions())[p.images]
            norms = np.linalg.norm(scaled, axis=1)
            lights = Directional(directions=(scaled / norms[:, None]).tolist(),
                                 intensities=norms.tolist())
            images = images[p.images]
        camera = ctx.get("camera") if ctx.has("camera") else None
        grid, mask = ctx.get("grid"), ctx.get("mask")
        if camera is None:
            camera = ctx.registry.create("camera", {"use": "orthographic"})
        boundary = self._boundary(ctx, len(images))
        if boundary is None and len(images) == 2:
            raise InputError("two images give one equation, whose characteristics need "
                             "Dirichlet data on the mask's edge",
                             hint="boundary: ground_truth (synthetic scene) or file, or a "
                                  "third image under a light not coplanar with the two",
                             where="boundary")
        sep = self._separation(ctx, images, lights, mask, camera, grid)
        reflectance = ctx.registry.create("reflectance", p.reflectance)
        # a bar of the sweep cap: it closes early when the sweeps settle
        with ctx.progress(p.max_sweeps, f"differential_ps ({p.method})") as bar:
            result = differential_ps(
                images, lights, mask, camera=camera, grid=grid, boundary=boundary,
                method=p.method, reflectance=reflectance, separation=sep,
                shininess=p.shininess, tol=p.tol, max_sweeps=p.max_sweeps,
                callback=lambda sweep, z, change: bar.advance())
        for key in METRICS:
            if key in result.diagnostics:
                ctx.metric(key, result.diagnostics[key])
        return {"depth": result.depth, "normals": result.normals}

    def views(self):
        import rerun.blueprint as rrb

        return [rrb.Spatial2DView(name="depth", origin="/estimate/depth")]

    def record(self, ctx, outputs):
        import rerun as rr

        from hjvision.recording import normals_to_rgb

        depth = np.nan_to_num(outputs["depth"], nan=0.0).astype(np.float32)
        ctx.rec.log("/estimate/depth", rr.DepthImage(depth))
        ctx.rec.log("/estimate/normals", rr.Image(normals_to_rgb(outputs["normals"])))
