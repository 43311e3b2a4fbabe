"""Step ``sfs``: depth and normals from one image by shape-from-shading."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.errors import InputError
from hjvision.plugin import Params, PluginSpec, Step, plugin_field
from hjvision.plugins.schemes.photometric_stereo import light_matrix
from hjvision.plugins.schemes.stationary import sfs
from hjvision.plugins.schemes.stationary.base import StationarySolver


class ShapeFromShading(Step):
    """Solve the shape-from-shading equation of one image (:func:`hjvision.sfs`).

    Orthographic camera: Lambert, Oren-Nayar, Phong, Blinn-Phong or any model
    (``reflectance``) under a distant light, with boundary data that fixes the
    concave/convex ambiguity: ``ground_truth`` (the synthetic scene's depth),
    ``constant`` (``value``) or ``file`` (a ``.npy`` height map of the image's shape).
    Perspective camera with the point light at the optical centre: Lambert, Oren-Nayar,
    Phong, Blinn-Phong (any isotropic model), no boundary data needed (``boundary:
    none``, what ``auto`` picks for it), the camera's focal length required; the
    default method becomes semi_lagrangian there. The sup-norm change of every
    ``record_every``-th iteration, the residual of the equation at that iterate
    (``sfs.residual_max`` and ``sfs.residual_mean`` of |H(x, grad u)|, central
    differences) and the iterate go to the recording's "iteration" timeline; the last
    mean residual is the metric ``sfs.residual_mean``. Reaching ``max_iterations``
    keeps the result and warns (metric ``sfs.converged`` false).

    References
    ----------
    J.-D. Durou, M. Falcone, M. Sagona, "Numerical methods for shape-from-shading: a new
    survey with benchmarks", CVIU 109(1), 2008.
    """

    name = "sfs"
    summary = "Depth and normals from one image by shape-from-shading"
    references = (
        "J.-D. Durou, M. Falcone, M. Sagona, Numerical methods for shape-from-shading: a "
        "new survey with benchmarks, CVIU 109(1), 2008",
    )
    needs = ("images", "lights", "mask", "grid")
    uses = ("camera", "gt_depth")
    provides = ("depth", "normals")

    class Params(Params):
        method: PluginSpec = plugin_field(
            "scheme", "fast_sweeping", base=StationarySolver,
            description="Stationary solver: fast_sweeping (Godunov or Lax-Friedrichs), "
                        "fast_marching (vertical light), semi_lagrangian.")
        reflectance: PluginSpec = plugin_field(
            "reflectance", "lambert", description="Model of the surface to solve with "
                                                  "(its albedo divides the image).")
        image: int | None = Field(None, ge=0, description="Which image (and light) to "
                                  "solve when there are several.")
        boundary: Literal["auto", "ground_truth", "constant", "file", "none",
                          "lions_rouy_tourin", "maximal"] = Field(
            "auto", description="Heights on the mask's boundary ring: the scene's ground "
                                "truth, a constant, a file, or none (perspective: state "
                                "constraints); lions_rouy_tourin: the ground truth on the "
                                "ring and at the brightest points; maximal: the constant "
                                "value on the ring, whose solution is the maximal one "
                                "(Camilli-Siconolfi); auto: none for a perspective camera, "
                                "ground_truth otherwise.")
        brightness_tolerance: float = Field(
            1e-3, gt=0.0, lt=1.0, description="lions_rouy_tourin: the brightest points "
                                               "are those with I >= 1 - this.")
        value: float = Field(0.0, description="The constant height (boundary: constant).")
        path: str | None = Field(None, description="A .npy height map (boundary: file).")
        record_every: int = Field(10, ge=1, description="Log every k-th iteration.")

    def validate(self):
        if self.params.boundary == "file" and not self.params.path:
            raise InputError("boundary: file needs a path", hint="set path: heights.npy",
                             where="path")

    def _boundary(self, ctx, perspective):
        p = self.params
        choice = p.boundary
        if choice == "auto":
            choice = "none" if perspective else "ground_truth"
        if choice == "none":
            if not perspective:
                raise InputError("the orthographic equation needs boundary data",
                                 hint="boundary: ground_truth, constant or file",
                                 where="boundary")
            return None
        if choice in ("constant", "maximal"):
            return p.value
        if choice in ("ground_truth", "lions_rouy_tourin"):
            if not ctx.has("gt_depth"):
                raise InputError("boundary: ground_truth needs the scene's gt_depth",
                                 hint="use scene.synthetic, or boundary: constant / file")
            return ctx.get("gt_depth")
        try:
            return np.load(p.path)
        except OSError as exc:
            raise InputError(f"cannot read the boundary heights {p.path!r}: {exc}",
                             hint="give a .npy file of the image's shape") from None

    def run(self, ctx):
        import rerun as rr

        p = self.params
        images = np.asarray(ctx.get("images"))
        lights = ctx.get("lights")
        camera = ctx.get("camera") if ctx.has("camera") else None
        perspective = camera is not None and camera.perspective
        if images.ndim == 3 and len(images) > 1 and p.image is None:
            raise InputError(f"{len(images)} images and shape-from-shading takes one",
                             hint="say which with image: k (0 to "
                                  f"{len(images) - 1})", where="image")
        k = p.image or 0
        if images.ndim == 3 and k >= len(images):
            raise InputError(f"image {k} does not exist ({len(images)} images)",
                             hint=f"image: 0 to {len(images) - 1}", where="image")
        image = images[k] if images.ndim == 3 else images
        rec = ctx.rec

        solver = ctx.registry.create("scheme", p.method, base=StationarySolver)
        # the default method with its default parameters (a resolved run config sets
        # every field, so compared by value): the perspective equation takes the
        # semi-Lagrangian scheme only
        if perspective and solver.name == "fast_sweeping" \
                and solver.params == type(solver.params)():
            solver = ctx.registry.create("scheme", {"use": "semi_lagrangian"},
                                         base=StationarySolver)
        reflectance = ctx.registry.create("reflectance", p.reflectance)
        light = lights if perspective else light_matrix(lights)[k]
        boundary = self._boundary(ctx, perspective)
        # a bar of the iteration cap: it closes early when the change falls below tol
        with ctx.progress(solver.params.max_iterations, f"sfs ({solver.name})") as bar:
            def log(iteration, u, change):
                bar.advance()
                if iteration % p.record_every == 0:
                    rec.set_time("iteration", sequence=int(iteration))
                    rec.log("/metrics/sfs.change", rr.Scalars(float(change)))
                    iterate = np.where(np.isfinite(u) & (np.abs(u) < 1e6), u, 0.0)
                    rec.log("/sfs/iterate", rr.DepthImage(iterate.astype(np.float32)))

            result = sfs(image, light, ctx.get("mask"), method=solver, boundary=boundary,
                         camera=camera, reflectance=reflectance, grid=ctx.get("grid"),
                         callback=log, residual_every=p.record_every,
                         brightest=(p.brightness_tolerance
                                    if p.boundary == "lions_rouy_tourin" else None))
        # the residual |H(x, grad u)| of the iterates (central differences), on the
        # same timeline as the change, after the solve: sfs evaluates it itself
        for k, top, mean in result.residuals:
            rec.set_time("iteration", sequence=int(k))
            rec.log("/metrics/sfs.residual_max", rr.Scalars(float(top)))
            rec.log("/metrics/sfs.residual_mean", rr.Scalars(float(mean)))
        ctx.metric("sfs.iterations", result.iterations)
        ctx.metric("sfs.converged", bool(result.converged))
        ctx.metric("sfs.clipped_pixels", result.clipped)
        ctx.metric("sfs.residual_mean", result.residuals[-1, 2])
        if result.clipped:
            ctx.warn(f"sfs: {result.clipped} mask pixels had intensities outside (0, 1] "
                     "within the tolerance and were clipped")
        if not result.converged:
            ctx.warn(f"sfs: {solver.name} stopped at its cap of {result.iterations} "
                     f"iterations (last change {result.changes[-1]:.3g}); the result is "
                     "kept, raise max_iterations")
        return {"depth": result.depth, "normals": result.normals}

    def record(self, ctx, outputs):
        import rerun as rr

        from hjvision.recording import normals_to_rgb

        depth = outputs["depth"]
        ctx.rec.log("/estimate/depth",
                    rr.DepthImage(np.nan_to_num(depth, nan=0.0).astype(np.float32)))
        ctx.rec.log("/estimate/normals", rr.Image(normals_to_rgb(outputs["normals"])))
