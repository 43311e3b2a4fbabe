"""Normal integration on the mask itself: a sparse Poisson system solved by AMG-CG.

The depth minimises the least-squares functional of :mod:`.dct` restricted to the edges
whose two ends lie in the mask, so no gradient outside the object is ever used and any
domain works, including one made of several pieces. The normal equations ``L z = D^T g``
carry the graph Laplacian of the mask, whose natural boundary condition is Durou and
Courteille's free boundary. L is singular with one constant per connected component
(4-connectivity); adding 1 to the diagonal at one node of each component makes it
positive definite without changing the minimiser, since the right-hand side sums to zero
on each component.

The 4-neighbour graph is bipartite: "red" pixels (i + j even) touch only "black" ones, so
the red block of L is diagonal and eliminating it is exact and cheap. Its Schur complement
on the black pixels is a 9-point operator with half the unknowns; conjugate gradients
preconditioned by an algebraic multigrid V-cycle (pyamg) solve it in a cost linear in the
number of pixels, and each red value follows from its four neighbours. Each component is
finally shifted to zero mean.
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.errors import ConvergenceWarning
from hjvision.kernels import jit
from hjvision.lazy import lazy_module
from hjvision.plugin import Integrator, Params
from hjvision.plugins.schemes.integration import IntegrationResult
from hjvision.plugins.schemes.integration.dct import check_gradients, edge_divergence

sp = lazy_module("scipy.sparse")
ndimage = lazy_module("scipy.ndimage")


@jit
def _mask_laplacian(mask, index, n):
    """CSR arrays of the graph Laplacian of the 4-neighbour graph of ``mask``.

    Columns come out sorted: ``index`` grows in raster order, so up < left < self <
    right < down. Also returns the position of each diagonal entry in ``data``.
    """
    ny, nx = mask.shape
    indptr = np.zeros(n + 1, np.int32)
    for i in range(ny):
        for j in range(nx):
            if mask[i, j]:
                k = index[i, j]
                c = 1
                c += 1 if i > 0 and mask[i - 1, j] else 0
                c += 1 if j > 0 and mask[i, j - 1] else 0
                c += 1 if j + 1 < nx and mask[i, j + 1] else 0
                c += 1 if i + 1 < ny and mask[i + 1, j] else 0
                indptr[k + 1] = c
    for k in range(n):
        indptr[k + 1] += indptr[k]
    nnz = indptr[n]
    indices = np.empty(nnz, np.int32)
    data = np.empty(nnz, np.float64)
    diag = np.empty(n, np.int64)
    for i in range(ny):
        for j in range(nx):
            if not mask[i, j]:
                continue
            k = index[i, j]
            pos = indptr[k]
            degree = 0
            if i > 0 and mask[i - 1, j]:
                indices[pos] = index[i - 1, j]
                data[pos] = -1.0
                pos += 1
                degree += 1
            if j > 0 and mask[i, j - 1]:
                indices[pos] = index[i, j - 1]
                data[pos] = -1.0
                pos += 1
                degree += 1
            d = pos
            pos += 1
            if j + 1 < nx and mask[i, j + 1]:
                indices[pos] = index[i, j + 1]
                data[pos] = -1.0
                pos += 1
                degree += 1
            if i + 1 < ny and mask[i + 1, j]:
                indices[pos] = index[i + 1, j]
                data[pos] = -1.0
                pos += 1
                degree += 1
            indices[d] = k
            data[d] = degree
            diag[k] = d
    return indptr, indices, data, diag


def mask_laplacian(mask: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """Graph Laplacian (CSR, mask pixels in raster order) and its diagonal positions."""
    mask = np.ascontiguousarray(mask, dtype=bool)
    n = int(mask.sum())
    index = np.full(mask.shape, -1, np.int64)
    index[mask] = np.arange(n)
    indptr, indices, data, diag = _mask_laplacian(mask, index, n)
    matrix = sp.csr_matrix((data, indices, indptr), shape=(n, n))
    matrix.has_sorted_indices = True
    return matrix, diag


class Poisson(Integrator):
    """Least-squares integration on any mask by AMG-preconditioned conjugate gradients.

    Second order for smooth surfaces on any domain with a smooth or pixelated boundary;
    exact (to the solver tolerance) for quadratic surfaces. Each 4-connected component of
    the mask gets zero mean depth, since the data fix no offset between them.

    The result's ``info`` holds the solver, the CG iterations (on the reduced system of
    the black pixels), the final relative residual of the full system and the number of
    components.

    References
    ----------
    .. [1] J.-D. Durou, F. Courteille, "Integration of a normal field without boundary
       condition", ICCV Workshop on Photometric Analysis for Computer Vision (PACV)
       (2007).
    .. [2] Y. Queau, J.-D. Durou, J.-F. Aujol, "Normal integration: a survey", Journal of
       Mathematical Imaging and Vision 60(4) (2018) 576-593.
       doi:10.1007/s10851-017-0773-x
    .. [3] N. Bell, L. N. Olson, J. Schroder, B. Southworth, "PyAMG: algebraic multigrid
       solvers in Python", Journal of Open Source Software 8(87) (2023) 5495.
       doi:10.21105/joss.05495

    Examples
    --------
    >>> import numpy as np
    >>> from hjvision.grid import Grid
    >>> grid = Grid.from_bounds((64, 64))
    >>> X, Y = grid.mesh()
    >>> disc = X**2 + Y**2 < 0.2
    >>> result = Poisson(tol=1e-12).integrate(2 * X, np.zeros_like(X), disc, grid)
    >>> bool(np.allclose(result.depth[disc], X[disc]**2 - (X[disc]**2).mean()))
    True
    >>> result.info["components"], result.info["unknowns"] == int(disc.sum())
    (1, True)
    """

    name = "poisson"
    summary = "Least-squares normal integration on the mask itself (sparse Poisson, AMG-CG)"
    references = (
        "J.-D. Durou, F. Courteille, \"Integration of a normal field without boundary "
        "condition\", ICCV Workshop on Photometric Analysis for Computer Vision "
        "(PACV) (2007).",
        "Y. Queau, J.-D. Durou, J.-F. Aujol, \"Normal integration: a survey\", Journal "
        "of Mathematical Imaging and Vision 60(4) (2018) 576-593. "
        "doi:10.1007/s10851-017-0773-x",
        "N. Bell, L. N. Olson, J. Schroder, B. Southworth, \"PyAMG: algebraic multigrid "
        "solvers in Python\", Journal of Open Source Software 8(87) (2023) 5495. "
        "doi:10.21105/joss.05495",
    )

    class Params(Params):
        solver: Literal["ruge_stuben", "smoothed_aggregation"] = Field(
            "ruge_stuben", description="Algebraic multigrid hierarchy used as the CG "
            "preconditioner (Ruge-Stuben sets up faster on the 5-point Laplacian).")
        tol: float = Field(1e-8, gt=0, lt=1, description="Stop CG when the residual of "
                           "the reduced (black-pixel) system is below tol times the norm "
                           "of its right-hand side.")
        maxiter: int = Field(200, ge=1, le=100_000, description="Cap on CG iterations; "
                             "reaching it issues a ConvergenceWarning.")

    def integrate(self, p, q, mask, grid) -> IntegrationResult:
        """Depth z (H, W), zero mean on each component of the mask, NaN outside it.

        Parameters
        ----------
        p, q : (H, W) arrays
            dz/dx and dz/dy in physical units (y up); only values on the mask are read.
        mask : (H, W) bool
            The domain of integration, of any shape.
        grid : Grid

        Returns
        -------
        IntegrationResult
            z as ``depth``; ``info``: ``solver`` (the AMG hierarchy), ``iterations``,
            ``relative_residual``, ``components``, ``unknowns``.
        """
        p, q, mask = check_gradients(p, q, mask, grid)
        matrix, diag = mask_laplacian(mask)
        rhs_grid = np.empty_like(p)
        edge_divergence(p, q, mask, grid.dx, grid.dy, True, rhs_grid)
        rhs = rhs_grid[mask]
        labels, components = ndimage.label(mask)
        labels = labels[mask]
        anchors = np.empty(components, np.int64)
        # Any node of a component will do as the anchor; this assignment picks one.
        anchors[labels - 1] = np.arange(labels.size)
        matrix.data[diag[anchors]] += 1.0

        rows, cols = np.nonzero(mask)
        z_mask, iterations, residual = self._solve(matrix, rhs, (rows + cols) % 2 == 0)
        counts = np.bincount(labels, minlength=components + 1)
        means = np.bincount(labels, weights=z_mask, minlength=components + 1)
        z_mask -= (means / np.maximum(counts, 1))[labels]
        z = np.full(grid.shape, np.nan)
        z[mask] = z_mask
        return IntegrationResult(z, {"solver": self.params.solver, "iterations": iterations,
                                     "relative_residual": residual,
                                     "components": int(components),
                                     "unknowns": int(rhs.size)})

    def _solve(self, matrix, rhs, red):
        """Solve ``matrix z = rhs`` by eliminating the red unknowns, then AMG-CG."""
        red_rows, black_rows = np.flatnonzero(red), np.flatnonzero(~red)
        diagonal = matrix.diagonal()
        red_diagonal = diagonal[red_rows]  # >= 1: degree, or the anchor of a lone pixel
        if black_rows.size == 0:
            return rhs / red_diagonal, 0, 0.0
        coupling = matrix[black_rows][:, red_rows]
        schur = (sp.diags(diagonal[black_rows])
                 - coupling @ sp.diags(1.0 / red_diagonal) @ coupling.T).tocsr()
        schur.sort_indices()
        red_rhs = rhs[red_rows]
        reduced_rhs = rhs[black_rows] - coupling @ (red_rhs / red_diagonal)
        black, iterations = self._solve_reduced(schur, reduced_rhs)
        z = np.empty_like(rhs)
        z[black_rows] = black
        z[red_rows] = (red_rhs - coupling.T @ black) / red_diagonal
        norm = _dot(rhs, rhs) ** 0.5
        residual = float(np.linalg.norm(rhs - matrix @ z)) / norm if norm > 0 else 0.0
        if iterations >= self.params.maxiter and residual > self.params.tol:
            warnings.warn(f"poisson: CG stopped after {iterations} iterations with "
                          f"relative residual {residual:.1e} > tol {self.params.tol:.1e}",
                          ConvergenceWarning, stacklevel=3)
        return z, iterations, residual

    def _solve_reduced(self, matrix, rhs):
        import pyamg

        # Forward/backward Gauss-Seidel keeps the V-cycle symmetric (CG needs that) at half
        # the cost of symmetric sweeps; a sparse LU on the coarsest level is exact.
        options = {"presmoother": ("gauss_seidel", {"sweep": "forward"}),
                   "postsmoother": ("gauss_seidel", {"sweep": "backward"}),
                   "max_coarse": 500, "coarse_solver": "splu"}
        if self.params.solver == "ruge_stuben":
            hierarchy = pyamg.ruge_stuben_solver(matrix, interpolation="direct", **options)
        else:
            hierarchy = pyamg.smoothed_aggregation_solver(
                matrix, B=np.ones((matrix.shape[0], 1)), improve_candidates=None,
                smooth=("jacobi", {"omega": 4.0 / 3.0}), **options)
        return _pcg(matrix, rhs, lambda r: _v_cycle(hierarchy, 0, r), self.params.tol,
                    self.params.maxiter)


def _v_cycle(hierarchy, level, b):
    """One V-cycle from a zero guess: the preconditioner M^-1 b.

    pyamg's ``aspreconditioner`` runs ``solve(maxiter=1)``, which adds two fine-level
    residuals and norms per application; this is the bare cycle on the same hierarchy.
    """
    levels = hierarchy.levels
    here = levels[level]
    if level == len(levels) - 1:
        return np.asarray(hierarchy.coarse_solver(here.A, b)).ravel()
    x = np.zeros_like(b)
    here.presmoother(here.A, x, b)
    x += here.P @ _v_cycle(hierarchy, level + 1, here.R @ (b - here.A @ x))
    here.postsmoother(here.A, x, b)
    return x


def _pcg(matrix, b, precondition, tol, maxiter):
    """Preconditioned conjugate gradients from x = 0; stops at |r| <= tol |b|.

    The reductions run in compiled loops: a multithreaded BLAS ``dot`` on a
    million-entry vector can cost more in thread wake-ups than the arithmetic.
    """
    x = np.zeros_like(b)
    bound = tol * _dot(b, b) ** 0.5
    if bound == 0.0:
        return x, 0
    r = b.copy()
    z = precondition(r)
    p = z.copy()
    rz = _dot(r, z)
    for iteration in range(1, maxiter + 1):
        ap = matrix @ p
        alpha = rz / _dot(p, ap)
        if _step(x, r, p, ap, alpha) ** 0.5 <= bound:
            return x, iteration
        z = precondition(r)
        rz_new = _dot(r, z)
        _new_direction(p, z, rz_new / rz)
        rz = rz_new
    return x, maxiter


@jit
def _dot(a, b):
    total = 0.0
    for k in range(a.size):
        total += a[k] * b[k]
    return total


@jit
def _step(x, r, p, ap, alpha):
    """x += alpha p, r -= alpha A p; returns |r|^2."""
    total = 0.0
    for k in range(x.size):
        x[k] += alpha * p[k]
        r[k] -= alpha * ap[k]
        total += r[k] * r[k]
    return total


@jit
def _new_direction(p, z, beta):
    for k in range(p.size):
        p[k] = z[k] + beta * p[k]
