"""Steps ``scene.shapes`` (synthetic shapes with ground truth) and ``scene.skimage``."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.lazy import lazy_module
from hjvision.plugin import Params, Step
from hjvision.plugins.levelset import Shape, union_signed_distance

ndimage = lazy_module("scipy.ndimage")

Size = Annotated[int, Field(ge=8, le=16384)]

# The synthetic rhombus of Falcone, Paolucci and Tozza's segmentation tests: a square of
# side 1.5 turned by 45 degrees (area 2.25) in the middle of [-2, 2]^2; the ratios
# P-err_1 / P-err_rel (N_e dx dy) of their table are 2.23 to 2.26.
DEFAULT_SHAPES = [{"type": "rhombus", "center": (0.0, 0.0),
                   "half_diagonals": (0.75 * 2**0.5, 0.75 * 2**0.5)}]


def record_scene(ctx, outputs) -> None:
    import rerun as rr

    from hjvision.recording import SEGMENTATION_CLASSES

    for k, img in enumerate(outputs["images"]):
        ctx.rec.log(f"/input/images/{k}", rr.Image(img.astype(np.float32)))
    if "gt_mask" in outputs:
        ctx.rec.log("/ground_truth/mask", rr.AnnotationContext(SEGMENTATION_CLASSES),
                    static=True)
        ctx.rec.log("/ground_truth/mask",
                    rr.SegmentationImage(outputs["gt_mask"].astype(np.uint8)))


class SceneShapes(Step):
    """A binary image of a union of shapes, with its exact mask as ground truth.

    Nodes inside any shape (signed distance >= 0 at the node) get ``foreground``, the
    others ``background``; then an optional Gaussian blur (``blur`` pixels) and additive
    Gaussian noise (``noise`` standard deviation, deterministic from ``seed``), clipped
    to [0, 1]. The ground truth ``gt_mask`` is the node-sampled union, so that P-err
    counts pixels as in [1]_. Provides ``images`` (1, H, W), ``grid`` and ``gt_mask``.

    References
    ----------
    .. [1] M. Falcone, G. Paolucci, S. Tozza, "A high-order scheme for image
       segmentation via a modified level-set method", arXiv:1812.03026 (2018)
       (the synthetic rhombus, expanding; geometric shapes, shrinking).
    """

    name = "scene.shapes"
    summary = "Synthetic image of rhombi, squares, rectangles and discs with its mask"
    references = ("M. Falcone, G. Paolucci, S. Tozza, A high-order scheme for image "
                  "segmentation via a modified level-set method, arXiv:1812.03026 (2018)",)
    provides = ("images", "grid", "gt_mask")

    class Params(Params):
        shape: tuple[Size, Size] = Field((202, 202), description="Image size [rows, cols] "
                                                                 "in nodes (8 to 16384).")
        x: tuple[float, float] = Field((-2.0, 2.0), description="Domain [x_min, x_max].")
        y: tuple[float, float] = Field((-2.0, 2.0), description="Domain [y_min, y_max].")
        shapes: list[Shape] = Field(
            default_factory=lambda: list(DEFAULT_SHAPES), min_length=1, validate_default=True,
            description="Shapes whose union is the object: {type: rhombus, center, "
                        "half_diagonals}, {type: square|rectangle, center, half_size, "
                        "angle}, {type: disc, center, radius}; physical units.")
        foreground: float = Field(1.0, ge=0, le=1, description="Intensity inside.")
        background: float = Field(0.0, ge=0, le=1, description="Intensity outside.")
        blur: float = Field(0.0, ge=0, le=50, description="Gaussian blur of the image, "
                                                          "standard deviation in pixels.")
        noise: float = Field(0.0, ge=0, le=1, description="Standard deviation of additive "
                                                          "Gaussian noise.")
        seed: int | None = Field(None, ge=0, description="Seed of the noise; default: the "
                                                         "run's seed.")

    def validate(self):
        p = self.params
        if not (p.x[0] < p.x[1] and p.y[0] < p.y[1]):
            raise InputError(f"domain bounds must increase, got x={p.x}, y={p.y}",
                             hint="write x: [x_min, x_max], y: [y_min, y_max]")
        if p.foreground == p.background:
            raise InputError("foreground and background intensities are equal: the image "
                             "has no edge to find", hint="make them differ")

    def generate(self, seed: int = 0):
        """(images (1, H, W), grid, gt_mask) without a pipeline."""
        p = self.params
        grid = Grid.from_bounds(p.shape, x=p.x, y=p.y)
        X, Y = grid.mesh()
        gt = union_signed_distance(p.shapes, X, Y) >= 0
        if not gt.any():
            raise InputError("no node of the grid lies inside the shapes",
                             hint=f"place the shapes inside x={p.x}, y={p.y}")
        image = np.where(gt, p.foreground, p.background).astype(np.float64)
        if p.blur > 0:
            image = ndimage.gaussian_filter(image, p.blur, mode="nearest")
        if p.noise > 0:
            rng = np.random.default_rng(seed if p.seed is None else p.seed)
            image = np.clip(image + rng.normal(0.0, p.noise, image.shape), 0.0, 1.0)
        return image[None], grid, gt

    def run(self, ctx):
        images, grid, gt = self.generate(ctx.seed)
        return {"images": images, "grid": grid, "gt_mask": gt}

    def record(self, ctx, outputs):
        record_scene(ctx, outputs)

    def views(self):
        from hjvision.recording import scene_views

        return scene_views()


def reference_mask(name: str, raw: np.ndarray) -> np.ndarray | None:
    """A reference segmentation of a sample image, or None where there is none.

    ``horse`` is a binary silhouette (False on the horse): its complement is exact.
    ``coins`` gets the segmentation of scikit-image's gallery example "Comparing
    edge-based and region-based segmentation": watershed of the Sobel elevation map from
    markers (< 30 background, > 150 coin), holes filled. It is a reference, not a truth.
    """
    if name == "horse":
        return ~raw.astype(bool)
    if name == "coins":
        from skimage.filters import sobel
        from skimage.segmentation import watershed

        markers = np.zeros(raw.shape, dtype=np.int32)
        markers[raw < 30] = 1
        markers[raw > 150] = 2
        labels = watershed(sobel(raw), markers)
        return ndimage.binary_fill_holes(labels == 2)
    return None


class SceneSkimage(Step):
    """A grey-level image shipped with scikit-image (no download), in [0, 1].

    The image spans ``width`` physical units along its longer side (square pixels),
    which sets the scale of |grad I| in the segmentation velocities. With ``reference``
    a reference mask is provided as ``gt_mask`` for ``coins`` (the watershed
    segmentation of scikit-image's gallery) and ``horse`` (its exact silhouette); other
    images have none. scikit-image is a test extra: ``pip install 'hjvision[test]'``.
    Provides ``images`` (1, H, W), ``grid`` and, with a reference, ``gt_mask``.

    References
    ----------
    .. [1] S. van der Walt, J. L. Schönberger, J. Nunez-Iglesias, F. Boulogne, J. D.
       Warner, N. Yager, E. Gouillart, T. Yu, "scikit-image: image processing in
       Python", PeerJ 2 (2014) e453. doi:10.7717/peerj.453
    """

    name = "scene.skimage"
    summary = "A grey-level sample image shipped with scikit-image (coins, camera, ...)"
    references = ("S. van der Walt et al., scikit-image: image processing in Python, "
                  "PeerJ 2:e453, 2014",)
    provides = ("images", "grid")

    class Params(Params):
        image: Literal["coins", "camera", "horse", "moon", "page", "text",
                       "checkerboard"] = Field(
            "coins", description="Name of the skimage.data image (bundled, no download).")
        width: float = Field(4.0, gt=0, description="Physical length of the longer side.")
        reference: bool = Field(False, description="Also provide gt_mask, a reference "
                                                   "segmentation (coins, horse only).")

    def validate(self):
        if self.params.reference and self.params.image not in ("coins", "horse"):
            raise InputError(f"there is no reference segmentation of {self.params.image!r}",
                             hint="use reference only with image: coins or horse")

    def provided_artifacts(self):
        return ("images", "grid", "gt_mask") if self.params.reference else ("images", "grid")

    def load(self) -> tuple[np.ndarray, Grid, np.ndarray | None]:
        """(image (H, W) in [0, 1], grid, reference mask or None)."""
        try:
            from skimage import data
        except ImportError:
            raise InputError("scene.skimage needs scikit-image, which is not installed",
                             hint="pip install 'hjvision[test]' (or scikit-image)") from None
        raw = np.asarray(getattr(data, self.params.image)())
        reference = reference_mask(self.params.image, raw) if self.params.reference else None
        image = raw
        if image.ndim == 3:
            image = image[..., :3].mean(axis=-1)
        if image.dtype == bool:
            image = image.astype(np.float64)
        elif np.issubdtype(image.dtype, np.integer):
            image = image / float(np.iinfo(image.dtype).max)
        image = np.asarray(image, dtype=np.float64)
        rows, cols = image.shape
        h = self.params.width / (max(rows, cols) - 1)
        grid = Grid((rows, cols), dx=h, dy=h, x0=-h * (cols - 1) / 2, y0=h * (rows - 1) / 2)
        return image, grid, reference

    def run(self, ctx):
        image, grid, reference = self.load()
        out = {"images": image[None], "grid": grid}
        if reference is not None:
            out["gt_mask"] = reference
        return out

    def record(self, ctx, outputs):
        record_scene(ctx, outputs)

    def views(self):
        from hjvision.recording import scene_views

        return scene_views()
