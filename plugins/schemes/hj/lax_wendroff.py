"""Lax-Wendroff for v_t + H(x, y, grad v) = 0: second order, oscillates at kinks."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from hjvision.hj import HJScheme, output_array, specialize, use_parallel
from hjvision.kernels import prange
from hjvision.plugin import Params


def _lw_step(w, s, c, x0, y0, dx, dy, dt, out):
    """v^(n+1) = v - dt H + dt^2/2 v_tt with central differences.

    v_tt = H_p (H_x + H_p v_xx + H_q v_xy) + H_q (H_y + H_p v_xy + H_q v_yy), from
    differentiating v_t = -H(x, grad v) once more in time; H_x, H_y are differences of H
    between neighbouring nodes at a frozen gradient (zero for H independent of x).
    """
    n, m = out.shape
    hx = 0.5 / dx  # multiplications instead of divisions in the loop
    hy = 0.5 / dy
    ixx = 1.0 / (dx * dx)
    iyy = 1.0 / (dy * dy)
    ixy = 0.25 / (dx * dy)
    for i_ in prange(n):
        i = np.int64(i_)  # prange indices are unsigned: mixing them with int64 gives floats
        y = y0 - i * dy
        # 1D row views: numba indexes them about twice as fast as the 2D array
        up = w[i]
        row = w[i + 1]
        down = w[i + 2]
        o = out[i]
        i_up = max(i - 1, 0)
        i_dn = min(i + 1, n - 1)
        for j in range(m):
            b = j + 1  # literal offsets (one ghost cell) let numba drop wraparound checks
            x = x0 + j * dx
            u = row[b]
            e = row[b + 1]
            west = row[b - 1]
            north = up[b]
            south = down[b]
            p = (e - west) * hx
            q = (north - south) * hy
            vxx = (e - 2.0 * u + west) * ixx
            vyy = (north - 2.0 * u + south) * iyy
            vxy = (up[b + 1] - up[b - 1] - down[b + 1] + down[b - 1]) * ixy
            hval = H(x, y, p, q, c, i, j)  # noqa: F821
            hp, hq = GRAD(x, y, p, q, c, i, j)  # noqa: F821
            j_w = max(j - 1, 0)
            j_e = min(j + 1, m - 1)
            h_x = 0.0
            if j_e > j_w:
                h_x = (H(x0 + j_e * dx, y, p, q, c, i, j_e)  # noqa: F821
                      - H(x0 + j_w * dx, y, p, q, c, i, j_w)) / ((j_e - j_w) * dx)  # noqa: F821
            h_y = 0.0
            if i_dn > i_up:
                h_y = (H(x, y0 - i_up * dy, p, q, c, i_up, j)  # noqa: F821
                      - H(x, y0 - i_dn * dy, p, q, c, i_dn, j)) / ((i_dn - i_up) * dy)  # noqa: F821
            vtt = hp * (h_x + hp * vxx + hq * vxy) + hq * (h_y + hp * vxy + hq * vyy)
            o[j] = u - dt * hval + 0.5 * dt * dt * vtt


class LaxWendroff(HJScheme):
    """Lax-Wendroff scheme (second order in space and time, not monotone).

    Accurate where v is smooth; at kinks it oscillates (new extrema), which the filtered
    schemes suppress. Linear stability of the 9-point 2D form on advection is
    nu_x^(2/3) + nu_y^(2/3) <= 1 (nu = |a| dt / h): the CFL number
    dt (a_x/dx + a_y/dy) must stay below 1/sqrt(2) ~ 0.707 in every direction.
    """

    name = "lax_wendroff"
    summary = "Lax-Wendroff: second-order one-step scheme with the 2D cross term"
    references = (
        "P. D. Lax, B. Wendroff, Systems of conservation laws, Comm. Pure Appl. Math. 13 "
        "(1960) 217-237.",
        "O. Bokanowski, M. Falcone, S. Sahu, An efficient filtered scheme for some first "
        "order time-dependent Hamilton-Jacobi equations, SIAM J. Sci. Comput. 38 (2016) "
        "A171-A195.",
    )
    stencil_width: ClassVar[int] = 1
    max_cfl: ClassVar[float] = 0.7
    order: ClassVar[int] = 2
    monotone: ClassVar[bool] = False

    class Params(Params):
        pass

    def step(self, v, t, dt, problem, out=None):
        self.check(problem)
        g = problem.grid
        s = self.stencil_width
        w = problem.pad(v, s, t)
        c = problem.coefficients(v, t)
        h, grad, _ = problem.hamiltonian.kernels()
        kernel = specialize(_lw_step, parallel=use_parallel(v.size), H=h, GRAD=grad)
        out = output_array(out, v, g)
        kernel(w, s, c, g.x0, g.y0, g.dx, g.dy, float(dt), out)
        return out
