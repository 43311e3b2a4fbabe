"""Semi-Lagrangian scheme in the Kruzkov variable, for equations in control form.

Why the local search (``search: local``): with the controls on a (direction, radius)
lattice, trying all of them at every node made the scheme compute bound (19 ns per node
and control, 257 controls for the oblique light). The minimised function of the control
is unimodal on the lattice for these convex Hamiltonians, and the optimal control moves
little between sweeps and between neighbouring nodes, so each node climbs down from the
control it used last (or its neighbour's) over the 3 x 3 block of lattice neighbours.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.kernels import jit, specialize
from hjvision.plugins.schemes.stationary.base import StationarySolver, finish


@jit
def _lattice_neighbours(k, nd, nr, disc, out):
    """Indices of the lattice neighbours of control ``k`` (and ``k``) into ``out``.

    Circle: k = d. Disc: 0 is the centre, 1 + r nd + d the ring r (0-based) and
    direction d; the centre neighbours the whole first ring."""
    n = 0
    out[n] = k
    n += 1
    if not disc:
        out[n] = (k + 1) % nd
        out[n + 1] = (k - 1 + nd) % nd
        return n + 2
    if k == 0:
        for d in range(nd):
            out[n] = 1 + d
            n += 1
        return n
    r = (k - 1) // nd
    d = (k - 1) % nd
    for dr in (-1, 0, 1):
        rr = r + dr
        if rr < 0:
            out[n] = 0
            n += 1
            continue
        if rr >= nr:
            continue
        for dd in (-1, 0, 1):
            if dr == 0 and dd == 0:
                continue
            out[n] = 1 + rr * nd + (d + dd + nd) % nd
            n += 1
    return n


@jit
def _snap(a1, a2, nd, nr, disc):
    """The lattice control nearest to the control (a1, a2)."""
    d = int(np.floor(np.arctan2(a2, a1) * nd / (2.0 * np.pi) + 0.5)) % nd
    if not disc:
        return d
    r = int(np.floor(np.sqrt(a1 * a1 + a2 * a2) * nr + 0.5))
    if r <= 0:
        return 0
    return 1 + (min(r, nr) - 1) * nd + d


def _sl_cycle(v, c, free, domain, controls, dx, dy, last, active, nd, nr, disc, local):
    # v = 1 - exp(-u); one step of length one cell along b(x, a) for every control a
    # tried, the foot's value by bilinear interpolation, Gauss-Seidel in four orderings.
    # The foot lies in the 3 x 3 block around the node: where that block is inside the
    # domain (most nodes) the per-corner domain tests are skipped. ``last`` keeps the
    # best control of every node (-1: none yet) for the local search. A node is only
    # recomputed when a node of its 3 x 3 block changed since (``active``): its update
    # reads nothing else, so skipping it changes no value (Bak-McLaughlin-Renzi's
    # locking), and the last cycles, which change little, cost little.
    rows, cols = v.shape
    ncontrols = controls.shape[0]
    change = 0.0
    cand = np.empty(ncontrols + 2 * max(nd, 9) + 2, np.int64)
    for s in range(4):
        for ki in range(rows):
            i = ki if s == 0 or s == 3 else rows - 1 - ki
            step = 1 if s < 2 else -1
            for kj in range(cols):
                j = kj if s < 2 else cols - 1 - kj
                if not free[i, j] or not active[i, j]:
                    continue
                active[i, j] = False
                inner = (i > 0 and j > 0 and i + 1 < rows and j + 1 < cols
                         and domain[i - 1, j - 1] and domain[i - 1, j + 1]
                         and domain[i + 1, j - 1] and domain[i + 1, j + 1]
                         and domain[i - 1, j] and domain[i + 1, j]
                         and domain[i, j - 1] and domain[i, j + 1])
                start = last[i, j]
                if start < 0 and local:
                    jp = j - step  # the node this sweep updated just before
                    if 0 <= jp < cols and free[i, jp]:
                        start = last[i, jp]
                # near the edge some feet leave the domain: holes in the lattice that a
                # descent cannot cross, so those nodes (O(n) of them) try every control
                full = start < 0 or not local or not inner
                if full:
                    ncand = ncontrols
                    for k in range(ncontrols):
                        cand[k] = k
                else:
                    ncand = _lattice_neighbours(start, nd, nr, disc, cand)
                    # and around the optimal control of the equation at the gradient of
                    # the current iterate: grad u = grad v / (1 - v), central differences
                    kv = 0.5 / max(1.0 - v[i, j], 1e-300)
                    a1, a2 = OPTIMAL(c, i, j, kv * (v[i, j + 1] - v[i, j - 1]) / dx,  # noqa: F821
                                     kv * (v[i - 1, j] - v[i + 1, j]) / dy)
                    seed = _snap(a1, a2, nd, nr, disc)
                    if seed != start:
                        ncand += _lattice_neighbours(seed, nd, nr, disc, cand[ncand:])
                best = 1.0
                best_k = -1
                center = start
                skip = -1
                for _climb in range(ncontrols):
                    for m in range(ncand):
                        k = cand[m]
                        if k == skip:
                            continue
                        b1, b2, cost = CONTROL(c, i, j, controls[k, 0], controls[k, 1])  # noqa: F821
                        speed = max(abs(b1) / dx, abs(b2) / dy)
                        if speed <= 1e-12:
                            continue
                        tau = 1.0 / speed
                        dr = -tau * b2 / dy
                        dc = tau * b1 / dx
                        # dr, dc in [-1, 1]: the cell of the foot without a floor
                        r0 = i - 1 if dr < 0.0 else i
                        c0 = j - 1 if dc < 0.0 else j
                        fr = dr + 1.0 if dr < 0.0 else dr
                        fc = dc + 1.0 if dc < 0.0 else dc
                        w00 = (1.0 - fr) * (1.0 - fc)
                        w01 = (1.0 - fr) * fc
                        w10 = fr * (1.0 - fc)
                        w11 = fr * fc
                        if inner:
                            foot = (w00 * v[r0, c0] + w01 * v[r0, c0 + 1]
                                    + w10 * v[r0 + 1, c0] + w11 * v[r0 + 1, c0 + 1])
                        else:
                            if ((w00 > 1e-14 and not domain[r0, c0])
                                    or (w01 > 1e-14 and not domain[r0, c0 + 1])
                                    or (w10 > 1e-14 and not domain[r0 + 1, c0])
                                    or (w11 > 1e-14 and not domain[r0 + 1, c0 + 1])):
                                continue
                            foot = 0.0
                            if w00 > 1e-14:
                                foot += w00 * v[r0, c0]
                            if w01 > 1e-14:
                                foot += w01 * v[r0, c0 + 1]
                            if w10 > 1e-14:
                                foot += w10 * v[r0 + 1, c0]
                            if w11 > 1e-14:
                                foot += w11 * v[r0 + 1, c0 + 1]
                        value = 1.0 - np.exp(-tau * cost) * (1.0 - foot)
                        if value < best:
                            best = value
                            best_k = k
                    if full or best_k < 0 or best_k == center:
                        break
                    # move to the better neighbour and look around it
                    center = best_k
                    skip = best_k
                    ncand = _lattice_neighbours(center, nd, nr, disc, cand)
                if best < 1.0:
                    last[i, j] = best_k
                old = v[i, j]
                v[i, j] = best
                d = abs(old - best)
                if d > 0.0:
                    for ii in range(max(i - 1, 0), min(i + 2, rows)):
                        for jj in range(max(j - 1, 0), min(j + 2, cols)):
                            active[ii, jj] = True
                if d > change:
                    change = d
    return change


class SemiLagrangian(StationarySolver):
    """Semi-Lagrangian value iteration in the Kruzkov variable v = 1 - exp(-u).

    With H = sup_a {-b(x, a) . p - l(x, a)}, each node takes
    v(x) = min_a 1 - exp(-tau l) (1 - v(x + tau b)), tau = one cell along b, v at the
    foot by bilinear interpolation. The controls are ``directions`` points on the unit
    circle (eikonal) or ``directions`` x ``radii`` points of the unit disc plus its
    centre (Lambert with an oblique light). The iteration starts from v = 1 (u = +inf)
    and decreases. The control set is finite: the error has a floor of the order of
    the angular step squared that a finer grid does not remove.

    References
    ----------
    .. [1] M. Falcone, M. Sagona, "An algorithm for the global solution of the
       shape-from-shading model", ICIAP 1997, LNCS 1310 (1997) 596-603.
    .. [2] J.-D. Durou, M. Falcone, M. Sagona, "Numerical methods for shape-from-shading:
       a new survey with benchmarks", Comput. Vis. Image Underst. 109(1) (2008) 22-43.
    """

    name = "semi_lagrangian"
    summary = "Semi-Lagrangian scheme (Kruzkov transform, N controls, bilinear, sweeps)"
    references = (
        "M. Falcone, M. Sagona, An algorithm for the global solution of the "
        "shape-from-shading model, ICIAP 1997, LNCS 1310",
        "J.-D. Durou, M. Falcone, M. Sagona, Numerical methods for shape-from-shading: a "
        "new survey with benchmarks, CVIU 109(1), 2008",
    )
    forms = ("control", "perspective_control")

    class Params(StationarySolver.Params):
        directions: int = Field(32, ge=4, le=1024, description="Number of control "
                                "directions on the unit circle.")
        radii: int = Field(8, ge=1, le=256, description="Number of control radii in (0, 1] "
                           "for equations whose controls fill the unit disc.")
        search: Literal["local", "all"] = Field(
            "local", description="Controls tried per node: all of them, or a descent on "
                                 "the (direction, radius) lattice from the node's last "
                                 "best control.")

    def controls(self, control_set: str) -> np.ndarray:
        n = self.params.directions
        theta = 2 * np.pi * np.arange(n) / n
        circle = np.stack([np.cos(theta), np.sin(theta)], -1)
        if control_set == "circle":
            return circle
        radii = np.arange(1, self.params.radii + 1) / self.params.radii
        disc = (radii[:, None, None] * circle[None]).reshape(-1, 2)
        return np.concatenate([np.zeros((1, 2)), disc])

    def solve(self, problem, *, callback=None):
        if "perspective_control" in problem.equation.forms:
            return self._solve_perspective(problem, callback)
        grid, eq = problem.grid, problem.equation
        v = np.ones(grid.shape)
        v[problem.fixed] = 1.0 - np.exp(-problem.values[problem.fixed])
        free = np.ascontiguousarray(problem.free)
        domain = np.ascontiguousarray(problem.mask)
        c = np.ascontiguousarray(eq.coefficients())
        controls = np.ascontiguousarray(self.controls(eq.control_set))
        kernel = specialize(_sl_cycle, CONTROL=eq.control_kernel(),
                            OPTIMAL=eq.optimal_control_kernel())
        last = np.full(grid.shape, -1, np.int64)
        active = np.ones(grid.shape, bool)
        disc = eq.control_set == "disc"
        nd, nr = self.params.directions, (self.params.radii if disc else 1)
        local = self.params.search == "local"

        def cycle(w):
            return kernel(w, c, free, domain, controls, grid.dx, grid.dy, last, active, nd, nr,
                          disc, local)

        def in_u(k, w, change):
            with np.errstate(divide="ignore"):
                callback(k, -np.log1p(-w), change)

        result = self._iterate(cycle, v, problem, in_u if callback is not None else None)
        with np.errstate(divide="ignore", invalid="ignore"):
            result.u = finish(-np.log1p(-result.u), problem.mask)
        return result

    def _solve_perspective(self, problem, callback):
        # log-depth v from its upper bound down (perspective.py); fixed nodes keep data
        from hjvision.plugins.schemes.stationary.perspective import (
            log_depth_start,
            sl_perspective_cycle,
        )

        grid, eq = problem.grid, problem.equation
        v, vmax, free, domain, c, table = log_depth_start(problem)
        controls = np.ascontiguousarray(self.controls("disc"))
        kernel = specialize(sl_perspective_cycle, E=eq.e_kernel())
        last = np.full(grid.shape, -1, np.int64)
        active = np.ones(grid.shape, bool)
        local = self.params.search == "local"

        def cycle(w):
            return kernel(w, c, table, free, domain, vmax, controls, grid.dx, grid.dy,
                          eq.focal, last, active, self.params.directions,
                          self.params.radii, local)

        result = self._iterate(cycle, v, problem, callback)
        result.u = finish(result.u, problem.mask)
        return result
