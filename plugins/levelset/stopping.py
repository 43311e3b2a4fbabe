"""The stopping rule of level-set segmentation: the band theta_delta, E_inf and E_1.

The run stops when the nodes within delta = max(dx, dy) of the front stop moving:
E_inf = max |v^(n+1) - v^n| or E_1 = dx dy sum |v^(n+1) - v^n| over that band below a
tolerance.

References
----------
.. [1] M. Falcone, G. Paolucci, S. Tozza, "A high-order scheme for image segmentation
   via a modified level-set method", arXiv:1812.03026 (2018).
"""

from __future__ import annotations

import numpy as np

from hjvision.grid import Grid
from hjvision.kernels import kernel_jit, prange
from hjvision.plugins.levelset._stencil import central


@kernel_jit(inline="always")
def _band_node(v_old, v_new, i, j, dx, dy, delta):
    """(in the band of v_old, |v_new - v_old| there or 0, v_new) at any node (i, j)."""
    n, m = v_old.shape
    u = v_old[i, j]
    vx, vy = central(v_old, i, j, dx, dy)
    pos = u > 0.0
    cross = ((j > 0 and (v_old[i, j - 1] > 0.0) != pos)
             or (j < m - 1 and (v_old[i, j + 1] > 0.0) != pos)
             or (i > 0 and (v_old[i - 1, j] > 0.0) != pos)
             or (i < n - 1 and (v_old[i + 1, j] > 0.0) != pos))
    inb = cross or abs(u) <= delta * np.sqrt(vx * vx + vy * vy)
    w = v_new[i, j]
    return inb, abs(w - u) if inb else 0.0, w


def _band_rows(v_old, v_new, dx, dy, delta, band, row_max, row_sum, row_inside,
               row_finite):
    """Per row: band of v_old, max and sum of |v_new - v_old| on it, stats of v_new.

    Inner rows run a branch-free loop over the inner columns (the same arithmetic as
    :func:`_band_node`, which takes the border nodes and their one-sided differences),
    then sum in column order, so E_1 is the same running sum as node by node. Threads
    do not pay here (measured slower on two cores), hence one serial kernel.
    """
    n, m = v_old.shape
    for i_ in prange(n):
        i = np.int64(i_)  # prange indices are unsigned: mixing them with int64 gives floats
        e_max = 0.0
        e_sum = 0.0
        inside = 0
        finite = True
        edge_row = i == 0 or i == n - 1 or m < 3
        for j in range(m if edge_row else 1):
            inb, d, w = _band_node(v_old, v_new, i, j, dx, dy, delta)
            band[i, j] = inb
            finite = finite and np.isfinite(w)
            inside += w > 0.0
            e_sum += d
            if d > e_max:
                e_max = d
        if not edge_row:
            up = v_old[i - 1]
            row = v_old[i]
            down = v_old[i + 1]
            new = v_new[i]
            out = band[i]
            gap = np.empty(m)
            for j in range(1, m - 1):  # vectorizes: no branch, no running float sum
                u = row[j]
                vx = (row[j + 1] - row[j - 1]) / (2.0 * dx)
                vy = -(down[j] - up[j]) / (2.0 * dy)
                pos = u > 0.0
                cross = (((row[j - 1] > 0.0) != pos) | ((row[j + 1] > 0.0) != pos)
                         | ((up[j] > 0.0) != pos) | ((down[j] > 0.0) != pos))
                inb = cross | (abs(u) <= delta * np.sqrt(vx * vx + vy * vy))
                out[j] = inb
                w = new[j]
                finite = finite & np.isfinite(w)
                inside += w > 0.0
                gap[j] = abs(w - u) if inb else 0.0
            for j in range(1, m - 1):  # in column order: E_1 as a plain running sum
                d = gap[j]
                e_sum += d  # + 0.0 off the band leaves the sum as it is
                if d > e_max:
                    e_max = d
            inb, d, w = _band_node(v_old, v_new, i, m - 1, dx, dy, delta)
            out[m - 1] = inb
            finite = finite and np.isfinite(w)
            inside += w > 0.0
            e_sum += d
            if d > e_max:
                e_max = d
        row_max[i] = e_max
        row_sum[i] = e_sum
        row_inside[i] = inside
        row_finite[i] = finite


_band = kernel_jit(error_model="numpy")(_band_rows)


def _band_pass(v_old, v_new, grid: Grid, band):
    """(E_inf, E_1, nodes with v_new > 0, v_new finite), the band written into ``band``."""
    n = v_old.shape[0]
    row_max, row_sum = np.empty(n), np.empty(n)
    row_inside, row_finite = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.bool_)
    _band(np.ascontiguousarray(v_old, dtype=np.float64),
           np.ascontiguousarray(v_new, dtype=np.float64), grid.dx, grid.dy,
           max(grid.dx, grid.dy), band, row_max, row_sum, row_inside, row_finite)
    return (float(row_max.max()), float(row_sum.sum() * grid.dx * grid.dy),
            int(row_inside.sum()), bool(row_finite.all()))


def front_band(v: np.ndarray, grid: Grid) -> np.ndarray:
    """theta_delta: nodes within delta = max(dx, dy) of the zero level of v.

    The distance of a node to the front is estimated by |v| / |grad v| (exact for a
    signed distance, first order otherwise), which keeps the band one cell wide when v
    steepens at an edge. Nodes with a 4-neighbour of the other sign are always in, so
    the band is empty only when the front has left the image.
    """
    band = np.empty(np.shape(v), dtype=np.bool_)
    _band_pass(v, v, grid, band)
    return band


def band_step(v_new: np.ndarray, v_old: np.ndarray, grid: Grid):
    """(E_inf, E_1, nodes with v_new > 0, v_new finite) of one step, in one pass.

    E_inf = max |v_new - v_old| and E_1 = dx dy sum |v_new - v_old| over the band
    theta_delta of v_old (:func:`front_band`).
    """
    return _band_pass(v_old, v_new, grid, np.empty(np.shape(v_old), dtype=np.bool_))


def band_errors(v_new: np.ndarray, v_old: np.ndarray, grid: Grid) -> tuple[float, float]:
    """(E_inf, E_1) of v_new - v_old on the band theta_delta of v_old."""
    e_inf, e_1, _, _ = band_step(v_new, v_old, grid)
    return e_inf, e_1
