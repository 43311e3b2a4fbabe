"""Signed distance functions: from a pixel mask, and a front's v0 from shapes or a mask."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import ConfigDict, TypeAdapter

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.lazy import lazy_module
from hjvision.plugins.levelset.shapes import Shape, default_front, union_signed_distance

ndimage = lazy_module("scipy.ndimage")


def signed_distance_from_mask(inside: np.ndarray, grid: Grid) -> np.ndarray:
    """Signed distance (positive inside) to the boundary of a pixel mask.

    The boundary is taken halfway between a node inside and its outside neighbour, so
    the value at a node is its Euclidean distance to the nearest node of the other set
    (scipy's exact EDT, with the grid's spacing) minus half a cell. Against a smooth
    boundary sampled on the nodes the error is at most of order max(dx, dy).
    """
    inside = np.asarray(inside, dtype=bool)
    if not inside.any() or inside.all():
        raise InputError("the initial front mask is " + ("empty" if not inside.any()
                                                          else "the whole image"),
                         hint="mark the inside of the initial front with nonzero pixels, "
                              "leaving some pixels outside")
    sampling = (grid.dy, grid.dx)
    half = 0.5 * min(grid.dx, grid.dy)
    d_in = ndimage.distance_transform_edt(inside, sampling=sampling)
    d_out = ndimage.distance_transform_edt(~inside, sampling=sampling)
    return np.where(inside, d_in - half, half - d_out)


def load_mask_file(path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    """A boolean mask (nonzero = inside) from a .npy file or an image file."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"initial front mask file {str(path)!r} does not exist",
                         hint="check the path (relative paths start at the current folder)")
    if not path.is_file():
        raise InputError(f"initial front mask {str(path)!r} is not a file",
                         hint="give a .npy array or a PNG/TIFF image file")
    if path.suffix.lower() == ".npy":
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InputError(f"initial front mask file {str(path)!r} cannot be read: {exc}",
                             hint="save a bool or numeric array with numpy.save (no pickled "
                                  "objects)") from None
        if not (np.issubdtype(data.dtype, np.number) or data.dtype == bool):
            raise InputError(f"initial front mask {str(path)!r} holds {data.dtype} values",
                             hint="save a bool or numeric array with numpy.save")
    else:
        import cv2

        data = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if data is None:
            raise InputError(f"initial front mask file {str(path)!r} cannot be read as an "
                             f"image", hint="give a .npy array or a PNG/TIFF image")
    if data.shape != tuple(shape):
        raise InputError(f"initial front mask {str(path)!r} has shape {data.shape}, the "
                         f"image has {tuple(shape)}",
                         hint="give a mask of the image's shape (rows, cols)")
    return np.asarray(data) != 0


_SHAPES = TypeAdapter(list[Shape], config=ConfigDict(defer_build=True))


def parse_shapes(front) -> list:
    """Shape models from a shape or a list of shapes (models or mappings with a 'type')."""
    if isinstance(front, dict) or not isinstance(front, (list, tuple)):
        front = [front]
    return _SHAPES.validate_python(list(front))


def initial_levelset(front, grid: Grid, direction: str = "expand") -> np.ndarray:
    """v0: the signed distance to the initial front, positive inside.

    ``front`` is a boolean mask of the grid's shape (True inside; v0 from the Euclidean
    distance transform, :func:`signed_distance_from_mask`), one shape or a list of
    shapes (their union, exact signed distances; see :mod:`.shapes`), or None for
    :func:`.shapes.default_front` of ``direction``. A front with no node inside, or
    covering the whole image, is refused.
    """
    if isinstance(front, np.ndarray):
        inside = np.asarray(front, dtype=bool)
        grid.check_array(inside, "the initial front mask")
        return signed_distance_from_mask(inside, grid)
    shapes = default_front(grid, direction) if front is None else parse_shapes(front)
    if not shapes:
        raise InputError("the initial front is an empty list of shapes",
                         hint="give at least one shape, or none for the default front")
    X, Y = grid.mesh()
    v0 = union_signed_distance(shapes, X, Y)
    if not (v0 > 0).any():
        raise InputError("the initial front is empty or outside the image: no node lies "
                         "inside it",
                         hint=f"the image spans x in [{grid.x[0]:.4g}, {grid.x[-1]:.4g}],"
                              f" y in [{grid.y[-1]:.4g}, {grid.y[0]:.4g}]; place the "
                              f"front there, larger than a cell "
                              f"({max(grid.dx, grid.dy):.3g})")
    if (v0 > 0).all():
        raise InputError("the initial front encloses the whole image: there is no front",
                         hint="make the front smaller than the image")
    return v0
