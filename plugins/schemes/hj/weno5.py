"""Fifth-order WENO derivatives (Jiang-Peng) with the LLF flux and TVD-RK3."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from hjvision.hj import kernel_jit, output_array, specialize, use_parallel
from hjvision.hj.mol import MethodOfLinesScheme
from hjvision.hj.time import TimeIntegratorName
from hjvision.kernels import prange
from hjvision.plugin import Params


@kernel_jit
def weno_derivative(v1, v2, v3, v4, v5, eps):
    """Jiang-Peng WENO5 one-sided derivative from five consecutive differences.

    The weights alpha_k = d_k / (eps + beta_k)^2 enter only through their ratios, so
    the combination sum alpha_k phi_k / sum alpha_k is taken with the common
    denominator prod_k (eps + beta_k)^2 cleared: one division instead of four, the
    bulk of the cost of a WENO node otherwise. (Finite for slopes below ~1e38.)
    """
    phi1 = v1 * (1.0 / 3.0) - v2 * (7.0 / 6.0) + v3 * (11.0 / 6.0)
    phi2 = v3 * (5.0 / 6.0) - v2 * (1.0 / 6.0) + v4 * (1.0 / 3.0)
    phi3 = v3 * (1.0 / 3.0) + v4 * (5.0 / 6.0) - v5 * (1.0 / 6.0)
    c1 = v1 - 2.0 * v2 + v3
    l1 = v1 - 4.0 * v2 + 3.0 * v3
    c2 = v2 - 2.0 * v3 + v4
    l2 = v2 - v4
    c3 = v3 - 2.0 * v4 + v5
    l3 = 3.0 * v3 - 4.0 * v4 + v5
    t1 = (13.0 / 12.0) * (c1 * c1) + 0.25 * (l1 * l1) + eps
    t2 = (13.0 / 12.0) * (c2 * c2) + 0.25 * (l2 * l2) + eps
    t3 = (13.0 / 12.0) * (c3 * c3) + 0.25 * (l3 * l3) + eps
    t1 *= t1
    t2 *= t2
    t3 *= t3
    # alpha_k times t1 t2 t3
    a1 = 0.1 * (t2 * t3)
    a2 = 0.6 * (t1 * t3)
    a3 = 0.3 * (t1 * t2)
    return (a1 * phi1 + a2 * phi2 + a3 * phi3) / (a1 + a2 + a3)


def _weno_stage(w, s, c, x0, y0, dx, dy, plo, phi, qlo, qhi, eps, dt, base, mix, a, v0,
                b, out):
    """out = base v + dt L(v), L = -H^LLF(WENO5 p-, p+, q-, q+); with ``mix``,
    out = a v0 + b (base v + dt L(v)) (a Runge-Kutta stage and its combination)."""
    n, m = out.shape
    idx = 1.0 / dx
    idy = 1.0 / dy
    for i_ in prange(n):
        i = np.int64(i_)  # prange indices are unsigned: mixing them with int64 gives floats
        y = y0 - i * dy
        # 1D row views: numba indexes them about twice as fast as the 2D array
        r3u = w[i]
        r2u = w[i + 1]
        r1u = w[i + 2]
        r0 = w[i + 3]
        r1d = w[i + 4]
        r2d = w[i + 5]
        r3d = w[i + 6]
        o = out[i]
        old = v0[i]
        for j in range(m):
            b3 = j + 3  # literal offsets (three ghost cells) let numba drop wraparound checks
            x = x0 + j * dx
            # x differences d_k = (v[k+1] - v[k]) / dx for k = j-3 .. j+2
            d0 = (r0[b3 - 2] - r0[b3 - 3]) * idx
            d1 = (r0[b3 - 1] - r0[b3 - 2]) * idx
            d2 = (r0[b3] - r0[b3 - 1]) * idx
            d3 = (r0[b3 + 1] - r0[b3]) * idx
            d4 = (r0[b3 + 2] - r0[b3 + 1]) * idx
            d5 = (r0[b3 + 3] - r0[b3 + 2]) * idx
            pm = weno_derivative(d0, d1, d2, d3, d4, eps)
            pp = weno_derivative(d5, d4, d3, d2, d1, eps)
            # upward differences e_k = (v[row above] - v[row]) / dy, y up
            e0 = (r2d[b3] - r3d[b3]) * idy
            e1 = (r1d[b3] - r2d[b3]) * idy
            e2 = (r0[b3] - r1d[b3]) * idy
            e3 = (r1u[b3] - r0[b3]) * idy
            e4 = (r2u[b3] - r1u[b3]) * idy
            e5 = (r3u[b3] - r2u[b3]) * idy
            qm = weno_derivative(e0, e1, e2, e3, e4, eps)
            qp = weno_derivative(e5, e4, e3, e2, e1, eps)
            hval = H(x, y, 0.5 * (pm + pp), 0.5 * (qm + qp), c, i, j)  # noqa: F821
            # LLF bounds: local range in the own direction, the grid range (widened to
            # the local WENO values) in the other one.
            ax, _ = DISS(x, y, min(pm, pp), max(pm, pp),  # noqa: F821
                         min(qlo, qm, qp), max(qhi, qm, qp), c, i, j)
            _, ay = DISS(x, y, min(plo, pm, pp), max(phi, pm, pp),  # noqa: F821
                         min(qm, qp), max(qm, qp), c, i, j)
            rhs = -(hval - 0.5 * ax * (pp - pm) - 0.5 * ay * (qp - qm))
            value = base * r0[b3] + dt * rhs
            if mix:
                value = a * old[j] + b * value
            o[j] = value


class Weno5(MethodOfLinesScheme):
    """WENO5 for HJ equations: fifth order in space where smooth, TVD-RK3 in time.

    One-sided derivatives from the Jiang-Peng weighted combination of three ENO
    stencils, combined by the local Lax-Friedrichs numerical Hamiltonian. Needs 3 ghost
    cells, hence at least 7 nodes per dimension.
    """

    name = "weno5"
    summary = "Jiang-Peng WENO5 derivatives, LLF flux, TVD-RK3 (high order, convergent)"
    references = (
        "G.-S. Jiang, D. Peng, Weighted ENO schemes for Hamilton-Jacobi equations, SIAM J. "
        "Sci. Comput. 21 (2000) 2126-2143.",
        "C.-W. Shu, S. Osher, Efficient implementation of essentially non-oscillatory "
        "shock-capturing schemes, J. Comput. Phys. 77 (1988) 439-471.",
    )
    stencil_width: ClassVar[int] = 3
    max_cfl: ClassVar[float] = 1.0
    order: ClassVar[int] = 5
    monotone: ClassVar[bool] = False

    class Params(Params):
        time_integrator: TimeIntegratorName = Field(
            "tvd_rk3", description="Time integrator (tvd_rk3 keeps the high order in time).")
        eps: float = Field(1e-6, gt=0, le=1, description="Regularization of the WENO "
                                                         "weights (Jiang-Peng: 1e-6).")

    fused_stages: ClassVar[bool] = True

    def stage(self, v, t, dt, problem, base=1.0, out=None, mix=None):
        g = problem.grid
        s = self.stencil_width
        w, (plo, phi, qlo, qhi) = problem.pad_ranges(v, s, t)
        c = problem.coefficients(v, t)
        h, _, diss = problem.hamiltonian.kernels()
        kernel = specialize(_weno_stage, parallel=use_parallel(v.size), H=h, DISS=diss)
        out = output_array(out, v, g)
        a, v0, b = (0.0, v, 1.0) if mix is None else mix
        kernel(w, s, c, g.x0, g.y0, g.dx, g.dy, plo, phi, qlo, qhi, self.params.eps,
               float(dt), float(base), mix is not None, float(a), v0, float(b), out)
        return out
