"""One-sided differences of grid functions and their ranges (what dissipation bounds read).

Conventions: node [i, j] sits at x = x0 + j dx, y = y0 - i dy (rows down, y up), so the
forward difference in y is D_y^+ v[i, j] = (v[i-1, j] - v[i, j]) / dy.
"""

from __future__ import annotations

import numpy as np

from hjvision.grid import Grid
from hjvision.hj.boundary import BoundaryCondition
from hjvision.kernels import prange, specialize, use_parallel


def one_sided_differences(v: np.ndarray, grid: Grid, bc: BoundaryCondition | str | None = None,
                          t: float = 0.0):
    """First-order one-sided differences (p-, p+, q-, q+) of v, y up.

    p- = (v[i, j] - v[i, j-1]) / dx, p+ = (v[i, j+1] - v[i, j]) / dx,
    q- = (v[i, j] - v[i+1, j]) / dy, q+ = (v[i-1, j] - v[i, j]) / dy,
    using ghost cells from ``bc`` at the edges.
    """
    if bc is None:
        bc = "periodic" if grid.periodic else "extrapolate"
    bc = BoundaryCondition.parse(bc)
    w = bc.pad(v, 1, grid, t)
    c = w[1:-1, 1:-1]
    pm = (c - w[1:-1, :-2]) / grid.dx
    pp = (w[1:-1, 2:] - c) / grid.dx
    qm = (c - w[2:, 1:-1]) / grid.dy
    qp = (w[:-2, 1:-1] - c) / grid.dy
    return pm, pp, qm, qp


def gradient_range(v: np.ndarray, grid: Grid, bc=None, t: float = 0.0):
    """((p_lo, p_hi), (q_lo, q_hi)): the range of the one-sided differences of v."""
    if bc is None:
        bc = "periodic" if grid.periodic else "extrapolate"
    w = BoundaryCondition.parse(bc).pad(v, 1, grid, t)
    plo, phi, qlo, qhi = difference_ranges(w, 1, grid.dx, grid.dy)
    return (float(plo), float(phi)), (float(qlo), float(qhi))


def difference_ranges(w: np.ndarray, s: int, dx: float, dy: float):
    """(p_lo, p_hi, q_lo, q_hi) of the first-order one-sided differences of padded w.

    ``s`` is the ghost width of ``w``; one pass, no temporary arrays.
    """
    kernel = specialize(_difference_ranges, parallel=use_parallel(w.size), fastmath=True)
    if s > 1:  # the loop reads one ghost cell: trim the others
        w = w[s - 1:w.shape[0] - s + 1, s - 1:w.shape[1] - s + 1]
    return kernel(w, dx, dy)


def _difference_ranges(w, dx, dy):
    """Template of :func:`difference_ranges` on one ghost cell, y up."""
    n = w.shape[0] - 2
    m = w.shape[1] - 2
    lo_p = np.empty(n)
    hi_p = np.empty(n)
    lo_q = np.empty(n)
    hi_q = np.empty(n)
    idx = 1.0 / dx
    idy = 1.0 / dy
    for i in prange(n):
        row = w[i + 1]
        down = w[i + 2]
        plo = np.inf
        phi = -np.inf
        qlo = np.inf
        qhi = -np.inf
        for j in range(m):
            b = j + 1
            u = row[b]
            pm = (u - row[b - 1]) * idx
            qm = (u - down[b]) * idy
            plo = min(plo, pm)
            phi = max(phi, pm)
            qlo = min(qlo, qm)
            qhi = max(qhi, qm)
        # the last forward differences of the row and column closing the range
        pp = (row[m + 1] - row[m]) * idx
        plo = min(plo, pp)
        phi = max(phi, pp)
        lo_p[i] = plo
        hi_p[i] = phi
        lo_q[i] = qlo
        hi_q[i] = qhi
    qlo = lo_q.min()
    qhi = hi_q.max()
    for j in range(m):
        b = j + 1
        qp = (w[0, b] - w[1, b]) * idy
        qlo = min(qlo, qp)
        qhi = max(qhi, qp)
    return lo_p.min(), hi_p.max(), qlo, qhi
