"""Step ``segment``: level-set segmentation, v_t + c(x) |grad v| = 0 (Malladi-Sethian-Vemuri)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.errors import InputError
from hjvision.hj import HJScheme
from hjvision.plugin import Params, PluginSpec, Step, plugin_field
from hjvision.plugins.levelset import Shape, default_grid, load_mask_file, segment, zero_contour

# Class ids of the segmentation images (AnnotationContext at /estimate/segmentation).
CLASSES = [(0, "outside", (0, 0, 0)), (1, "inside", (255, 64, 32))]


class Segment(Step):
    """Level-set segmentation of one image: :func:`hjvision.segment` with these params.

    The image is the ``image_index``-th of ``images`` on the ``grid`` artifact (without
    one, the image spans [0, 1] along its longer side); ``gt_mask``, when a scene step
    provides one, is the ground truth of ``p_err_rel``, ``p_err_1`` and ``dice``.
    ``front_mask`` reads the initial front from a file (.npy or image, nonzero
    inside). It runs on the sparse field unless ``sparse_field: false`` or an option
    only the full grid has (a scheme other than llf, extrapolated borders, the narrow
    band, reinitialisation) asks for the full grid; :func:`hjvision.segment` itself
    defaults to the full grid. A run that does not converge keeps its results and
    warns. Recording, on
    the timeline ``iteration``: ``/levelset/front`` every ``log_every`` iterations,
    ``/levelset/phi`` (an image a frame) every ``phi_every``, both at the start and the
    end; ``/metrics/segment.E_inf`` and ``/metrics/segment.E_1`` per iteration; the final
    ``/estimate/segmentation`` (SegmentationImage), also written as
    ``segmentation.png`` (255 inside) into the run folder. See docs/segmentation.md.

    References
    ----------
    .. [1] R. Malladi, J. A. Sethian, B. C. Vemuri, "Shape modeling with front
       propagation: a level set approach", IEEE Trans. Pattern Anal. Mach. Intell. 17
       (1995) 158-175. doi:10.1109/34.368173
    .. [2] M. Falcone, G. Paolucci, S. Tozza, "A high-order scheme for image
       segmentation via a modified level-set method", arXiv:1812.03026 (2018).
    """

    name = "segment"
    summary = "Level-set segmentation v_t + c|grad v| = 0 with velocity c1, c2 or extended c~"
    references = (
        "R. Malladi, J. A. Sethian, B. C. Vemuri, Shape modeling with front propagation: a "
        "level set approach, IEEE TPAMI 17 (1995) 158-175. doi:10.1109/34.368173",
        "M. Falcone, G. Paolucci, S. Tozza, A high-order scheme for image segmentation via "
        "a modified level-set method, arXiv:1812.03026 (2018)",
    )
    needs = ("images",)
    uses = ("grid", "gt_mask")
    provides = ("segmentation", "levelset")

    class Params(Params):
        image_index: int = Field(0, ge=0, description="Which image of 'images' to segment.")
        velocity: Literal["c1", "c2", "chan_vese"] = Field(
            "c1", description="c1 = 1/(1 + |grad(G*I)|^mu), c2 = 1 - (|grad(G*I)| - M2)/"
                              "(M1 - M2), or the Chan-Vese region speed (sparse field).")
        mu: float = Field(2.0, ge=1, le=100, description="Exponent mu of c1 (>= 1).")
        M1: float | None = Field(None, description="M1 of c2; default max |grad(G*I)|.")
        M2: float | None = Field(None, description="M2 of c2; default min |grad(G*I)|.")
        extended: bool = Field(False, description="Use the extended velocity c~(x) = c(x - "
                                                  "v grad v/|grad v|) (closest point on the "
                                                  "zero level).")
        interpolation: Literal["nearest", "linear"] = Field(
            "nearest", description="How c~ reads c at the closest point: nearest node "
                                   "(a closed barrier on sharp edges) or bilinear.")
        sigma: float = Field(1.0, ge=0, le=50, description="Gaussian pre-smoothing of the "
                                                           "image, standard deviation in "
                                                           "pixels (0: none).")
        direction: Literal["expand", "shrink"] = Field(
            "expand", description="The front moves outward (expand) or inward (shrink).")
        edge_scale: float = Field(1.0, gt=0, le=1e12,
                                  description="c1 reads |grad(G*I)| / edge_scale: the "
                                              "gradient per unit length that counts as an "
                                              "edge (pixel grids: about 0.01 to 0.05).")
        front: list[Shape] | None = Field(
            None, description="Initial front, the union of shapes in physical units: "
                              "{type: circle, center, radius}, {type: rectangle, center, "
                              "half_size, angle}, {type: rhombus, center, half_diagonals}. "
                              "Default: by direction (see the step's doc).")
        front_mask: str | None = Field(None, description="Initial front as a mask file "
                                                         "(.npy or image, nonzero inside) "
                                                         "instead of 'front'.")
        stopping: Literal["E_inf", "E_1"] = Field(
            "E_inf", description="Stopping rule on the band of radius max(dx, dy) around "
                                 "the front, per unit time: max (E_inf) or dx dy sum (E_1) "
                                 "of |v^(n+1) - v^n| / dt.")
        tol: float = Field(0.1, gt=0, description="Tolerance of the stopping rule, per unit "
                                                  "time (E_inf: the front's speed, in units "
                                                  "of c, below which it counts as stopped).")
        max_iterations: int = Field(2000, ge=1, le=10_000_000,
                                    description="Iteration cap (then converged: false).")
        cfl: float = Field(0.5, gt=0, description="CFL number dt (a_x/dx + a_y/dy), at most "
                                                  "the scheme's stable bound.")
        scheme: PluginSpec = plugin_field("scheme", "llf", base=HJScheme,
                                          description="HJ scheme making each time step "
                                                      "(other than llf: on the full grid).")
        boundary: Literal["neumann", "extrapolate"] = Field(
            "neumann", description="Ghost cells at the image border: mirrored (neumann) or "
                                   "linearly extrapolated.")
        narrow_band: bool = Field(False, description="Advance only the tiles near the front, "
                                                      "v frozen elsewhere (3x faster per "
                                                      "iteration at 1024^2 with c, 5x with "
                                                      "c~; the segmentation can differ by a "
                                                      "few nodes, see the docs).")
        tile: int = Field(32, ge=4, le=4096, description="Tile side of the narrow band, in "
                                                         "nodes.")
        sparse_field: bool | None = Field(
            None, description="Advance only the nodes next to the front and rebuild "
                              "distance layers around them each step (Whitaker's sparse "
                              "field: work ~ front length). Default (unset): the sparse "
                              "field, unless scheme is not llf, boundary not neumann, "
                              "narrow_band or reinitialize is set (then the full grid); "
                              "false: the full grid.")
        curvature: float = Field(0.0, ge=0, le=1e6, description="Weight of the curvature "
                                                                "term (sparse field only).")
        reinitialize: int = Field(0, ge=0, le=10_000_000,
                                  description="Full grid: replace v by the signed distance "
                                              "to its front every N iterations (0: never).")
        layers: int | None = Field(None, ge=1, le=16,
                                   description="Distance layers on either side of the "
                                               "front (sparse field); default 1, 2 with "
                                               "curvature.")
        log_every: int = Field(10, ge=0, description="Log /levelset/front every k "
                                                     "iterations (0: only start and end).")
        phi_every: int = Field(100, ge=0, description="Log /levelset/phi, a full image, "
                                                      "every k iterations (0: only start and "
                                                      "end): it bounds the recording's size.")
        png: bool = Field(True, description="Write segmentation.png (255 inside) into the "
                                            "run folder.")

    def input_paths(self) -> tuple[str, ...]:
        return () if self.params.front_mask is None else (self.params.front_mask,)

    def validate(self):
        p = self.params
        if p.front is not None and p.front_mask is not None:
            raise InputError("give the initial front either as 'front' shapes or as a "
                             "'front_mask' file, not both", hint="remove one of them")
        if p.front is not None and not p.front:
            raise InputError("the initial front 'front' is an empty list",
                             hint="give at least one shape, or leave 'front' out")
        if p.velocity == "c1" and (p.M1 is not None or p.M2 is not None):
            raise InputError("M1 and M2 are parameters of velocity c2, not c1",
                             hint="set velocity: c2, or remove M1 and M2")

    def sparse_field(self, scheme_name: str) -> bool:
        """Whether the run is on the sparse field: ``sparse_field`` when set, else yes
        unless something only the full grid does is asked for.

        The default because it is the more exact of the two where they differ (the
        full grid's v stops being a distance away from the front; docs/segmentation.md,
        "Sparse field") and its work follows the front, not the image.
        """
        p = self.params
        if p.sparse_field is not None:
            return p.sparse_field
        return (scheme_name == "llf" and p.boundary == "neumann" and not p.narrow_band
                and not p.reinitialize)

    def arguments(self, shape, scheme_name: str = "llf") -> dict:
        """The keyword arguments of :func:`hjvision.segment` from the params."""
        p = self.params
        front = p.front
        if p.front_mask is not None:
            front = load_mask_file(p.front_mask, shape)
        keep = ("velocity", "mu", "M1", "M2", "sigma", "direction", "edge_scale", "extended",
                "interpolation", "cfl", "boundary", "stopping", "tol", "max_iterations",
                "narrow_band", "tile", "curvature", "layers", "reinitialize")
        return {"front": front, "sparse_field": self.sparse_field(scheme_name),
                **{k: getattr(p, k) for k in keep}}

    def run(self, ctx):
        images = np.asarray(ctx.get("images"))
        p = self.params
        if images.ndim < 3 or p.image_index >= images.shape[0]:
            raise InputError(f"image_index {p.image_index} is not an image of 'images' "
                             f"(shape {images.shape})",
                             hint="images are (k, H, W) or (k, H, W, 3)")
        image = images[p.image_index]
        grid = ctx.get("grid") if ctx.has("grid") else default_grid(image.shape[:2])
        # Only a ground truth scores the result: a domain mask (all true when a loader
        # had none) would give a Dice that means nothing.
        truth = np.asarray(ctx.get("gt_mask"), dtype=bool) if ctx.has("gt_mask") else None
        scheme = ctx.registry.create("scheme", p.scheme, base=HJScheme)
        recording = ctx.rec.enabled  # the contour costs time: only when it is kept
        with ctx.progress(p.max_iterations, "segment") as bar:
            def callback(n, v, errors):
                if n:
                    bar.advance()
                if recording:
                    _log_levelset(ctx.rec, n, v, front=n == 0 or _every(n, p.log_every),
                                  phi=n == 0 or _every(n, p.phi_every))

            result = segment(image, grid=grid, scheme=scheme, truth=truth,
                             callback=callback, **self.arguments(grid.shape, scheme.name))
        if not result.converged:
            ctx.warn(result.message())
        if recording:
            n = result.iterations
            _log_levelset(ctx.rec, n, result.levelset, front=not _every(n, p.log_every),
                          phi=not _every(n, p.phi_every))  # the end, unless just logged
            _log_errors(ctx.rec, result.e_inf, result.e_1)
        ctx.rec.reset_time()  # the summary metrics below belong to no iteration
        for name, value in result.metrics.items():
            ctx.metric(name, value)  # segment.<name>
        if p.png and ctx.output is not None:
            import cv2

            from hjvision.io import atomic_write

            ok, data = cv2.imencode(".png", result.segmentation.astype(np.uint8) * 255)
            if ok:
                atomic_write(ctx.output / "segmentation.png", data.tobytes())
        return {"segmentation": result.segmentation, "levelset": result.levelset}

    def record(self, ctx, outputs):
        import rerun as rr

        ctx.rec.log("/estimate/segmentation", rr.AnnotationContext(CLASSES), static=True)
        ctx.rec.log("/estimate/segmentation",
                    rr.SegmentationImage(outputs["segmentation"].astype(np.uint8)))

    def views(self):
        import rerun.blueprint as rrb

        return [rrb.Spatial2DView(name="level set", origin="/levelset"),
                rrb.Spatial2DView(name="segmentation", origin="/estimate/segmentation")]


def _every(n: int, k: int) -> bool:
    return bool(k) and n % k == 0


def _log_levelset(rec, n: int, v: np.ndarray, *, front: bool, phi: bool) -> None:
    import rerun as rr

    if not (front or phi):
        return
    rec.set_time("iteration", sequence=int(n))
    if phi:
        rec.log("/levelset/phi", rr.Image(v.astype(np.float32)))
    if front:
        rec.log("/levelset/front", rr.LineStrips2D(zero_contour(v).astype(np.float32),
                                                   colors=[[255, 64, 32]]))


def _log_errors(rec, e_inf: np.ndarray, e_1: np.ndarray) -> None:
    import rerun as rr

    its = np.arange(1, len(e_inf) + 1)
    for name, values in (("E_inf", e_inf), ("E_1", e_1)):
        rec.send_columns(f"/metrics/segment.{name}",
                         indexes=[rr.TimeColumn("iteration", sequence=its)],
                         columns=rr.Scalars.columns(scalars=values))
