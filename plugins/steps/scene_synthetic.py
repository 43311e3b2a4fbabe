"""Step ``scene.synthetic``: render a closed-form surface under a set of lights."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from hjvision.plugin import Params, PluginSpec, Step, plugin_field
from hjvision.plugins.scenes.mesh import mesh_of
from hjvision.plugins.scenes.render import DEFAULT_DIRECTIONS, render_scene
from hjvision.recording import normals_to_rgb


class SceneSynthetic(Step):
    """Render a closed-form surface with any reflectance, camera and set of lights.

    The surface is a height field on X, Y in [-1/2, 1/2] (sphere, vase, Canadian tent,
    MATLAB peaks, Gaussian bumps, two planes with a step). Ground-truth normals come
    from the analytic gradient and the same normals render the images
    (:func:`hjvision.plugins.scenes.render.render_scene`).

    - Orthographic (any camera that is not ``perspective``): the grid is
      ``Grid.from_bounds(shape)`` on the unit square and ``gt_depth`` the camera's depth
      of the surface (the height itself for the orthographic camera).
    - Perspective camera: the grid is ``Grid.pixels(shape)``, the object's base plane
      sits at ``z = -distance`` (by default the base square spans 90 % of the image),
      pixel rays (``Camera.rays``) are cast onto the surface (march + bisection on the
      closed form) and ``gt_depth`` is the distance along the optical axis. Hits on the
      wall of a discontinuity are left out of the mask.

    Then, in this order and all deterministic from the seed: cast shadows (ray
    marching on the height field toward each light; shadowed pixels keep only the
    light-independent part of the model), saturation at 1 (with a warning), Gaussian
    noise of standard deviation ``noise`` inside the mask, clipping to [0, 1] and
    quantisation to ``bits``.

    References
    ----------
    .. [1] J.-D. Durou, M. Falcone, M. Sagona, "Numerical methods for shape-from-shading:
       a new survey with benchmarks", Computer Vision and Image Understanding 109(1)
       (2008) 22-43. doi:10.1016/j.cviu.2007.09.003
    """

    name = "scene.synthetic"
    summary = "Render a closed-form surface (sphere, vase, tent, ...) under a set of lights"
    references = (
        "J.-D. Durou, M. Falcone, M. Sagona, Numerical methods for shape-from-shading: a "
        "new survey with benchmarks, Computer Vision and Image Understanding 109(1) (2008) "
        "22-43. doi:10.1016/j.cviu.2007.09.003",
    )
    provides = ("images", "lights", "mask", "grid", "camera", "gt_depth", "gt_normals",
                "gt_albedo")

    class Params(Params):
        surface: Literal["sphere", "vase", "tent", "peaks", "bumps", "step"] = Field(
            "vase", description="Closed-form surface on [-1/2, 1/2]^2: sphere (radius 0.4), "
                                "vase, tent (Canadian tent), peaks (MATLAB), bumps (three "
                                "Gaussians), step (two planes, a jump of 0.2 at x = 0).")
        shape: tuple[Annotated[int, Field(ge=8, le=16384)],
                     Annotated[int, Field(ge=8, le=16384)]] = Field(
            (256, 256), description="Image size [rows, cols] in pixels (8 to 16384 each).")
        reflectance: PluginSpec = plugin_field(
            "reflectance", "lambert", description="Reflectance model used to render.")
        camera: PluginSpec = plugin_field(
            "camera", "orthographic", description="Camera model (orthographic or "
                                                  "perspective) seeing the surface.")
        lights: PluginSpec = plugin_field(
            "light", {"use": "directional", "directions": DEFAULT_DIRECTIONS},
            description="Lights, one image per light.")
        distance: float | None = Field(
            None, gt=0.0, description="Perspective only: distance from the optical centre "
                                      "to the object's base plane (object units); default: "
                                      "the base square spans 90% of the image.")
        cast_shadows: bool = Field(False, description="Ray-march the height field toward "
                                                      "each light and darken cast shadows.")
        noise: float = Field(0.0, ge=0.0, le=1.0, description="Standard deviation of the "
                             "Gaussian noise added inside the mask (image units, 0 to 1).")
        bits: Literal[8, 16] | None = Field(None, description="Quantise the images to 8 or "
                                                             "16 bits; none keeps float64.")
        seed: int | None = Field(None, ge=0, description="Seed of the noise; default: the "
                                                         "run's seed.")

    def memory_estimate(self) -> int:
        # the images (one per light, three channels at most) and about 16 float64
        # arrays of the grid: depth, normals, albedo, mask, ray-casting work arrays
        rows, cols = self.params.shape
        lights = self.create("light", self.params.lights).count()
        return 8 * rows * cols * (3 * lights + 16)

    def planned_artifacts(self):
        return {"lights": self.create("light", self.params.lights)}

    def run(self, ctx):
        p = self.params
        scene = render_scene(
            p.surface, p.shape, ctx.registry.create("reflectance", p.reflectance),
            ctx.registry.create("camera", p.camera), ctx.registry.create("light", p.lights),
            distance=p.distance, cast_shadows=p.cast_shadows, noise=p.noise, bits=p.bits,
            seed=p.seed if p.seed is not None else ctx.seed)
        if scene.cast_shadow_fraction is not None:
            ctx.metric("cast_shadow_fraction", scene.cast_shadow_fraction)
        return {"images": scene.images, "lights": scene.lights, "mask": scene.mask,
                "grid": scene.grid, "camera": scene.camera, "gt_depth": scene.depth,
                "gt_normals": scene.normals, "gt_albedo": scene.albedo}

    def views(self):
        from hjvision.recording import scene_views, view_3d

        return [*scene_views(), view_3d()]

    def record(self, ctx, outputs):
        import rerun as rr

        images, lights, mask = outputs["images"], outputs["lights"], outputs["mask"]
        camera, grid = outputs["camera"], outputs["grid"]
        for k, img in enumerate(images):
            ctx.rec.log(f"/input/images/{k}", rr.Image(img.astype(np.float32)))
        points = camera.back_project(np.where(mask, outputs["gt_depth"], 1.0), grid)
        centre = points[mask].mean(axis=0)
        size = float(np.ptp(points[mask][:, 0]))
        dirs, _ = lights.incident(centre[None])
        positions = None if lights.distant else lights.positions
        for k in range(lights.count()):
            if positions is None:
                arrow = rr.Arrows3D(origins=[centre], vectors=[0.75 * size * dirs[k, 0]])
            else:
                arrow = rr.Arrows3D(origins=[positions[k]],
                                    vectors=[0.25 * (centre - positions[k])])
            ctx.rec.log(f"/input/lights/{k}", arrow)
        depth = np.nan_to_num(outputs["gt_depth"], nan=0.0).astype(np.float32)
        ctx.rec.log("/ground_truth/depth", rr.DepthImage(depth))
        ctx.rec.log("/ground_truth/normals", rr.Image(normals_to_rgb(outputs["gt_normals"])))
        ctx.rec.log("/ground_truth/mask", rr.SegmentationImage(mask.astype(np.uint8)))
        vertices, triangles, normals = mesh_of(points, outputs["gt_normals"], mask)
        ctx.rec.log("/ground_truth/mesh", rr.Mesh3D(vertex_positions=vertices,
                                                    triangle_indices=triangles,
                                                    vertex_normals=normals))
