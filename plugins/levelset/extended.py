"""The extended velocity c~(x) = c(x - v grad v / |grad v|), on the grid or on tiles.

References
----------
.. [1] M. Falcone, G. Paolucci, S. Tozza, "A high-order scheme for image segmentation
   via a modified level-set method", arXiv:1812.03026 (2018).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.kernels import prange, serial_and_threaded, use_parallel
from hjvision.plugins.levelset._stencil import central, central_at, closest_speed

if TYPE_CHECKING:
    from hjvision.plugins.levelset.narrow_band import TileBand


def _extended_rows(c, v, dx, dy, linear, out):
    n, m = v.shape
    for i in prange(n):
        for j in range(m):
            vx, vy = central(v, i, j, dx, dy)
            out[i, j] = closest_speed(c, i, j, v[i, j], vx, vy, dx, dy, linear)



_extended, _extended_threads = serial_and_threaded(_extended_rows)


def extended_velocity(c: np.ndarray, v: np.ndarray, grid: Grid,
                      interpolation: str = "nearest") -> np.ndarray:
    """c~(x) = c(x - v grad v / |grad v|): c at the closest point on the zero level.

    For a signed distance v the closest point of the front is x - v grad v/|grad v|
    (grad v by central differences). Every level set then moves with the speed of the
    zero level, which keeps v close to a distance function instead of piling level sets
    up at the edges.

    c is read at that point from the nearest node (``nearest``) or by bilinear
    interpolation (``linear``), clamped at the image border. On a sharp edge c is small
    on a strip two nodes wide only; where the edge runs diagonally the strip nodes touch
    at corners, and bilinear interpolation between them and their neighbours reaches
    c = 1/4 in every cell: the front creeps through the strip (on the 402-node rhombus
    it leaked out). The nearest-node cells of the strip form a closed barrier.
    """
    if interpolation not in ("nearest", "linear"):
        raise InputError(f"unknown interpolation {interpolation!r}",
                         hint="use 'nearest' or 'linear'")
    out = np.empty(v.shape)
    kernel = _extended_threads if use_parallel(v.size) else _extended
    kernel(np.ascontiguousarray(c, dtype=np.float64),
              np.ascontiguousarray(v, dtype=np.float64), grid.dx, grid.dy,
              interpolation == "linear", out)
    return out


def _extended_tiles_rows(c, p, r0, c0, hr, w, ring, dx, dy, linear, out):
    n, m = c.shape
    rows, hc = p.shape
    for k in prange(r0.size):
        for a in range(hr):
            pa = k * hr + a
            gi = r0[k] - w + a
            for b in range(hc):
                gj = c0[k] - w + b
                if gi < 0 or gi >= n or gj < 0 or gj >= m or (
                        a < ring or a >= hr - ring or b < ring or b >= hc - ring):
                    # ghost or outer margin node: any finite speed (never read)
                    out[pa, b] = c[min(max(gi, 0), n - 1), min(max(gj, 0), m - 1)]
                    continue
                vx, vy = central_at(p, pa, b, gi, gj, n, m, dx, dy)
                out[pa, b] = closest_speed(c, gi, gj, p[pa, b], vx, vy, dx, dy, linear)



_extended_tiles, _extended_tiles_threads = serial_and_threaded(_extended_tiles_rows)


def extended_velocity_tiles(c: np.ndarray, packed: np.ndarray, band: TileBand,
                            interpolation: str = "nearest", ring: int = 1) -> np.ndarray:
    """:func:`extended_velocity` on the packed tiles of ``band``, c read on the full grid.

    Equal to the full-grid c~ at every node whose central differences lie inside its
    packed tile; the outer ``ring`` nodes of the margin and the ghost nodes get a finite
    stand-in (c at the node). With S stages of dependency radius r each, the margin is
    S r and a stage's speed matters within (S - 1) r of the tile interior only, so a
    ring of r nodes, the margin over the stages, is never read: it saves c~ on
    (38^2 - 32^2) / 38^2 = 29 % of the nodes with one-stage llf and tiles of 32.
    """
    out = np.empty(packed.shape)
    kernel = _extended_tiles_threads if use_parallel(packed.size) else _extended_tiles
    kernel(np.ascontiguousarray(c, dtype=np.float64), packed, band.r0, band.c0,
           band.tr + 2 * band.w, band.w, max(int(ring), 1), band.grid.dx, band.grid.dy,
           interpolation == "linear", out)
    return out
