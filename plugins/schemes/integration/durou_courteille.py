"""Jacobi iterations for free-boundary normal integration (Durou-Courteille).

Durou and Courteille discretise the natural boundary condition of the least-squares
functional on any domain, so no depth has to be given on the boundary; the system is
that of ``poisson`` (the trapezoidal edge functional of :mod:`.dct` on the mask's own
edges), relaxed by Jacobi sweeps (the kernel of :mod:`.horn_brooks` with no pixel held).
On the bipartite 4-neighbour graph plain Jacobi has the eigenvalue -1 once no pixel is
held (the checkerboard mode never decays), so the sweeps are damped by ``omega < 1``.
This is the slow reference of the Durou talk ("CPU = 8 s" where the DCT takes none);
``poisson`` solves the same system by AMG-CG.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from hjvision.lazy import lazy_module
from hjvision.plugin import Integrator, Params
from hjvision.plugins.schemes.integration import IntegrationResult
from hjvision.plugins.schemes.integration.dct import check_gradients, edge_divergence
from hjvision.plugins.schemes.integration.horn_brooks import jacobi

ndimage = lazy_module("scipy.ndimage")


class DurouCourteille(Integrator):
    """Damped Jacobi iterations with the free (natural) boundary, any mask.

    Converges to the ``poisson`` solution; each 4-connected component gets zero mean.

    References
    ----------
    .. [1] J.-D. Durou, F. Courteille, "Integration of a normal field without boundary
       condition", ICCV Workshop on Photometric Analysis for Computer Vision (PACV)
       (2007).
    .. [2] Y. Queau, J.-D. Durou, J.-F. Aujol, "Normal integration: a survey", Journal of
       Mathematical Imaging and Vision 60(4) (2018) 576-593.
       doi:10.1007/s10851-017-0773-x

    Examples
    --------
    >>> import numpy as np
    >>> from hjvision.grid import Grid
    >>> grid = Grid.from_bounds((16, 16))
    >>> X, Y = grid.mesh()
    >>> out = DurouCourteille(tol=1e-13).integrate(2 * X, 0 * X, np.ones((16, 16), bool), grid)
    >>> bool(np.allclose(out.depth, X**2 - (X**2).mean()))
    True
    """

    name = "durou_courteille"
    summary = "Damped Jacobi iterations with the free boundary (Durou-Courteille), any mask"
    references = (
        "J.-D. Durou, F. Courteille, \"Integration of a normal field without boundary "
        "condition\", ICCV Workshop on Photometric Analysis for Computer Vision "
        "(PACV) (2007).",
        "Y. Queau, J.-D. Durou, J.-F. Aujol, \"Normal integration: a survey\", Journal "
        "of Mathematical Imaging and Vision 60(4) (2018) 576-593. "
        "doi:10.1007/s10851-017-0773-x",
    )

    class Params(Params):
        omega: float = Field(0.9, gt=0.0, lt=1.0, description="Damping of the Jacobi "
                             "update (below 1: the undamped sweep does not converge "
                             "without a held pixel).")
        tol: float = Field(1e-8, gt=0, lt=1, description="Stop when the estimated "
                           "remaining error is below tol times the depth range.")
        maxiter: int = Field(1_000_000, ge=1, le=100_000_000, description="Cap on Jacobi "
                             "sweeps.")

    def integrate(self, p, q, mask, grid) -> IntegrationResult:
        """Depth z, zero mean on each component of the mask, NaN outside.

        Returns
        -------
        IntegrationResult
            ``info``: ``solver``, ``sweeps``, ``estimated_error``, ``unknowns``.
        """
        p, q, mask = check_gradients(p, q, mask, grid)
        rhs = np.empty_like(p)
        edge_divergence(p, q, mask, grid.dx, grid.dy, True, rhs)
        z = np.zeros_like(p)
        sweeps, estimate, _ = jacobi(z, rhs, mask, np.zeros_like(mask), self.params.omega,
                                     self.params.tol, self.params.maxiter)
        labels, n = ndimage.label(mask)
        means = ndimage.mean(z, labels, np.arange(1, n + 1))
        z[mask] -= np.asarray(means)[labels[mask] - 1]
        z[~mask] = np.nan
        return IntegrationResult(z, {"solver": "durou_courteille", "sweeps": int(sweeps),
                                     "estimated_error": float(estimate),
                                     "unknowns": int(mask.sum())})
