"""Photometric stereo with two images and a known albedo (PS2).

With the albedo rho known, Lambert's law gives per pixel two linear equations on the
unit normal, ``s_1 . N = I_1 / rho`` and ``s_2 . N = I_2 / rho``: the normal is
``N0 + t c`` with N0 in the plane of the two lights, c their unit cross product and
``t = +-sqrt(1 - |N0|^2)``, two candidates mirrored through the plane of the lights
(Durou's PS2; Mecca-Falcone prove that the integrability of the normal field removes
the ambiguity). The true sign of t changes only where t = 0, the curve where the
normal lies in the plane of the lights, so it is constant on each connected piece of
the mask where |t| is not small: choosing the normal field is choosing one sign per
piece. The pieces are few (one curve of t = 0 crosses a smooth object a few times), so
every sign pattern of the largest ``max_exhaustive`` pieces is tried and the one whose
normal field has the least integrability energy ``sum |p_y - q_x|`` (the L1 norm of
the curl of the gradient, as in the annealing of Durou's talk) is kept: the global
minimum over labelings constant on the pieces, found in 2^R evaluations instead of a
random search over all 2^(pixels) labelings. The remaining pieces are then decided one
at a time (largest first, flipped while that lowers the energy), and the pixels of the
degenerate band take the candidate nearest to the mean gradient of their decided
neighbours, layer by layer.

With three or more images there is no ambiguity and the method is Woodham's least
squares (the known albedo is not needed: the result's albedo is the estimated one).
"""

from __future__ import annotations

import itertools

import numpy as np
from pydantic import Field

from hjvision.errors import InputError
from hjvision.lazy import lazy_module
from hjvision.plugin import Params, PhotometricStereoSolver
from hjvision.plugins.schemes.photometric_stereo import PhotometricStereoResult

ndimage = lazy_module("scipy.ndimage")


class TwoImages(PhotometricStereoSolver):
    """Normals from two images and a known albedo: two candidates per pixel, the sign
    pattern of least integrability energy (three or more images: least squares).

    References
    ----------
    .. [1] R. Mecca, M. Falcone, "Uniqueness and approximation of a photometric
       shape-from-shading model", SIAM Journal on Imaging Sciences 6(1) (2013) 616-659.
    .. [2] R. J. Woodham, "Photometric method for determining surface orientation from
       multiple images", Optical Engineering 19(1) (1980) 139-144.
       doi:10.1117/12.7972479

    Examples
    --------
    Both candidates of every pixel reproduce the two images (a plane is the one
    surface whose mirrored normal field is integrable too: there the sign is free):

    >>> import numpy as np
    >>> lights = np.array([[0.3, 0.0, 0.95], [0.0, 0.3, 0.95]])
    >>> n = np.array([0.2, 0.1, 1.0]) / np.linalg.norm([0.2, 0.1, 1.0])
    >>> images = 0.5 * (lights @ n)[:, None, None] * np.ones((2, 5, 6))
    >>> r = TwoImages(albedo=0.5).solve(images, lights, np.ones((5, 6), bool))
    >>> bool(np.allclose(0.5 * np.einsum("hwc,kc->khw", r.normals, lights), images))
    True
    """

    name = "two_images"
    summary = "Two images and a known albedo (PS2): the candidate normals of least curl"
    references = (
        "R. Mecca, M. Falcone, \"Uniqueness and approximation of a photometric "
        "shape-from-shading model\", SIAM Journal on Imaging Sciences 6(1) (2013) 616-659",
        "R. J. Woodham, \"Photometric method for determining surface orientation from "
        "multiple images\", Optical Engineering 19(1) (1980) 139-144. "
        "doi:10.1117/12.7972479",
    )
    min_images = 2

    class Params(Params):
        albedo: float = Field(1.0, gt=0.0, le=1.0, description="The known albedo rho "
                              "(uniform), times the light intensity scale.")
        degenerate: float = Field(0.15, gt=0.0, lt=1.0, description="|t| below this "
                                  "(the two candidates within about 2 |t| radians) is the "
                                  "band where the sign may change.")
        min_piece: int = Field(8, ge=1, description="Pieces smaller than this many pixels "
                               "are left out of the exhaustive search (and decided one at "
                               "a time after it).")
        window: int = Field(5, ge=1, le=64, description="The gradients are averaged over "
                            "window x window pixels before the curl (1: none), so that "
                            "image noise does not decide the signs.")
        max_exhaustive: int = Field(12, ge=1, le=20, description="Sign patterns of at most "
                                    "this many pieces are searched exhaustively.")

    def solve(self, images, lights, mask) -> PhotometricStereoResult:
        images = np.asarray(images, dtype=np.float64)
        lights = np.asarray(lights, dtype=np.float64)
        mask = np.asarray(mask, dtype=bool)
        if images.ndim != 3 or len(images) < 2:
            raise InputError(f"two_images needs (k, H, W) images with k >= 2, got shape "
                             f"{images.shape}", hint="stack one image per light")
        if lights.shape != (len(images), 3):
            raise InputError(f"lights must be ({len(images)}, 3), got {lights.shape}",
                             hint="one direction per image")
        if mask.shape != images.shape[1:]:
            raise InputError(f"mask has shape {mask.shape}, the images {images.shape[1:]}",
                             hint="give a mask of the image size")
        if len(images) >= 3:
            from hjvision.plugins.schemes.photometric_stereo.least_squares import LeastSquares

            result = LeastSquares().solve(images, lights, mask)
            result.diagnostics["method"] = "least_squares"
            return result
        return self._solve_two(images, lights, mask)

    def _solve_two(self, images, lights, mask):
        p = self.params
        s1, s2 = lights
        cross = np.cross(s1, s2)
        if np.linalg.norm(cross) < 1e-9 * np.linalg.norm(s1) * np.linalg.norm(s2):
            raise InputError("the two light directions are parallel: one equation per pixel",
                             hint="use two lights in different directions")
        c = cross / np.linalg.norm(cross)
        gram = np.array([[s1 @ s1, s1 @ s2], [s1 @ s2, s2 @ s2]])
        lit = mask & (images > 0).all(axis=0) & np.isfinite(images).all(axis=0)
        ab = np.einsum("ij,jhw->ihw", np.linalg.inv(gram), images / p.albedo)
        n0 = ab[0][..., None] * s1 + ab[1][..., None] * s2
        t2 = 1.0 - np.einsum("...i,...i->...", n0, n0)
        clamped = int(np.count_nonzero(lit & (t2 < 0)))
        t = np.sqrt(np.maximum(t2, 0.0))
        plus, minus = n0 + t[..., None] * c, n0 - t[..., None] * c
        # a candidate that faces away from the camera is not seen
        ok_p, ok_m = plus[..., 2] > 0, minus[..., 2] > 0
        solvable = lit & (ok_p | ok_m)
        forced = solvable & (ok_p != ok_m)
        free = solvable & ~forced & (t >= p.degenerate)
        labels, count = _pieces(plus, minus, free)
        sizes = np.bincount(labels.ravel(), minlength=count + 1)[1:]
        order = np.argsort(sizes)[::-1]
        big = [int(r) + 1 for r in order if sizes[r] >= p.min_piece]
        searched = big[:p.max_exhaustive]
        sign = np.zeros(mask.shape)  # +1 plus, -1 minus, 0 undecided
        sign[forced] = np.where(ok_p, 1.0, -1.0)[forced]
        best, best_energy = None, np.inf
        for pattern in itertools.product((1.0, -1.0), repeat=len(searched)):
            trial = sign.copy()
            for r, s in zip(searched, pattern, strict=True):
                trial[labels == r] = s
            energy = _curl_energy(_choose(plus, minus, trial), trial != 0, p.window)
            if energy < best_energy:
                best, best_energy = trial, energy
        sign = best
        # the other pieces one at a time, each flipped while that lowers the energy
        rest = [r for r in range(1, count + 1) if r not in searched]
        if rest:
            sign, best_energy = _greedy(plus, minus, sign, labels, rest, p.window)
        undecided = solvable & (sign == 0)
        sign = _follow_neighbours(plus, minus, sign, undecided)
        normals = _choose(plus, minus, sign)
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
        normals[~solvable] = np.nan
        albedo = np.where(solvable, p.albedo, np.nan)
        diagnostics = {"method": "two_images", "pixels": int(mask.sum()),
                       "unsolved_pixels": int(np.count_nonzero(mask & ~solvable)),
                       "pieces": len(searched), "small_pieces": len(big) - len(searched)
                       + int(count - len(big)), "clamped_pixels": clamped,
                       "forced_pixels": int(forced.sum()),
                       "integrability_energy": float(best_energy)}
        return PhotometricStereoResult(normals, albedo, diagnostics)


def _greedy(plus, minus, sign, labels, pieces, window):
    """Largest pieces first: each takes the sign of lower energy, given the others;
    passes repeat until no piece changes."""
    sign = sign.copy()
    for r in pieces:  # decided before they are compared
        sign[labels == r] = 1.0
    energy = _curl_energy(_choose(plus, minus, sign), sign != 0, window)
    for _ in range(10):
        changed = False
        for r in pieces:
            trial = sign.copy()
            trial[labels == r] *= -1.0
            e = _curl_energy(_choose(plus, minus, trial), trial != 0, window)
            if e < energy:
                sign, energy, changed = trial, e, True
        if not changed:
            break
    return sign, energy


def _pieces(plus, minus, free, ratio=0.1):
    """Connected pieces of ``free`` pixels through the neighbour pairs whose candidates
    continue with the same sign: ``|N+_a - N+_b|^2 + |N-_a - N-_b|^2`` below ``ratio``
    times the crossed pairing. Across the curve where the true sign flips, the crossed
    pairing is the continuous one, so the pieces split there even where no pixel falls
    in the degenerate band. Returns (labels 1..count, 0 elsewhere; count)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    ny, nx = free.shape
    index = np.arange(ny * nx).reshape(ny, nx)
    rows, cols = [], []
    for a, b in (((slice(None), slice(0, -1)), (slice(None), slice(1, None))),
                 ((slice(0, -1), slice(None)), (slice(1, None), slice(None)))):
        same = (np.sum((plus[a] - plus[b]) ** 2, -1) + np.sum((minus[a] - minus[b]) ** 2, -1))
        crossed = (np.sum((plus[a] - minus[b]) ** 2, -1)
                   + np.sum((minus[a] - plus[b]) ** 2, -1))
        link = free[a] & free[b] & (same < ratio * crossed)
        rows.append(index[a][link])
        cols.append(index[b][link])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(ny * nx, ny * nx))
    _, component = connected_components(graph, directed=False)
    component = component.reshape(ny, nx)
    # number the components of free pixels 1..count
    ids, labels = np.unique(component[free], return_inverse=True)
    out = np.zeros((ny, nx), np.int64)
    out[free] = labels.ravel() + 1
    return out, len(ids)


def _choose(plus, minus, sign):
    return np.where((sign >= 0)[..., None], plus, minus)


def _gradients(normals):
    with np.errstate(divide="ignore", invalid="ignore"):
        return -normals[..., 0] / normals[..., 2], -normals[..., 1] / normals[..., 2]


def _curl_energy(normals, decided, width=1):
    """sum over the 2 x 2 cells of decided pixels of |p_y - q_x| (unit pixels, y up),
    the gradients first averaged over ``width`` x ``width`` windows of decided pixels:
    the curl of a wrongly signed piece is smooth and survives the average, the curl of
    the image noise does not (without it the noise decides the sign of whole pieces
    from noise 0.005 on)."""
    p, q = _gradients(normals)
    if width > 1:
        w = decided.astype(float)
        count = ndimage.uniform_filter(w, width, mode="constant")
        with np.errstate(invalid="ignore", divide="ignore"):
            p = ndimage.uniform_filter(np.where(decided, p, 0.0), width, mode="constant") / count
            q = ndimage.uniform_filter(np.where(decided, q, 0.0), width, mode="constant") / count
    cell = decided[:-1, :-1] & decided[:-1, 1:] & decided[1:, :-1] & decided[1:, 1:]
    p_y = 0.5 * (p[:-1, :-1] + p[:-1, 1:] - p[1:, :-1] - p[1:, 1:])
    q_x = 0.5 * (q[:-1, 1:] + q[1:, 1:] - q[:-1, :-1] - q[1:, :-1])
    return float(np.sum(np.abs(p_y - q_x)[cell]))


def _follow_neighbours(plus, minus, sign, undecided):
    """Each undecided pixel takes the candidate nearest to the mean gradient of its
    decided eight neighbours, layer by layer from the decided ones."""
    sign = sign.copy()
    todo = undecided.copy()
    pp, qp = _gradients(plus)
    pm, qm = _gradients(minus)
    kernel = np.ones((3, 3))
    while todo.any():
        decided = sign != 0
        normals = _choose(plus, minus, sign)
        p, q = _gradients(normals)
        p, q = np.where(decided, p, 0.0), np.where(decided, q, 0.0)
        count = ndimage.convolve(decided.astype(float), kernel, mode="constant")
        layer = todo & (count > 0)
        if not layer.any():
            sign[todo] = 1.0  # a piece with no decided neighbour: either sign
            break
        mp = ndimage.convolve(p, kernel, mode="constant")[layer] / count[layer]
        mq = ndimage.convolve(q, kernel, mode="constant")[layer] / count[layer]
        d_plus = (pp[layer] - mp) ** 2 + (qp[layer] - mq) ** 2
        d_minus = (pm[layer] - mp) ** 2 + (qm[layer] - mq) ** 2
        sign[layer] = np.where(d_plus <= d_minus, 1.0, -1.0)
        todo &= ~layer
    return sign
