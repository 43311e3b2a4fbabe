"""Normal integration on the full rectangle by the discrete cosine transform (Simchony).

The depth z minimises the discrete least-squares functional

    E(z) = sum over grid edges (z[b] - z[a] - g[a, b])^2,

where the edge increment g is the trapezoidal integral of the gradient along the edge:
``g = dx (p[a] + p[b]) / 2`` between horizontal neighbours and ``g = -dy (q[a] + q[b]) / 2``
between vertical ones (rows run down, y up, so z[i + 1, j] - z[i, j] = -dy q). Its normal
equations ``L z = D^T g`` hold the graph Laplacian of the grid with the natural (Neumann)
boundary condition, which the orthonormal DCT-II diagonalises with eigenvalues
``(2 - 2 cos(pi k / ny)) + (2 - 2 cos(pi l / nx))``. For an exact gradient field the
increments are exact up to O(h^3) per edge, so the depth is second-order accurate.

The transform needs the whole rectangle: outside the mask the gradient is taken as zero
(a flat ground), which bends a non-rectangular object toward that ground. Use
``poisson`` to integrate on the mask itself.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from hjvision.errors import InputError
from hjvision.kernels import jit
from hjvision.lazy import lazy_module
from hjvision.plugin import Integrator, Params
from hjvision.plugins.schemes.integration import IntegrationResult

fft = lazy_module("scipy.fft")


@jit
def edge_divergence(p, q, mask, hx, hy, inside_only, out):
    """``out = D^T g``: the trapezoidal edge increments g summed into the nodes.

    ``inside_only`` keeps the edges whose two ends are in the mask (integration on the
    mask); otherwise every edge of the rectangle counts, with a zero gradient outside.
    """
    ny, nx = p.shape
    for i in range(ny):
        for j in range(nx):
            out[i, j] = 0.0
    for i in range(ny):
        for j in range(nx):
            a = mask[i, j]
            pa = p[i, j] if a else 0.0
            qa = q[i, j] if a else 0.0
            if j + 1 < nx:
                b = mask[i, j + 1]
                if a and b or not inside_only:
                    g = 0.5 * hx * (pa + (p[i, j + 1] if b else 0.0))
                    out[i, j] -= g
                    out[i, j + 1] += g
            if i + 1 < ny:
                b = mask[i + 1, j]
                if a and b or not inside_only:
                    g = -0.5 * hy * (qa + (q[i + 1, j] if b else 0.0))
                    out[i, j] -= g
                    out[i + 1, j] += g


@jit
def _divide_by_eigenvalues(spectrum, lam_rows, lam_cols):
    ny, nx = spectrum.shape
    for i in range(ny):
        for j in range(nx):
            d = lam_rows[i] + lam_cols[j]
            # The constant mode is the free offset of the solution.
            spectrum[i, j] = spectrum[i, j] / d if d > 0.0 else 0.0


@jit
def _mask_and_centre(z, mask):
    ny, nx = z.shape
    total = 0.0
    count = 0
    for i in range(ny):
        for j in range(nx):
            if mask[i, j]:
                total += z[i, j]
                count += 1
    mean = total / max(count, 1)
    for i in range(ny):
        for j in range(nx):
            z[i, j] = z[i, j] - mean if mask[i, j] else np.nan


def check_gradients(p, q, mask, grid):
    """Validated float64 ``p``, ``q`` and boolean ``mask`` of the grid's shape."""
    p = np.ascontiguousarray(p, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    mask = np.ascontiguousarray(mask, dtype=bool)
    for a, what in ((p, "p"), (q, "q"), (mask, "mask")):
        if a.ndim != 2:
            raise InputError(f"{what} must be a 2D array, got shape {a.shape}")
        grid.check_array(a, what)
    if not mask.any():
        raise InputError("the integration mask is empty", hint="give a mask with at least one "
                         "True pixel")
    bad = mask & ~(np.isfinite(p) & np.isfinite(q))
    if bad.any():
        raise InputError(f"{int(bad.sum())} pixels of the mask have a non-finite gradient",
                         hint="leave them out of the mask (the integrate step does so and "
                              "warns)")
    return p, q, mask


def laplacian_eigenvalues(n: int) -> np.ndarray:
    """Eigenvalues 2 - 2 cos(pi k / n) of the 1D Neumann path Laplacian (DCT-II basis)."""
    return 2.0 - 2.0 * np.cos(np.pi * np.arange(n) / n)


class DCT(Integrator):
    """Least-squares integration on the full rectangle, solved by a DCT (Simchony et al.).

    Exact for quadratic surfaces, second order for smooth ones on a rectangular domain.
    On a non-rectangular mask the gradient outside is taken as zero, which distorts the
    object; ``poisson`` integrates on the mask itself.

    References
    ----------
    .. [1] T. Simchony, R. Chellappa, M. Shao, "Direct analytical methods for solving
       Poisson equations in computer vision problems", IEEE Transactions on Pattern
       Analysis and Machine Intelligence 12(5) (1990) 435-446. doi:10.1109/34.55103
    .. [2] Y. Queau, J.-D. Durou, J.-F. Aujol, "Normal integration: a survey", Journal of
       Mathematical Imaging and Vision 60(4) (2018) 576-593.
       doi:10.1007/s10851-017-0773-x

    Examples
    --------
    >>> import numpy as np
    >>> from hjvision.grid import Grid
    >>> grid = Grid.from_bounds((64, 64))
    >>> X, Y = grid.mesh()
    >>> z = DCT().integrate(2 * X, np.zeros_like(X), np.ones(grid.shape, bool), grid).depth
    >>> bool(np.allclose(z, X**2 - (X**2).mean()))
    True
    """

    name = "dct"
    summary = "Least-squares normal integration on the full rectangle by DCT (Neumann boundary)"
    references = (
        "T. Simchony, R. Chellappa, M. Shao, \"Direct analytical methods for solving "
        "Poisson equations in computer vision problems\", IEEE Transactions on Pattern "
        "Analysis and Machine Intelligence 12(5) (1990) 435-446. doi:10.1109/34.55103",
        "Y. Queau, J.-D. Durou, J.-F. Aujol, \"Normal integration: a survey\", Journal "
        "of Mathematical Imaging and Vision 60(4) (2018) 576-593. "
        "doi:10.1007/s10851-017-0773-x",
    )

    class Params(Params):
        threads: int = Field(0, ge=0, le=1024,
                             description="Threads of scipy.fft; 0 uses every core.")

    def integrate(self, p, q, mask, grid) -> IntegrationResult:
        """Depth z (H, W) with mean 0 over the mask and NaN outside it.

        Parameters
        ----------
        p, q : (H, W) arrays
            dz/dx and dz/dy in physical units (y up; values outside the mask are ignored).
        mask : (H, W) bool
            The object; outside it the gradient is taken as zero.
        grid : Grid

        Returns
        -------
        IntegrationResult
            z as ``depth``; ``info``: ``solver`` ("dct") and ``unknowns`` (mask pixels).
        """
        p, q, mask = check_gradients(p, q, mask, grid)
        workers = self.params.threads or -1
        rhs = np.empty_like(p)
        edge_divergence(p, q, mask, grid.dx, grid.dy, False, rhs)
        spectrum = fft.dctn(rhs, type=2, norm="ortho", overwrite_x=True, workers=workers)
        ny, nx = grid.shape
        # D^T D is the positive graph Laplacian; the sign follows from L z = D^T g.
        _divide_by_eigenvalues(spectrum, laplacian_eigenvalues(ny), laplacian_eigenvalues(nx))
        z = fft.idctn(spectrum, type=2, norm="ortho", overwrite_x=True, workers=workers)
        _mask_and_centre(z, mask)
        return IntegrationResult(z, {"solver": "dct", "unknowns": int(np.count_nonzero(mask))})
