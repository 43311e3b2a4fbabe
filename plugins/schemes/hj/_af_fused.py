"""One-pass adaptive filtered step for its default parts: LLF + Lax-Wendroff + weno_2d.

Why it exists: the general :class:`~hjvision.plugins.schemes.hj.adaptive_filtered.
AdaptiveFiltered` step composes its parts (S^M, S^A, the indicator phi, the largest gap
|S^A - S^M| on the regular region, the filtered combination), each a pass over the grid
with its own ghost cells and temporaries: about seven passes and as many thread
start-ups per step. This module computes S^M, S^A - S^M, phi and the per-row gap maxima
in one pass over the padded v, and the combination in a second one (eps^n, hence the
filter's argument, needs the gap over the whole grid first).

Which combination it covers (:func:`fused_step_for` decides, anything else takes the
general path):

- ``monotone``: ``llf`` with ``time_integrator: euler`` (either ``dissipation``);
- ``high_order``: ``lax_wendroff``;
- ``indicator``: ``weno_2d`` (any threshold and kappa);
- any filter with a numba ``kernel()``, any Hamiltonian, any boundary condition.

The arithmetic is that of the parts, operation by operation (the same ghost cells, the
same expressions in the same order), so the result equals the general path's up to the
last bit; tests/plugins/schemes/test_hj_fast_paths.py checks it on smooth and kinked data.
"""

from __future__ import annotations

import numpy as np

from hjvision.hj import BoundaryCondition, scratch, specialize, use_parallel
from hjvision.kernels import prange
from hjvision.plugins.indicators.weno_2d import Weno2D, weights_row
from hjvision.plugins.schemes.hj.lax_wendroff import LaxWendroff
from hjvision.plugins.schemes.hj.llf import LocalLaxFriedrichs

# Row blocks per thread: each block keeps a rolling window of three rows of indicator
# weights, so every weight is computed once per block instead of three times per node.
BLOCKS_PER_THREAD = 4


def _af_pass(w, wi, c, x0, y0, dx, dy, plo, phi, qlo, qhi, local, dt, eps_ind, threshold,
             blocks, out, gap, flag, row_max, row_count):
    """out = S^M (LLF, Euler), gap = S^A (LW) - S^M, flag = phi (weno_2d), and per row
    the largest |gap| where phi = 1 and the number of those nodes.

    ``w`` has two ghost cells (the schemes read the first ring), ``wi`` is the
    indicator's twice-padded v (the same array unless its ghost cells differ).
    """
    n, m = out.shape
    # LLF
    idx = 1.0 / dx
    idy = 1.0 / dy
    # Lax-Wendroff
    hx = 0.5 / dx
    hy = 0.5 / dy
    ixx = 1.0 / (dx * dx)
    iyy = 1.0 / (dy * dy)
    ixy = 0.25 / (dx * dy)
    # weno_2d
    ixy_i = 0.25 / np.sqrt(dx * dy)
    per_block = (n + blocks - 1) // blocks
    for k_ in prange(blocks):
        k = np.int64(k_)  # prange indices are unsigned: mixing them with int64 gives floats
        lo = k * per_block
        hi = min(n, lo + per_block)
        if lo >= hi:
            continue
        al0 = np.empty(m + 2)
        al1 = np.empty(m + 2)
        al2 = np.empty(m + 2)
        weights_row(wi, lo, idx, idy, ixy_i, eps_ind, al0)
        weights_row(wi, lo + 1, idx, idy, ixy_i, eps_ind, al1)
        for i in range(lo, hi):
            weights_row(wi, i + 2, idx, idy, ixy_i, eps_ind, al2)
            y = y0 - i * dy
            up = w[i + 1]
            row = w[i + 2]
            down = w[i + 3]
            o = out[i]
            g = gap[i]
            f = flag[i]
            i_up = max(i - 1, 0)
            i_dn = min(i + 1, n - 1)
            best = 0.0
            count = 0.0
            for j in range(m):
                b = j + 2  # literal offsets (two ghost cells)
                x = x0 + j * dx
                u = row[b]
                e = row[b + 1]
                west = row[b - 1]
                north = up[b]
                south = down[b]
                # S^M: local Lax-Friedrichs, one forward-Euler stage
                pm = (u - west) * idx
                pp = (e - u) * idx
                qm = (u - south) * idy
                qp = (north - u) * idy
                hval = H(x, y, 0.5 * (pm + pp), 0.5 * (qm + qp), c, i, j)  # noqa: F821
                # selects rather than branches keep the loop vectorizable; with
                # ``local`` off both calls get the global box, as LLF's single call
                ax, _ = DISS(x, y, min(pm, pp) if local else plo,  # noqa: F821
                             max(pm, pp) if local else phi, qlo, qhi, c, i, j)
                _, ay = DISS(x, y, plo, phi, min(qm, qp) if local else qlo,  # noqa: F821
                             max(qm, qp) if local else qhi, c, i, j)
                rhs = -(hval - 0.5 * ax * (pp - pm) - 0.5 * ay * (qp - qm))
                sm = 1.0 * u + dt * rhs
                # S^A: Lax-Wendroff
                p = (e - west) * hx
                q = (north - south) * hy
                vxx = (e - 2.0 * u + west) * ixx
                vyy = (north - 2.0 * u + south) * iyy
                vxy = (up[b + 1] - up[b - 1] - down[b + 1] + down[b - 1]) * ixy
                hval = H(x, y, p, q, c, i, j)  # noqa: F821
                hp, hq = GRAD(x, y, p, q, c, i, j)  # noqa: F821
                j_w = max(j - 1, 0)
                j_e = min(j + 1, m - 1)
                # LW's differences of H at a frozen gradient, zero on a one-node axis
                # (0 / 0 there, discarded by the select)
                h_x = (H(x0 + j_e * dx, y, p, q, c, i, j_e)  # noqa: F821
                       - H(x0 + j_w * dx, y, p, q, c, i, j_w)) / ((j_e - j_w) * dx)  # noqa: F821
                h_x = h_x if j_e > j_w else 0.0
                h_y = (H(x, y0 - i_up * dy, p, q, c, i_up, j)  # noqa: F821
                       - H(x, y0 - i_dn * dy, p, q, c, i_dn, j)) / ((i_dn - i_up) * dy)  # noqa: F821
                h_y = h_y if i_dn > i_up else 0.0
                vtt = hp * (h_x + hp * vxx + hq * vxy) + hq * (h_y + hp * vxy + hq * vyy)
                sa = u - dt * hval + 0.5 * dt * dt * vtt
                o[j] = sm
                g[j] = sa - sm
            # phi: weno_2d on the 3 x 3 weights around each node (a loop of its own:
            # smaller loops vectorize better)
            for j in range(m):
                amin = min(min(min(al0[j], al0[j + 1]), min(al0[j + 2], al1[j])),
                           min(min(al1[j + 1], al1[j + 2]),
                               min(al2[j], min(al2[j + 1], al2[j + 2]))))
                total = (al0[j] + al0[j + 1] + al0[j + 2] + al1[j] + al1[j + 1] + al1[j + 2]
                         + al2[j] + al2[j + 1] + al2[j + 2])
                f[j] = 9.0 * amin / total >= threshold
            # the reduction apart: in the loop above it would keep LLVM from vectorizing
            for j in range(m):
                if f[j]:
                    best = max(best, abs(g[j]))
                    count += 1.0
            row_max[i] = best
            row_count[i] = count
            al0, al1, al2 = al1, al2, al0


def _af_combine(gap, flag, eps_dt, out):
    """out = S^M + phi eps dt F(gap / (eps dt)), in place (the general combination)."""
    n, m = out.shape
    inv = 1.0 / eps_dt
    for i in prange(n):
        gi = gap[i]
        fi = flag[i]
        oi = out[i]
        for j in range(m):
            base = oi[j]
            corr = eps_dt * FILTER(gi[j] * inv)  # noqa: F821
            corr *= 1.0 if fi[j] else 0.0
            oi[j] = base + corr


class FusedAdaptiveFiltered:
    """The two-pass step of an AdaptiveFiltered scheme made of the covered parts."""

    def __init__(self, scheme):
        self.scheme = scheme

    def step(self, v, t, dt, problem, out):
        scheme = self.scheme
        g = problem.grid
        w, (plo, phi, qlo, qhi) = problem.pad_ranges(v, 2, t)
        wi = _indicator_ghosts(scheme.indicator, v, problem, t, w)
        c = problem.coefficients(v, t)
        h, grad, diss = problem.hamiltonian.kernels()
        parallel = use_parallel(v.size)
        gap = scratch(problem, scheme, "gap")
        flag = problem.workspace.get(("flag", id(scheme)))
        if flag is None or flag.shape != g.shape:
            flag = problem.workspace[("flag", id(scheme))] = np.empty(g.shape, dtype=np.bool_)
        rows = g.shape[0]
        row_max = np.empty(rows)
        row_count = np.empty(rows)
        ind = scheme.indicator.params
        blocks = min(rows, BLOCKS_PER_THREAD * _threads()) if parallel else 1
        first = specialize(_af_pass, parallel=parallel, H=h, GRAD=grad, DISS=diss)
        first(w, wi, c, g.x0, g.y0, g.dx, g.dy, plo, phi, qlo, qhi,
              scheme.monotone_scheme.params.dissipation == "local", float(dt),
              ind.kappa * Weno2D._h(g), ind.threshold, blocks, out, gap, flag, row_max,
              row_count)
        eps_dt, eps = scheme.switch(row_max.max(), dt)
        specialize(_af_combine, parallel=parallel,
                   FILTER=scheme.filter_function.kernel())(gap, flag, eps_dt, out)
        return out, eps, row_count.sum()


def _threads():
    import numba

    return numba.get_num_threads()


def _indicator_ghosts(indicator, v, problem, t, w):
    """The indicator's twice-padded v: ``w`` itself unless its ghost cells differ.

    The indicator pads with the problem's boundary condition at t = 0; only Dirichlet
    data given as a function of time give other ghost values than the schemes' at t.
    """
    bc = problem.bc
    if bc.kind == "dirichlet" and callable(bc.values) and t != 0.0:
        return BoundaryCondition.parse(bc).pad(v, indicator.ghost, problem.grid)
    return w


def fused_step_for(scheme):
    """A FusedAdaptiveFiltered for ``scheme`` when its parts are the covered ones, else None."""
    monotone = scheme.monotone_scheme
    covered = (type(monotone) is LocalLaxFriedrichs
               and monotone.params.time_integrator == "euler"
               and type(scheme.high_order_scheme) is LaxWendroff
               and type(scheme.indicator) is Weno2D
               and scheme.indicator.ghost == 2)
    return FusedAdaptiveFiltered(scheme) if covered else None
