"""The generalized bas-relief (GBR) left by integrability, resolved by an albedo prior.

A pseudo-normal field ``b`` (n, 3) that satisfies integrability is the true ``rho N`` up
to ``G(mu, nu, lambda): b -> (b1 + mu b3, b2 + nu b3, lambda b3)`` (Belhumeur et al.
1999) and one global scale. Each prior scores the albedo ``rho = |G b|`` of a candidate:

- ``variance``: the squared coefficient of variation of rho (uniform albedo);
- ``entropy``: the entropy of the distribution of rho / mean(rho), a histogram on
  [0, 3] by linear binning smoothed by a Gaussian kernel of one bin (a Parzen estimate,
  Alldrin et al. 2007): the albedo takes few values;
- ``tv``: the mean absolute difference of log rho between the pixels 4 apart along rows
  and columns (an anisotropic total variation; piecewise-constant albedo, after Queau et
  al. 2015). The log makes an albedo edge cost the same under every GBR (the GBR
  multiplies rho by a factor smooth across it); pairs 4 apart rather than neighbours
  see the smooth distortion of a wrong GBR 4x larger beside the same noise (noisy
  sphere, uniform albedo: 0.80 degrees with neighbours, 0.47 with pairs 4 apart).

The search: ``b`` is first put in a canonical GBR representative (``b1, b2``
uncorrelated with ``b3``, rms slope ``|b_xy| / b3`` of 1), so that one fixed coarse grid
over (mu, nu, log lambda) suits every scene; the best grid points are refined by
Nelder-Mead. Lambda > 0 throughout: the convex/concave flip (lambda < 0, equivalently
``(b1, b2) -> -(b1, b2)``) leaves every albedo unchanged and is chosen separately
(:func:`orientation_statistic`).

References
----------
.. [1] N. G. Alldrin, S. P. Mallick, D. J. Kriegman, "Resolving the generalized
   bas-relief ambiguity by entropy minimization", IEEE Conference on Computer Vision and
   Pattern Recognition (2007).
.. [2] Y. Queau, F. Lauze, J.-D. Durou, "Solving uncalibrated photometric stereo using
   total variation", Journal of Mathematical Imaging and Vision 52 (2015) 87-107.
   doi:10.1007/s10851-014-0512-5
"""

from __future__ import annotations

import numpy as np

# Coarse grid in the canonical frame: offsets of the mean slope, log-spaced relief scales.
_OFFSETS = np.linspace(-1.5, 1.5, 9)
_LOG_SCALES = np.log(2.0) * np.linspace(-3.0, 3.0, 13)
_CHUNK_VALUES = 4_000_000  # candidates x pixels evaluated at once (memory bound)


def apply(b, mu, nu, lam):
    """``G(mu, nu, lambda) b`` for (n, 3) ``b``."""
    return np.stack([b[:, 0] + mu * b[:, 2], b[:, 1] + nu * b[:, 2], lam * b[:, 2]], axis=1)


def compose(outer, inner):
    """Parameters of ``G(outer) G(inner)`` (the group law)."""
    mu, nu, lam = inner
    a, c, g = outer
    return (mu + a * lam, nu + c * lam, g * lam)


def canonical(b):
    """Parameters (mu, nu, lambda) of the canonical representative ``G b``."""
    b3 = b[:, 2]
    w = float(b3 @ b3)
    mu, nu = -float(b[:, 0] @ b3) / w, -float(b[:, 1] @ b3) / w
    xy = b[:, :2] + np.outer(b3, (mu, nu))
    lam = np.sqrt(np.sum(xy * xy) / w)
    return mu, nu, float(lam)


def quadratic(b):
    """(4, n) ``|b_xy|^2, b1 b3, b2 b3, b3^2``: rho^2 of every GBR is linear in them."""
    b1, b2, b3 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([b1 * b1 + b2 * b2, b1 * b3, b2 * b3, b3 * b3])


def _albedos(q, x):
    """rho (m, n) of the candidates x (m, 3) = (mu, nu, log lambda), from ``quadratic``:
    ``rho^2 = |b_xy|^2 + 2 mu b1 b3 + 2 nu b2 b3 + (mu^2 + nu^2 + lambda^2) b3^2``."""
    mu, nu, lam2 = x[:, 0], x[:, 1], np.exp(2.0 * x[:, 2])
    c = np.stack([np.ones_like(mu), 2.0 * mu, 2.0 * nu, mu * mu + nu * nu + lam2], axis=1)
    return np.sqrt(np.maximum(c @ q, 0.0))


class Prior:
    """Scores of candidate GBRs; ``pairs`` (two index arrays) for ``tv``."""

    def __init__(self, kind, bins=64, pairs=None):
        self.kind, self.bins, self.pairs = kind, bins, pairs
        if kind == "entropy":
            centres = np.arange(bins)
            self.kernel = np.exp(-0.5 * (centres[:, None] - centres[None]) ** 2)

    def __call__(self, rho):
        """One score per row of rho (m, n)."""
        r = rho / np.mean(rho, axis=1, keepdims=True)
        if self.kind == "variance":
            return np.var(r, axis=1)
        if self.kind == "tv":
            i, j = self.pairs
            logs = np.log(np.maximum(rho, 1e-300))
            return np.mean(np.abs(logs[:, i] - logs[:, j]), axis=1)
        return self._entropy(r)

    def _entropy(self, r):
        m, n = r.shape
        bins = self.bins
        t = np.clip(r * (bins / 3.0) - 0.5, 0.0, bins - 1.0)
        low = np.minimum(t.astype(np.intp), bins - 2)
        frac = t - low
        offset = (np.arange(m) * bins)[:, None]
        hist = (np.bincount((low + offset).ravel(), (1.0 - frac).ravel(), m * bins)
                + np.bincount((low + 1 + offset).ravel(), frac.ravel(), m * bins))
        p = hist.reshape(m, bins) @ self.kernel
        p /= p.sum(axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = np.where(p > 0, p * np.log(p), 0.0)
        return -terms.sum(axis=1)

    def scores(self, q, x):
        """Scores of the candidates x (m, 3) on ``quadratic(b)``, in chunks bounded in
        memory."""
        step = max(1, _CHUNK_VALUES // max(q.shape[1], 1))
        return np.concatenate([self(_albedos(q, x[s:s + step]))
                               for s in range(0, len(x), step)])


def _subset(prior, q, limit):
    """The prior and ``quadratic`` values on at most ``limit`` pixels (a regular stride in
    raster order; for ``tv`` the pixels of a stride of the neighbour pairs)."""
    if prior.kind != "tv":
        return prior, q[:, ::-(-q.shape[1] // limit)]
    i, j = prior.pairs
    stride = -(-2 * len(i) // limit)
    i, j = i[::stride], j[::stride]
    count = np.arange(len(i))
    return (Prior("tv", pairs=(count, count + len(i))),
            q[:, np.concatenate([i, j])])


def resolve(b, prior, coarse_prior=None, starts=3, callback=None, grid_pixels=4096,
            pixels=65536):
    """GBR parameters (mu, nu, lambda > 0) minimising the prior on ``G b``, and its
    value; the ``starts`` best points of the grid, scored by ``coarse_prior`` (default
    ``prior``) on at most ``grid_pixels`` pixels, are refined on at most ``pixels``."""
    from scipy import optimize

    base = canonical(b)
    q = quadratic(apply(b, *base))
    grid = np.stack(np.meshgrid(_OFFSETS, _OFFSETS, _LOG_SCALES, indexing="ij"),
                    -1).reshape(-1, 3)
    coarse = _subset(coarse_prior or prior, q, grid_pixels)
    coarse = coarse[0].scores(coarse[1], grid)
    prior, q = _subset(prior, q, pixels)
    order = np.argsort(coarse)[:starts]
    h = np.array([_OFFSETS[1] - _OFFSETS[0], _OFFSETS[1] - _OFFSETS[0],
                  _LOG_SCALES[1] - _LOG_SCALES[0]])
    best = None
    for x0 in grid[order]:
        simplex = np.vstack([x0, x0 + np.diag(h)])
        found = optimize.minimize(lambda x: float(prior(_albedos(q, x[None]))[0]), x0,
                                  method="Nelder-Mead",
                                  options={"xatol": 1e-6, "fatol": 1e-13, "maxiter": 3000,
                                           "initial_simplex": simplex})
        if callback is not None:
            callback(found)
        if best is None or found.fun < best.fun:
            best = found
    a, c, g = best.x[0], best.x[1], np.exp(best.x[2])
    mu, nu, lam = compose((a, c, g), base)
    return (float(mu), float(nu), float(lam)), float(best.fun)


def orientation_statistic(b, mask):
    """``sum grad u . (x - c)`` over the pixels (c the centroid, y up, unit pixels).

    Negative when the surface rises toward the centroid: for a mask with an incircle
    centred at its centroid (a disc, a square) it is ``-2 area (mean height - mean
    boundary height)``. It is invariant under the GBR's added plane (mu, nu), scaled by
    lambda > 0 and changes sign under the convex/concave flip.
    """
    rows, cols = np.nonzero(mask)
    x, y = cols - cols.mean(), -(rows - rows.mean())
    b3 = np.maximum(b[:, 2], 1e-3 * np.max(np.abs(b[:, 2])))
    return float(np.sum(-(b[:, 0] * x + b[:, 1] * y) / b3))


def neighbour_pairs(mask, distances=(1,)):
    """Index pairs (into the raster order of the mask pixels) of the pixels ``d`` apart
    along a row or a column, for each ``d`` of ``distances``."""
    index = np.full(mask.shape, -1)
    index[mask] = np.arange(np.count_nonzero(mask))
    first, second = [], []
    for d in distances:
        right = mask[:, :-d] & mask[:, d:]
        down = mask[:-d] & mask[d:]
        first += [index[:, :-d][right], index[:-d][down]]
        second += [index[:, d:][right], index[d:][down]]
    return np.concatenate(first), np.concatenate(second)


def block_means(b, mask, size):
    """Means of (n, 3) ``b`` over the size x size blocks wholly inside the mask, and the
    mask of those blocks."""
    if size == 1:
        return b, mask
    ny, nx = (mask.shape[0] // size) * size, (mask.shape[1] // size) * size
    grid = np.zeros(mask.shape + (3,))
    grid[mask] = b
    shape = (ny // size, size, nx // size, size)
    full = mask[:ny, :nx].reshape(shape).all(axis=(1, 3))
    means = grid[:ny, :nx].reshape(shape + (3,)).mean(axis=(1, 3))
    return means[full], full
