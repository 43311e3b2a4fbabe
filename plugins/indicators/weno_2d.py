"""Genuinely 2D WENO smoothness indicator: the nine 3x3 sub-stencils of I_ij."""

from __future__ import annotations

import numpy as np

from hjvision.hj import kernel_jit, specialize, use_parallel
from hjvision.kernels import prange
from hjvision.plugins.indicators.base import REFERENCES, WenoIndicator, indicator_params


@kernel_jit
def weights_row(w, a, idx, idy, ixy, eps, out):
    """Row ``a`` of the weights 1 / (eps + beta)^2, from the padded ``w``; shared with
    the fused adaptive filtered step, which computes the indicator row by row."""
    up = w[a]
    row = w[a + 1]
    down = w[a + 2]
    for b in range(out.shape[0]):
        c = b + 1
        u = row[c]
        sx = (row[c + 1] - 2.0 * u + row[c - 1]) * idx
        sy = (up[c] - 2.0 * u + down[c]) * idy
        sxy = (up[c + 1] - up[c - 1] - down[c + 1] + down[c - 1]) * ixy
        e = eps + sx * sx + sy * sy + 2.0 * sxy * sxy
        out[b] = 1.0 / (e * e)


def _weights(w, dx, dy, eps, out):
    """Unnormalized WENO weight 1 / (eps + beta)^2 at every node of w but the outer ring.

    beta is the biquadratic interpolant's measure on the 3x3 stencil centred there: the
    squared slope jumps (Frobenius norm of h * Hessian).
    """
    n = out.shape[0]
    idx = 1.0 / dx
    idy = 1.0 / dy
    ixy = 0.25 / np.sqrt(dx * dy)
    for a in prange(n):
        weights_row(w, a, idx, idy, ixy, eps, out[a])


def _measure(alpha, out):
    """9 min / sum of the nine weights around each node: min_k omega_k / d_k."""
    n, m = out.shape
    for i in prange(n):
        r0 = alpha[i]
        r1 = alpha[i + 1]
        r2 = alpha[i + 2]
        o = out[i]
        for j in range(m):
            amin = min(min(min(r0[j], r0[j + 1]), min(r0[j + 2], r1[j])),
                       min(min(r1[j + 1], r1[j + 2]), min(r2[j], min(r2[j + 1], r2[j + 2]))))
            total = (r0[j] + r0[j + 1] + r0[j + 2] + r1[j] + r1[j + 1] + r1[j + 2]
                     + r2[j] + r2[j + 1] + r2[j + 2])
            o[j] = 9.0 * amin / total


class Weno2D(WenoIndicator):
    """Smoothness by WENO weights of genuinely 2D sub-stencils (after Falcone-Paolucci-Tozza).

    Every node of the cell I_ij = [x_(j-1), x_(j+1)] x [y_(i-1), y_(i+1)] centres a 3x3
    sub-stencil (nine in all, inside the 5x5 block around (i, j)). Each carries the
    biquadratic interpolant's smoothness measure
    beta = (dx v_xx)^2 + (dy v_yy)^2 + 2 (h v_xy)^2, h^2 = dx dy, the squared jumps of
    the gradient across it, including the cross derivative, so that kinks along any
    direction (diagonal ones as well) weigh the same. With the WENO weights
    alpha_k = d_k / (eps + beta_k)^2, eps = kappa h, h = max(dx, dy), the measure is
    min_k omega_k / d_k: 1 when the nine measures agree, -> 0 when some sub-stencils
    straddle a kink and others do not (every kink through I_ij leaves a sub-stencil on
    one side). phi = 1 where measure >= threshold (default 0.1: the minimum over nine
    sub-stencils sits lower than over three).
    """

    name = "weno_2d"
    summary = "Genuinely 2D WENO smoothness indicator on the 3x3 sub-stencils of I_ij"
    references = REFERENCES
    Params = indicator_params(0.1)

    def measure(self, v, grid, bc=None):
        w = self._padded(v, grid, bc)
        alpha = np.empty((grid.shape[0] + 2, grid.shape[1] + 2))
        parallel = use_parallel(alpha.size)
        eps = self.params.kappa * self._h(grid)
        specialize(_weights, parallel=parallel)(w, grid.dx, grid.dy, eps, alpha)
        out = np.empty(grid.shape)
        specialize(_measure, parallel=parallel)(alpha, out)
        return out
