"""Reinitialisation: v replaced by the signed distance to its zero level (fast sweeping).

The nodes next to the front (a 4-neighbour of the other sign) get their distance from
the crossings of the front with the grid lines through them, found by linear
interpolation of v toward the neighbours of the other sign: h_x along the row, h_y
along the column (the nearer side where both cross), and the distance
h_x h_y / sqrt(h_x^2 + h_y^2) to the line through both crossings, or the one crossing's
distance. Exact for a plane, never more than a cell, and it never divides by a
gradient: the estimate |v| / |grad v| with central differences (used before) has no
bound where the differences cancel on both sides of a thin ridge of v, and a run
reinitialised at every iteration blew up there (examples/segment_shapes.yaml on the
full grid, iteration 23); with the crossings it converges. On a smooth front the
estimate is a little less accurate next to the front (0.21 dx against 0.15 dx on a
distorted circle). Every other node gets
the first-order solution of |grad d| = 1 from them by Gauss-Seidel sweeps in the four
diagonal orders [1]_, with the sign of v. The zero level, hence the segmentation, is
unchanged.

References
----------
.. [1] H. Zhao, "A fast sweeping method for eikonal equations", Math. Comp. 74 (2005)
   603-627. doi:10.1090/S0025-5718-04-01678-3
"""

from __future__ import annotations

import numpy as np

from hjvision.grid import Grid
from hjvision.kernels import kernel_jit


@kernel_jit
def _sweeps(v, d, fixed, dx, dy, rounds):
    n, m = v.shape
    ux = 1.0 / (dx * dx)
    uy = 1.0 / (dy * dy)
    for _ in range(rounds):
        changed = False
        for order in range(4):
            for ii in range(n):
                i = ii if order < 2 else n - 1 - ii
                for jj in range(m):
                    j = jj if order % 2 == 0 else m - 1 - jj
                    if fixed[i, j]:
                        continue
                    a = min(d[i, j - 1] if j > 0 else np.inf,
                            d[i, j + 1] if j < m - 1 else np.inf)
                    b = min(d[i - 1, j] if i > 0 else np.inf,
                            d[i + 1, j] if i < n - 1 else np.inf)
                    if a == np.inf and b == np.inf:
                        continue
                    u = min(a + dx, b + dy)
                    if a < np.inf and b < np.inf:
                        lin = a * ux + b * uy
                        s = ux + uy
                        disc = lin * lin - s * (a * a * ux + b * b * uy - 1.0)
                        if disc >= 0.0:
                            planar = (lin + np.sqrt(disc)) / s
                            if planar >= max(a, b):
                                u = planar
                    if u < d[i, j]:
                        d[i, j] = u
                        changed = True
        if not changed:
            break


def redistance(v: np.ndarray, grid: Grid, *, rounds: int = 4) -> np.ndarray:
    """The signed distance (positive where v > 0) to the zero level of ``v``.

    Examples
    --------
    >>> import numpy as np
    >>> from hjvision.grid import Grid
    >>> grid = Grid.from_bounds((41, 41), x=(-1, 1), y=(-1, 1))
    >>> X, Y = grid.mesh()
    >>> d = redistance(5.0 * (0.5 - X), grid)  # a steep plane: its distance is 0.5 - x
    >>> bool(np.allclose(d, 0.5 - X, atol=1e-12))
    True
    """
    v = np.asarray(v, dtype=np.float64)
    pos = v > 0
    cross = np.zeros(v.shape, dtype=bool)
    for a, b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                 ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
        flip = pos[a] != pos[b]
        cross[a] |= flip
        cross[b] |= flip
    d = np.full(v.shape, np.inf)
    if cross.any():
        d[cross] = _front_distance(v, pos, grid)[cross]
        _sweeps(v, d, cross, grid.dx, grid.dy, int(rounds))
    else:  # no front: keep the sign, no distance to measure
        d[...] = max(grid.dx, grid.dy) * max(grid.shape)
    return np.where(pos, d, -d)


def _front_distance(v: np.ndarray, pos: np.ndarray, grid: Grid) -> np.ndarray:
    """Distance to the front of each node with a 4-neighbour of the other sign, from the
    crossings of the grid lines through it (module doc); inf at the other nodes."""
    along = []
    for axis, h in ((1, grid.dx), (0, grid.dy)):
        nearest = np.full(v.shape, np.inf)
        for shift in (1, -1):
            other = np.roll(v, shift, axis=axis)
            flip = np.roll(pos, shift, axis=axis) != pos
            edge = [slice(None)] * 2
            edge[axis] = 0 if shift == 1 else -1
            flip[tuple(edge)] = False  # np.roll wraps around: no neighbour there
            with np.errstate(divide="ignore", invalid="ignore"):
                theta = np.clip(v / (v - other), 0.0, 1.0)
            nearest = np.where(flip, np.minimum(nearest, theta * h), nearest)
        along.append(nearest)
    hx, hy = along
    both = np.isfinite(hx) & np.isfinite(hy)
    with np.errstate(divide="ignore", invalid="ignore"):
        corner = hx * hy / np.hypot(hx, hy)
    corner = np.where(np.minimum(hx, hy) == 0.0, 0.0, corner)
    return np.where(both, corner, np.minimum(hx, hy))
