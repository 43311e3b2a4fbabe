"""Fast sweeping: Gauss-Seidel in four alternating orderings, Godunov or Lax-Friedrichs."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.errors import InputError
from hjvision.kernels import specialize
from hjvision.plugins.schemes.stationary import _eikonal
from hjvision.plugins.schemes.stationary.base import StationarySolver, finish, start_values


def _lf_cycle(u, c, free, dx, dy, ax, ay):
    # Kao-Osher-Qian update; u only decreases (the iteration starts above the solution)
    rows, cols = u.shape
    change = 0.0
    denom = ax / dx + ay / dy
    for s in range(4):
        for ki in range(rows):
            i = ki if s == 0 or s == 3 else rows - 1 - ki
            for kj in range(cols):
                j = kj if s < 2 else cols - 1 - kj
                if not free[i, j]:
                    continue
                ue = u[i, j + 1]
                uw = u[i, j - 1]
                un = u[i - 1, j]
                us = u[i + 1, j]
                p = (ue - uw) / (2.0 * dx)
                q = (un - us) / (2.0 * dy)
                new = (-H(c, i, j, p, q) + ax * (ue + uw) / (2.0 * dx)  # noqa: F821
                       + ay * (un + us) / (2.0 * dy)) / denom
                old = u[i, j]
                if new < old:
                    u[i, j] = new
                    d = old - new
                    if d > change:
                        change = d
    return change


def _lf_perspective_cycle(v, c, table, free, domain, vmax, dx, dy, focal, ax, ay):
    """Four Gauss-Seidel sweeps of Lax-Friedrichs sweeping (Kao-Osher-Qian) for
    W(grad v) - E(v) = 0 (perspective.py); the sup-norm change. A template: ``E(c,
    table, i, j, v) -> (E(v), -E'(v))`` is the equation's ``e_kernel``.

    The node's value solves (a_x/dx + a_y/dy) v - E(v) = a_x (v_e + v_w) / (2 dx) +
    a_y (v_n + v_s) / (2 dy) - W(central gradient), whose left side increases with v
    (E decreases): safeguarded Newton (bisection where a step leaves the bracket). No
    boundary data (state constraints): a neighbour outside the mask is the linear
    extrapolation through the node from the opposite one, so the stencil becomes
    one-sided there and reads only the mask. The iterate starts at v_max and only
    decreases."""
    rows, cols = v.shape
    change = 0.0
    for s_ in range(4):
        for ki in range(rows):
            i = ki if s_ == 0 or s_ == 3 else rows - 1 - ki
            for kj in range(cols):
                j = kj if s_ < 2 else cols - 1 - kj
                if not free[i, j]:
                    continue
                v0 = v[i, j]
                east = j + 1 < cols and domain[i, j + 1]
                west = j > 0 and domain[i, j - 1]
                north = i > 0 and domain[i - 1, j]
                south = i + 1 < rows and domain[i + 1, j]
                ve = v[i, j + 1] if east else v0
                vw = v[i, j - 1] if west else v0
                if east and not west and j > 0:
                    vw = 2.0 * v0 - ve
                elif west and not east and j + 1 < cols:
                    ve = 2.0 * v0 - vw
                vn = v[i - 1, j] if north else v0
                vs = v[i + 1, j] if south else v0
                if north and not south and i + 1 < rows:
                    vs = 2.0 * v0 - vn
                elif south and not north and i > 0:
                    vn = 2.0 * v0 - vs
                p = (ve - vw) / (2.0 * dx)
                q = (vn - vs) / (2.0 * dy)
                g3 = 1.0 + c[1, i, j] * p + c[2, i, j] * q
                w = np.sqrt(focal * focal * (p * p + q * q) + g3 * g3)
                a = ax[i, j]
                b = ay[i, j]
                slope = a / dx + b / dy
                rhs = a * (ve + vw) / (2.0 * dx) + b * (vn + vs) / (2.0 * dy) - w
                # the root lies below v0 iff phi(v0) > 0 (phi increasing); else no change
                e, de = E(c, table, i, j, v0)  # noqa: F821
                phi = slope * v0 - e - rhs
                if not phi > 0.0:
                    continue
                hi = v0
                lo = v0 - phi / slope - 1.0
                x = v0 - phi / (slope + de)
                for _ in range(100):
                    e, de = E(c, table, i, j, lo)  # noqa: F821
                    if slope * lo - e - rhs <= 0.0:
                        break
                    lo -= 2.0 * (v0 - lo)
                # Newton kept inside the bracket, bisection where it leaves it (E may be
                # a table, piecewise linear)
                for _ in range(100):
                    if not lo < x < hi:
                        x = 0.5 * (lo + hi)
                    e, de = E(c, table, i, j, x)  # noqa: F821
                    phi = slope * x - e - rhs
                    if phi > 0.0:
                        hi = x
                    else:
                        lo = x
                    step = phi / (slope + de)
                    x -= step
                    if abs(step) <= 1e-15 * (1.0 + abs(x)) or hi - lo <= 1e-15 * (1.0 + abs(x)):
                        break
                new = min(x, vmax[i, j])
                if new < v0:
                    v[i, j] = new
                    if v0 - new > change:
                        change = v0 - new
    return change


class FastSweeping(StationarySolver):
    """Fast sweeping: Godunov for the eikonal, Lax-Friedrichs for any Hamiltonian.

    ``update: godunov`` is the upwind eikonal update of Zhao / Tsai-Cheng-Osher-Zhao
    (the exact first-order solver of |grad u| = f, few cycles); ``lax_friedrichs`` the
    update of Kao-Osher-Qian for any H with bounds a_x >= |H_p|, a_y >= |H_q| (oblique
    light), more dissipative and needing many more cycles. ``auto`` picks Godunov for the
    eikonal. The iteration starts above the solution (``start``) and only decreases.

    References
    ----------
    .. [1] H. Zhao, "A fast sweeping method for eikonal equations", Math. Comp. 74
       (2005) 603-627. doi:10.1090/S0025-5718-04-01678-3
    .. [2] Y.-H. R. Tsai, L.-T. Cheng, S. Osher, H.-K. Zhao, "Fast sweeping algorithms
       for a class of Hamilton-Jacobi equations", SIAM J. Numer. Anal. 41(2) (2003)
       673-694.
    .. [3] C. Y. Kao, S. Osher, J. Qian, "Lax-Friedrichs sweeping scheme for static
       Hamilton-Jacobi equations", J. Comput. Phys. 196 (2004) 367-391.
    """

    name = "fast_sweeping"
    summary = "Fast sweeping: Godunov (eikonal) or Lax-Friedrichs (any Hamiltonian)"
    references = (
        "H. Zhao, A fast sweeping method for eikonal equations, Math. Comp. 74, 2005",
        "Y.-H. R. Tsai, L.-T. Cheng, S. Osher, H.-K. Zhao, Fast sweeping algorithms for a "
        "class of Hamilton-Jacobi equations, SIAM J. Numer. Anal. 41(2), 2003",
        "C. Y. Kao, S. Osher, J. Qian, Lax-Friedrichs sweeping scheme for static "
        "Hamilton-Jacobi equations, J. Comput. Phys. 196, 2004",
    )
    forms = ("eikonal", "hamiltonian", "perspective_hamiltonian")

    class Params(StationarySolver.Params):
        update: Literal["auto", "godunov", "lax_friedrichs"] = Field(
            "auto", description="Local update: godunov (eikonal only), lax_friedrichs "
                                "(any Hamiltonian), auto (godunov when the equation is "
                                "an eikonal).")
        start: float = Field(1e3, description="Initial value of the free nodes, above "
                                              "the solution (the sweeps only lower it).")

    def accepts(self, equation) -> bool:
        if self.params.update == "godunov":
            return "eikonal" in equation.forms
        return super().accepts(equation)

    def solve(self, problem, *, callback=None):
        grid, eq = problem.grid, problem.equation
        if "perspective_hamiltonian" in eq.forms:
            return self._solve_perspective(problem, callback)
        update = self.params.update
        if update == "auto":
            update = "godunov" if "eikonal" in eq.forms else "lax_friedrichs"
        if update == "godunov" and "eikonal" not in eq.forms:
            raise InputError("the Godunov update solves the eikonal only (vertical light)",
                             hint="use update: lax_friedrichs for an oblique light")
        free = np.ascontiguousarray(problem.free)
        if update == "godunov":
            u = start_values(problem, np.inf)
            speed = eq.speed

            def cycle(v):
                return _eikonal.godunov_cycle(v, speed, free, grid.dx, grid.dy)
        else:
            # +inf outside is never read: free nodes have their neighbours in the mask
            u = start_values(problem, self.params.start)
            c = np.ascontiguousarray(eq.coefficients())
            ax, ay = eq.bounds()
            kernel = specialize(_lf_cycle, H=eq.kernel())

            def cycle(v):
                return kernel(v, c, free, grid.dx, grid.dy, ax, ay)
        result = self._iterate(cycle, u, problem, callback)
        result.u = finish(result.u, problem.mask)
        return result

    def _solve_perspective(self, problem, callback):
        # log-depth v from its upper bound down (perspective.py); fixed nodes keep data
        from hjvision.plugins.schemes.stationary.perspective import log_depth_start

        if self.params.update == "godunov":
            raise InputError("the Godunov update solves the eikonal only",
                             hint="use update: lax_friedrichs (or auto) for a perspective "
                                  "camera")
        grid, eq = problem.grid, problem.equation
        v, vmax, free, domain, c, table = log_depth_start(problem)
        ax, ay = eq.bounds()
        kernel = specialize(_lf_perspective_cycle, E=eq.e_kernel())

        def cycle(w):
            return kernel(w, c, table, free, domain, vmax, grid.dx, grid.dy, eq.focal, ax, ay)

        result = self._iterate(cycle, v, problem, callback)
        result.u = finish(result.u, problem.mask)
        return result
