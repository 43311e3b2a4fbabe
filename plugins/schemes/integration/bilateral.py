"""Bilateral normal integration (Cao et al. 2022) on the weighted-edge engine.

Each pixel has two one-sided differences per axis; the bilateral functional keeps the
one on the smooth side of a discontinuity:

    E(z) = sum_i w_i^+ (d_i^+ z - p_i)^2 + (1 - w_i^+) (d_i^- z - p_i)^2   (and in y),
    w_i^+ = sigmoid(k ((d_i^- z)^2 - (d_i^+ z)^2)),

with d^+ / d^- the forward / backward difference quotients (slopes). With the weights
fixed, E is quadratic, and every term is attached to one edge: edge (a, b) collects the
forward term of a (weight w_a^+, target h p_a) and the backward term of b (weight
1 - w_b^+, target h p_b), i.e. one weighted edge of :mod:`._edges` with weight
``c = w_a^+ + 1 - w_b^+`` and target the weighted mean of the two. Iteratively
reweighted least squares alternates the weights and the solve.

The reweighting is what costs: on a crack the cut grows by about one pixel per
reweighting from where least squares first bends, so a crack of L pixels takes about L
reweightings (128 on the 256 x 256 crack surface). Each one is therefore kept to a few
vector passes and a few CG iterations: the sparsity pattern of the normal equations is
built once and only its values are scattered per reweighting; CG starts from the
previous depth and stops at the reference implementation's loose tolerance, often
after zero to three iterations; its AMG preconditioner is kept while it works and
rebuilt (a Ruge-Stuben setup costs about one plain least-squares solve) once a solve
needs more than a few iterations, which is when the weights have moved away from those
it was built for. (The reference implementation runs Jacobi-preconditioned CG.)

For smooth surfaces every weight tends to 1/2 and the method is the trapezoidal least
squares of ``poisson`` (second order); across a discontinuity the weights go to 0 / 1
and the edge straddling it keeps only a tiny weight.
"""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.plugin import Integrator, Params
from hjvision.plugins.schemes.integration import IntegrationResult
from hjvision.plugins.schemes.integration._edges import MaskEdges, mask_edges, on_grid
from hjvision.plugins.schemes.integration.dct import check_gradients

# A solve that needs more CG iterations than this rebuilds the AMG hierarchy for the
# next one: with the hierarchy of the current weights a warm-started solve takes 0-3.
REBUILD_AFTER = 3


def _sigmoid(x, k):
    return 0.5 * (1.0 + np.tanh(0.5 * k * x))


class _Pattern:
    """The normal equations' CSR pattern, built once; per reweighting only values move.

    Entries are ordered as the concatenation ``[-c on (a, b), -c on (b, a), diagonal]``
    permuted into CSR order by ``order``; an anchor weight on one node per component
    fixes each component's free constant.
    """

    def __init__(self, edges: MaskEdges):
        import scipy.sparse as sp

        n = edges.n
        rows = np.concatenate([edges.a, edges.b, np.arange(n)])
        cols = np.concatenate([edges.b, edges.a, np.arange(n)])
        # Tag every entry with its position; CSR conversion sorts the tags into place.
        tags = sp.csr_matrix((np.arange(1.0, rows.size + 1.0), (rows, cols)), shape=(n, n))
        tags.sort_indices()
        self.order = tags.data.astype(np.int64) - 1
        self.indices, self.indptr = tags.indices, tags.indptr
        self.edges = edges
        self.anchors = np.empty(edges.components, np.int64)
        self.anchors[edges.labels - 1] = np.arange(n)

    def matrix(self, c):
        import scipy.sparse as sp

        n = self.edges.n
        diagonal = np.bincount(self.edges.a, c, n) + np.bincount(self.edges.b, c, n)
        diagonal[self.anchors] += float(np.max(c)) if c.size else 1.0
        data = np.concatenate([-c, -c, diagonal])[self.order]
        matrix = sp.csr_matrix((data, self.indices, self.indptr), shape=(n, n))
        matrix.has_sorted_indices = True
        return matrix

    def rhs(self, c, g):
        cg = c * g
        n = self.edges.n
        return np.bincount(self.edges.b, cg, n) - np.bincount(self.edges.a, cg, n)


def _hierarchy(matrix):
    import pyamg

    # Classical (Ruge-Stuben) coarsening follows the strong edges, so the coarse levels
    # keep the cuts of down-weighted edges; it also sets up in about the time of one
    # least-squares solve, which is what makes rebuilding it affordable.
    return pyamg.ruge_stuben_solver(
        matrix, interpolation="direct", presmoother=("gauss_seidel", {"sweep": "forward"}),
        postsmoother=("gauss_seidel", {"sweep": "backward"}), max_coarse=500,
        coarse_solver="splu")


class Bilateral(Integrator):
    """Discontinuity-preserving integration by bilateral one-sided weights (BiNI), IRLS.

    References
    ----------
    .. [1] X. Cao, H. Santo, B. Shi, F. Okura, Y. Matsushita, "Bilateral normal
       integration", European Conference on Computer Vision (ECCV), LNCS 13661 (2022)
       552-567.

    Examples
    --------
    >>> import numpy as np
    >>> from hjvision.grid import Grid
    >>> grid = Grid.from_bounds((30, 30))
    >>> X, Y = grid.mesh()
    >>> out = Bilateral(tol=1e-12).integrate(0 * X + 0.3, 0 * X, np.ones((30, 30), bool), grid)
    >>> bool(np.allclose(out.depth, 0.3 * X - (0.3 * X).mean()))
    True
    """

    name = "bilateral"
    summary = "Bilateral normal integration (Cao et al. 2022): one-sided sigmoid weights, IRLS"
    references = (
        "X. Cao, H. Santo, B. Shi, F. Okura, Y. Matsushita, \"Bilateral normal "
        "integration\", European Conference on Computer Vision (ECCV), LNCS 13661 (2022) "
        "552-567.",
    )

    class Params(Params):
        k: float = Field(2.0, gt=0.0, le=1e9, description="Stiffness of the sigmoid on the "
                         "difference of the squared one-sided slopes (depth per unit "
                         "length, as p and q).")
        max_iterations: int = Field(150, ge=1, le=10_000, description="Cap on reweighting "
                                    "iterations.")
        energy_tol: float = Field(1e-4, gt=0, lt=1, description="Stop when the relative "
                                  "change of the energy falls below this.")
        tol: float = Field(1e-3, gt=0, lt=1, description="Relative residual at which each "
                           "CG solve stops (as loose as the reference implementation's).")
        maxiter: int = Field(300, ge=1, le=100_000, description="Cap on CG iterations per "
                             "solve.")
        init: Literal["edge_preserving", "least_squares"] = Field(
            "edge_preserving", description="Starting depth. 'least_squares': the reference "
            "implementation's (all weights 1/2: the first solve is plain least squares), "
            "from which a crack of L pixels takes about L reweightings to open; "
            "'edge_preserving': the curl-weighted least squares of `edge_preserving` "
            "(one solve), which already holds the discontinuities, so that the "
            "reweightings only refine them (about 15 on the crack surface).")

    def integrate(self, p, q, mask, grid) -> IntegrationResult:
        """Depth z, zero mean on each component of the mask, NaN outside.

        Returns
        -------
        IntegrationResult
            ``info``: ``solver``, ``reweightings``, ``iterations`` (CG, summed over
            the reweightings), ``hierarchies`` (AMG setups), ``init_iterations`` (CG of
            the edge-preserving start, 0 for ``init="least_squares"``), ``energy``,
            ``relative_residual`` (of the last solve), ``unknowns``.
        """
        from hjvision.plugins.schemes.integration.poisson import _dot, _pcg, _v_cycle

        p, q, mask = check_gradients(p, q, mask, grid)
        edges = mask_edges(mask)
        pattern = _Pattern(edges)
        m, n = edges.horizontal, edges.n
        pm, qm = p[mask], q[mask]
        # Per edge: step h and the slope each end sees (p along x, -q down the rows).
        step = np.where(np.arange(edges.a.size) < m, grid.dx, grid.dy)
        slope_a = np.concatenate([pm[edges.a[:m]], -qm[edges.a[m:]]])
        slope_b = np.concatenate([pm[edges.b[:m]], -qm[edges.b[m:]]])
        k, tol, maxiter = self.params.k, self.params.tol, self.params.maxiter
        # Which edge is each node's forward (+) and backward (-) neighbour, per axis.
        forward = np.full((2, n), -1, np.int64)
        backward = np.full((2, n), -1, np.int64)
        axis = (np.arange(edges.a.size) >= m).astype(np.int64)
        forward[axis, edges.a] = np.arange(edges.a.size)
        backward[axis, edges.b] = np.arange(edges.a.size)
        has_forward, has_backward = forward >= 0, backward >= 0
        forward, backward = np.maximum(forward, 0), np.maximum(backward, 0)
        only_forward = has_forward & ~has_backward
        # The ends of each edge in the flattened (axis, node) weight array.
        end_a, end_b = axis * n + edges.a, axis * n + edges.b

        def weights(z):
            """The one-sided weights w^+ (2, n) of a depth and the slope of every edge."""
            d = (z[edges.b] - z[edges.a]) / step
            s_plus = np.where(has_forward, d[forward], 0.0)
            s_minus = np.where(has_backward, d[backward], 0.0)
            w = _sigmoid(s_minus**2 - s_plus**2, k)
            w[~has_forward] = 0.0
            w[only_forward] = 1.0
            return w, d

        init_iterations = 0
        if self.params.init == "edge_preserving":
            from hjvision.plugins.schemes.integration.edge_preserving import EdgePreserving

            start = EdgePreserving(tol=tol, maxiter=maxiter).integrate(p, q, mask, grid)
            z = start.depth[mask]
            init_iterations = start.info["iterations"]
            w_plus, _ = weights(z)
        else:
            z = np.zeros(n)
            w_plus = np.where(has_forward, 0.5, 0.0)
            w_plus[only_forward] = 1.0
        hierarchy, cg, builds, energy_old, energy = None, 0, 0, None, np.nan
        reweightings = 0
        for reweightings in range(1, self.params.max_iterations + 1):  # noqa: B007
            c_a = w_plus.ravel()[end_a]  # forward term of a
            c_b = 1.0 - w_plus.ravel()[end_b]  # backward term of b
            c = np.maximum(c_a + c_b, 1e-12)
            g = step * (c_a * slope_a + c_b * slope_b) / c
            matrix, rhs = pattern.matrix(c), pattern.rhs(c, g)
            residual = rhs - matrix @ z
            bound = tol * _dot(rhs, rhs) ** 0.5
            r_norm = _dot(residual, residual) ** 0.5
            if r_norm > bound:
                if hierarchy is None:
                    hierarchy, builds = _hierarchy(matrix), builds + 1
                delta, iterations = _pcg(matrix, residual,
                                         functools.partial(_v_cycle, hierarchy, 0),
                                         bound / r_norm, maxiter)
                z += delta
                cg += iterations
                if iterations > REBUILD_AFTER:
                    hierarchy = None
            w_plus, d = weights(z)
            energy = float(_dot(c_a, (d - slope_a) ** 2) + _dot(c_b, (d - slope_b) ** 2))
            if energy_old is not None and abs(energy - energy_old) <= (
                    self.params.energy_tol * max(energy_old, 1e-300)):
                break
            energy_old = energy
        final = rhs - matrix @ z
        rhs_norm = _dot(rhs, rhs) ** 0.5
        relative_residual = _dot(final, final) ** 0.5 / rhs_norm if rhs_norm > 0 else 0.0
        counts = np.bincount(edges.labels, minlength=edges.components + 1)
        means = np.bincount(edges.labels, weights=z, minlength=edges.components + 1)
        z -= (means / np.maximum(counts, 1))[edges.labels]
        return IntegrationResult(on_grid(edges, z), {
            "solver": "bilateral", "reweightings": reweightings, "iterations": cg,
            "hierarchies": builds, "init_iterations": init_iterations, "energy": energy,
            "relative_residual": float(relative_residual), "unknowns": n})
