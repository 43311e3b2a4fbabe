"""Dimension-by-dimension WENO smoothness indicator (three 3-point sub-stencils per axis)."""

from __future__ import annotations

import numpy as np

from hjvision.hj import specialize, use_parallel
from hjvision.kernels import prange
from hjvision.plugins.indicators.base import REFERENCES, WenoIndicator, indicator_params


def _weights(w, s, dx, dy, eps_x, eps_y, ax, ay):
    """Unnormalized WENO weights 1 / (eps + beta)^2 of the 3-point sub-stencil centred
    at every node of w but the outer ring, along x (ax) and along y (ay); beta is the
    squared jump of the slope across the sub-stencil."""
    n, m = ax.shape
    idx = 1.0 / dx
    idy = 1.0 / dy
    for a in prange(n):
        up = w[a]
        row = w[a + 1]
        down = w[a + 2]
        oxa = ax[a]
        oya = ay[a]
        for b in range(m):
            c = b + 1  # literal offsets: w has two ghost cells, the weights one
            u = row[c]
            jx = (row[c + 1] - 2.0 * u + row[c - 1]) * idx
            jy = (up[c] - 2.0 * u + down[c]) * idy
            ex = eps_x + jx * jx
            ey = eps_y + jy * jy
            oxa[b] = 1.0 / (ex * ex)
            oya[b] = 1.0 / (ey * ey)


def _measure(ax, ay, out):
    """min over the axes of 3 min / sum of the three weights along each axis."""
    n, m = out.shape
    for i in prange(n):
        xr = ax[i + 1]
        yu = ay[i]
        yr = ay[i + 1]
        yd = ay[i + 2]
        o = out[i]
        for j in range(m):
            a0 = xr[j]
            a1 = xr[j + 1]
            a2 = xr[j + 2]
            mx = 3.0 * min(a0, min(a1, a2)) / (a0 + a1 + a2)
            b0 = yu[j + 1]
            b1 = yr[j + 1]
            b2 = yd[j + 1]
            my = 3.0 * min(b0, min(b1, b2)) / (b0 + b1 + b2)
            o[j] = min(mx, my)


class Weno1D(WenoIndicator):
    """Smoothness by WENO weights along each axis separately (dimensional splitting).

    Along x at node j, the sub-stencils {j-2, j-1, j}, {j-1, j, j+1}, {j, j+1, j+2}
    (those whose centre lies in I_j = [x_(j-1), x_(j+1)]) get the smoothness measures
    beta_k = (jump of the slope across the sub-stencil)^2 and the WENO weights
    alpha_k = d_k / (eps + beta_k)^2 with eps = kappa dx. The measure is
    min_k omega_k / d_k (1 when all beta_k agree, -> 0 when a kink sits in I_j: its
    sub-stencils have beta = O(1) while the others have beta = O(dx^2); eps = O(dx)
    sits in between, so smooth data, inflection points included, are never flagged
    on fine grids). Same along y;
    the node is smooth (phi = 1) when the smaller of the two measures is >= threshold
    (default 0.2). Independent of the linear weights d_k.
    """

    name = "weno_1d"
    summary = "Dimension-by-dimension WENO smoothness indicator (phi = 1 smooth, 0 kink)"
    references = REFERENCES
    Params = indicator_params(0.2)

    def measure(self, v, grid, bc=None):
        w = self._padded(v, grid, bc)
        k = self.params.kappa
        eps_x = k * grid.dx
        eps_y = k * grid.dy
        shape = (grid.shape[0] + 2, grid.shape[1] + 2)
        ax = np.empty(shape)
        ay = np.empty(shape)
        parallel = use_parallel(ax.size)
        specialize(_weights, parallel=parallel)(w, self.ghost, grid.dx, grid.dy, eps_x, eps_y,
                                                ax, ay)
        out = np.empty(grid.shape)
        specialize(_measure, parallel=parallel)(ax, ay, out)
        return out
