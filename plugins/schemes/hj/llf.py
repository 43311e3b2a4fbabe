"""Local Lax-Friedrichs: the monotone first-order scheme of the HJ family."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from hjvision.hj import output_array, specialize, use_parallel
from hjvision.hj.mol import MethodOfLinesScheme
from hjvision.hj.time import TimeIntegratorName
from hjvision.kernels import prange
from hjvision.plugin import Params


def _llf_stage(w, s, c, x0, y0, dx, dy, plo, phi, qlo, qhi, local, dt, base, out):
    """out = base v + dt L(v), L = -H^LLF, on the padded w (ghost width s = 1).

    H^LLF = H(x, (p- + p+)/2, (q- + q+)/2) - a_x (p+ - p-)/2 - a_y (q+ - q-)/2 with
    a_x bounding |H_p| for p between p- and p+ and q over the global range (Osher-Shu
    LLF), and symmetrically for a_y; ``local`` = False uses the global ranges (LF).
    """
    n, m = out.shape
    idx = 1.0 / dx  # multiplications: four divisions per node would dominate the loop
    idy = 1.0 / dy
    for i_ in prange(n):
        i = np.int64(i_)  # prange indices are unsigned: mixing them with int64 gives floats
        y = y0 - i * dy
        # 1D row views: numba indexes them about twice as fast as the 2D array
        up = w[i]
        row = w[i + 1]
        down = w[i + 2]
        o = out[i]
        for j in range(m):
            b = j + 1  # literal offsets (one ghost cell) let numba drop wraparound checks
            x = x0 + j * dx
            u = row[b]
            pm = (u - row[b - 1]) * idx
            pp = (row[b + 1] - u) * idx
            qm = (u - down[b]) * idy
            qp = (up[b] - u) * idy
            hval = H(x, y, 0.5 * (pm + pp), 0.5 * (qm + qp), c, i, j)  # noqa: F821
            if local:
                ax, _ = DISS(x, y, min(pm, pp), max(pm, pp), qlo, qhi, c, i, j)  # noqa: F821
                _, ay = DISS(x, y, plo, phi, min(qm, qp), max(qm, qp), c, i, j)  # noqa: F821
            else:
                ax, ay = DISS(x, y, plo, phi, qlo, qhi, c, i, j)  # noqa: F821
            rhs = -(hval - 0.5 * ax * (pp - pm) - 0.5 * ay * (qp - qm))
            o[j] = base * u + dt * rhs


class LocalLaxFriedrichs(MethodOfLinesScheme):
    """Local Lax-Friedrichs (monotone, first order) with first-order one-sided differences.

    Monotone under dt (a_x/dx + a_y/dy) <= 1, hence convergent to the viscosity solution
    (Crandall-Lions); the monotone scheme S^M of the filtered schemes.
    """

    name = "llf"
    summary = "Local Lax-Friedrichs: monotone first-order scheme for v_t + H(x, grad v) = 0"
    references = (
        "S. Osher, C.-W. Shu, High-order essentially nonoscillatory schemes for "
        "Hamilton-Jacobi equations, SIAM J. Numer. Anal. 28 (1991) 907-922.",
        "M. G. Crandall, P.-L. Lions, Two approximations of solutions of Hamilton-Jacobi "
        "equations, Math. Comp. 43 (1984) 1-19.",
    )
    stencil_width: ClassVar[int] = 1
    max_cfl: ClassVar[float] = 1.0
    order: ClassVar[int] = 1
    monotone: ClassVar[bool] = True

    class Params(Params):
        time_integrator: TimeIntegratorName = Field(
            "euler", description="Time integrator: euler (the monotone scheme), tvd_rk2, "
                                 "tvd_rk3.")
        dissipation: str = Field(
            "local", pattern="^(local|global)$",
            description="Dissipation coefficients: 'local' bounds |H_p| between p- and p+ "
                        "at each node (Osher-Shu LLF), 'global' over the whole grid "
                        "(Lax-Friedrichs, more diffusive).")

    def stage(self, v, t, dt, problem, base=1.0, out=None):
        g = problem.grid
        s = self.stencil_width
        w, (plo, phi, qlo, qhi) = problem.pad_ranges(v, s, t)
        c = problem.coefficients(v, t)
        h, _, diss = problem.hamiltonian.kernels()
        kernel = specialize(_llf_stage, parallel=use_parallel(v.size), H=h, DISS=diss)
        out = output_array(out, v, g)
        kernel(w, s, c, g.x0, g.y0, g.dx, g.dy, plo, phi, qlo, qhi,
               self.params.dissipation == "local", float(dt), float(base), out)
        return out
