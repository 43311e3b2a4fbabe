"""Normal integration on the full rectangle by the Fourier transform (Frankot-Chellappa).

Frankot and Chellappa project the gradient field onto the integrable fields spanned by
Fourier modes, which assumes the surface periodic. The discrete form here minimises the
edge functional of :mod:`.dct` over the periodic grid (the wrap-around edges included,
with their trapezoidal increments): its normal equations carry the periodic graph
Laplacian, diagonal in the discrete Fourier basis with eigenvalues
``(2 - 2 cos(2 pi k / ny)) + (2 - 2 cos(2 pi l / nx))``, so one real FFT forward and one
back solve it.

``boundary="periodic"`` is the original method: a surface that is not periodic gets an
error of order one near the borders (the wrap edges ask the two opposite sides to join)
that decays into the interior. ``boundary="mirror"`` integrates the even reflection of
the surface (p odd and q even across a vertical border, the reverse across a
horizontal one), periodic by construction: on twice the size in each direction, this
equals the Neumann (DCT) solution. As with ``dct``, the gradient outside the mask is
taken as zero, which distorts a non-rectangular object.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from hjvision.kernels import jit
from hjvision.lazy import lazy_module
from hjvision.plugin import Integrator, Params
from hjvision.plugins.schemes.integration import IntegrationResult
from hjvision.plugins.schemes.integration.dct import _mask_and_centre, check_gradients

fft = lazy_module("scipy.fft")


@jit
def periodic_divergence(p, q, mask, hx, hy, out):
    """``out = D^T g`` over the periodic grid, a zero gradient outside the mask."""
    ny, nx = p.shape
    for i in range(ny):
        for j in range(nx):
            out[i, j] = 0.0
    for i in range(ny):
        for j in range(nx):
            pa = p[i, j] if mask[i, j] else 0.0
            qa = q[i, j] if mask[i, j] else 0.0
            jr = j + 1 if j + 1 < nx else 0
            id_ = i + 1 if i + 1 < ny else 0
            g = 0.5 * hx * (pa + (p[i, jr] if mask[i, jr] else 0.0))
            out[i, j] -= g
            out[i, jr] += g
            g = -0.5 * hy * (qa + (q[id_, j] if mask[id_, j] else 0.0))
            out[i, j] -= g
            out[id_, j] += g


@jit
def _divide(spectrum, lam_rows, lam_cols):
    ny, nx = spectrum.shape
    for i in range(ny):
        for j in range(nx):
            d = lam_rows[i] + lam_cols[j]
            spectrum[i, j] = spectrum[i, j] / d if d > 0.0 else 0.0


def _mirror(p, q, mask):
    """Even reflection of the surface on a (2 ny, 2 nx) grid: p, q and the mask."""
    P = np.block([[p, -p[:, ::-1]], [p[::-1], -p[::-1, ::-1]]])
    Q = np.block([[q, q[:, ::-1]], [-q[::-1], -q[::-1, ::-1]]])
    M = np.block([[mask, mask[:, ::-1]], [mask[::-1], mask[::-1, ::-1]]])
    return P, Q, M


def periodic_solve(p, q, mask, dx, dy, workers=-1) -> np.ndarray:
    """Least-squares integral on the periodic grid (the free constant set to 0)."""
    ny, nx = p.shape
    rhs = np.empty_like(p)
    periodic_divergence(p, q, mask, dx, dy, rhs)
    spectrum = fft.rfft2(rhs, workers=workers)
    _divide(spectrum, 2.0 - 2.0 * np.cos(2 * np.pi * np.arange(ny) / ny),
            2.0 - 2.0 * np.cos(2 * np.pi * np.arange(nx // 2 + 1) / nx))
    return fft.irfft2(spectrum, s=(ny, nx), workers=workers)


class FrankotChellappa(Integrator):
    """Least-squares integration on the periodic rectangle by the FFT (Frankot-Chellappa).

    Exact for periodic fields and for planes (the mean gradient over the mask is
    integrated as a plane, the rest by the FFT); other non-periodic surfaces meet the
    wrap-around at the borders: use ``boundary="mirror"`` or ``dct`` for them.

    References
    ----------
    .. [1] R. T. Frankot, R. Chellappa, "A method for enforcing integrability in shape
       from shading algorithms", IEEE Transactions on Pattern Analysis and Machine
       Intelligence 10(4) (1988) 439-451. doi:10.1109/34.3909
    .. [2] Y. Queau, J.-D. Durou, J.-F. Aujol, "Normal integration: a survey", Journal of
       Mathematical Imaging and Vision 60(4) (2018) 576-593.
       doi:10.1007/s10851-017-0773-x

    Examples
    --------
    A periodic surface z = sin(2 pi x / L) is recovered to second order:

    >>> import numpy as np
    >>> from hjvision.grid import Grid
    >>> grid = Grid.pixels((8, 64))
    >>> X, Y = grid.mesh()
    >>> k = 2 * np.pi / 64
    >>> out = FrankotChellappa().integrate(k * np.cos(k * X), 0 * X, np.ones((8, 64), bool), grid)
    >>> bool(np.abs(out.depth - np.sin(k * X)).max() < 2e-3)
    True
    """

    name = "frankot_chellappa"
    summary = "Least-squares integration on the periodic rectangle by FFT (Frankot-Chellappa)"
    references = (
        "R. T. Frankot, R. Chellappa, \"A method for enforcing integrability in shape from "
        "shading algorithms\", IEEE Transactions on Pattern Analysis and Machine "
        "Intelligence 10(4) (1988) 439-451. doi:10.1109/34.3909",
        "Y. Queau, J.-D. Durou, J.-F. Aujol, \"Normal integration: a survey\", Journal "
        "of Mathematical Imaging and Vision 60(4) (2018) 576-593. "
        "doi:10.1007/s10851-017-0773-x",
    )

    class Params(Params):
        boundary: Literal["periodic", "mirror"] = Field(
            "periodic", description="periodic: the original method (the surface is "
            "assumed periodic); mirror: integrate its even reflection (the Neumann "
            "solution, at four times the transform size).")
        threads: int = Field(0, ge=0, le=1024,
                             description="Threads of scipy.fft; 0 uses every core.")

    def integrate(self, p, q, mask, grid) -> IntegrationResult:
        """Depth z with mean 0 over the mask, NaN outside it.

        Returns
        -------
        IntegrationResult
            ``info``: ``solver`` ("frankot_chellappa"), ``boundary``, ``unknowns``.
        """
        p, q, mask = check_gradients(p, q, mask, grid)
        workers = self.params.threads or -1
        ny, nx = grid.shape
        if self.params.boundary == "mirror":
            P, Q, M = _mirror(p, q, mask)
            z = np.ascontiguousarray(periodic_solve(P, Q, M, grid.dx, grid.dy,
                                                    workers)[:ny, :nx])
        else:
            # The mean gradient is the zero frequency the Fourier modes cannot carry: it
            # is integrated as a plane, the rest by the FFT (a plane is then exact).
            a, b = float(np.mean(p[mask])), float(np.mean(q[mask]))
            X, Y = grid.mesh()
            z = a * X + b * Y + periodic_solve(np.where(mask, p - a, 0.0),
                                               np.where(mask, q - b, 0.0), mask,
                                               grid.dx, grid.dy, workers)
        _mask_and_centre(z, mask)
        return IntegrationResult(z, {"solver": "frankot_chellappa",
                                     "boundary": self.params.boundary,
                                     "unknowns": int(np.count_nonzero(mask))})
