"""Schemes for the linear transport equation b . grad u = f on a mask.

Along the characteristic direction rho = b / |b| the equation reads
d u / d rho = f / |b|, an ordinary differential equation:

- semi-Lagrangian, backward (``sl_backward``): ``u(x) = u(x + h rho) - h f / |b|``,
  the value at the foot x + h rho interpolated bilinearly (Mecca-Falcone);
- semi-Lagrangian, forward (``sl_forward``): ``u(x) = u(x - h rho) + h f / |b|``, the
  characteristic followed the other way;
- ``upwind``: one-sided differences toward the quadrant of +rho,
  ``|b1| (u[j+sj] - u) / dx + |b2| (u[i+si] - u) / dy = f``.

All three are monotone averages of neighbours plus a constant, solved by the sweeps of
:mod:`.sweep`. Information comes from the side the stencil looks at, so Dirichlet data
are needed where that side leaves the domain: the mask edge crossed by +rho (backward,
upwind) or -rho (forward). With data on the whole mask edge, as in the two-image
problem, every scheme has what it needs.

The schemes are first order: the semi-Lagrangian local error O(h^2 + dx^2) accumulates
over O(1/h) steps, the upwind difference has an O(dx) truncation error.

References
----------
.. [1] R. Mecca, M. Falcone, "Uniqueness and approximation of a photometric
   shape-from-shading model", SIAM Journal on Imaging Sciences 6(1) (2013) 616-659.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hjvision.errors import InputError
from hjvision.lazy import lazy_module
from hjvision.plugins.schemes.characteristics.stencils import select, select_passes
from hjvision.plugins.schemes.characteristics.sweep import ACTIVE, OUTSIDE, solve

ndimage = lazy_module("scipy.ndimage")

SCHEMES = ("sl_backward", "sl_forward", "upwind")
# |b| at or below this fraction of its largest value on the mask: no equation
B_ZERO = 1e-9
# weights below this are exact zeros (the foot on a grid line)
W_ZERO = 1e-13
_EIGHT = np.ones((3, 3), bool)


@dataclasses.dataclass
class TransportResult:
    """Solution of b . grad u = f and what the solve reports.

    ``u`` (H, W), NaN outside the mask; ``holes`` (H, W) bool: mask pixels without an
    equation (b = 0 or NaN) or whose stencil had no usable neighbours, filled from their
    neighbours after the solve; ``sweeps``, ``converged``, ``changes`` of the sweeps.
    """

    u: np.ndarray
    holes: np.ndarray
    sweeps: int
    converged: bool
    changes: list
    fixed: np.ndarray


def check_scheme(scheme: str) -> str:
    if scheme not in SCHEMES:
        raise InputError(f"unknown scheme {scheme!r} for b . grad u = f",
                         hint=f"use one of {', '.join(SCHEMES)}")
    return scheme


def ring(mask: np.ndarray) -> np.ndarray:
    """Mask pixels with a pixel outside the mask (or the image edge) among their eight
    neighbours: every stencil of an interior node stays on the mask."""
    interior = ndimage.binary_erosion(mask, _EIGHT, border_value=0)
    return mask & ~interior


def candidate(e, g, grid, scheme, step=None):
    """Stencil coefficients of ``e . grad u = g`` followed along +e.

    ``e`` (H, W, 2) physical direction (x right, y up), ``g`` (H, W). Returns
    ``(si, sj, k, c, finite)``; ``finite`` is False where e is zero or not finite.
    """
    e1, e2 = e[..., 0], e[..., 1]
    norm = np.hypot(e1, e2)
    with np.errstate(invalid="ignore", divide="ignore"):
        finite = np.isfinite(norm) & np.isfinite(g) & (norm > 0)
        e1, e2 = np.where(finite, e1, 1.0), np.where(finite, e2, 0.0)
        g = np.where(finite, g, 0.0)
        norm = np.where(finite, norm, 1.0)
        k = np.zeros((3,) + e1.shape)
        if scheme == "upwind":
            wx, wy = np.abs(e1) / grid.dx, np.abs(e2) / grid.dy
            wx[wx < W_ZERO * (wx + wy)] = 0.0
            wy[wy < W_ZERO * (wx + wy)] = 0.0
            s = wx + wy
            k[0], k[1] = wx / s, wy / s
            c = -g / s
            col, row = wx > 0, wy > 0
        else:
            h = min(grid.dx, grid.dy) if step is None else step
            if scheme == "sl_forward":
                e1, e2, g = -e1, -e2, -g
            dcol = h * e1 / norm / grid.dx
            drow = -h * e2 / norm / grid.dy
            a, b = np.abs(drow), np.abs(dcol)
            a[a < W_ZERO] = 0.0
            b[b < W_ZERO] = 0.0
            w0 = (1 - a) * (1 - b)
            k[0], k[1], k[2] = (1 - a) * b, a * (1 - b), a * b
            k /= 1.0 - w0
            c = -h * g / norm / (1.0 - w0)
            e1, e2 = dcol, -drow
            col, row = b > 0, a > 0
    sj = np.where(col, np.sign(e1), 0).astype(np.int8)
    si = np.where(row, -np.sign(e2), 0).astype(np.int8)
    return si, sj, k, c, finite


def fill_holes(u, holes, mask):
    """Holes take the value of the nearest solved pixel of the mask (Euclidean); a
    piece of the mask without any solved pixel stays NaN."""
    u = np.array(u, copy=True)
    todo = holes & mask
    solved = mask & ~todo & np.isfinite(u)
    if not solved.any():
        u[todo] = np.nan
        return u
    _, (ri, ci) = ndimage.distance_transform_edt(~solved, return_indices=True)
    u[todo] = u[ri[todo], ci[todo]]
    labels, _ = ndimage.label(mask)
    alone = todo & (labels != labels[ri, ci])
    u[alone] = np.nan
    return u


def usable_equation(b, f):
    """Where (b, f) gives an equation: finite and |b| above B_ZERO of its maximum."""
    norm = np.hypot(b[..., 0], b[..., 1])
    finite = np.isfinite(norm) & np.isfinite(f)
    top = np.max(norm[finite]) if finite.any() else 0.0
    return finite & (norm > B_ZERO * top)


def solve_transport(b, f, mask, grid, boundary, *, scheme="sl_backward", step=None,
                    tol=1e-10, max_sweeps=2000, callback=None) -> TransportResult:
    """Solve ``b . grad u = f`` on ``mask`` with Dirichlet data on its edge.

    Parameters
    ----------
    b : (H, W, 2) or (P, H, W, 2) array
        The field b in physical components (x right, y up); P equations of one
        unknown (image pairs): each pixel takes the one with the largest |b|.
    f : (H, W) or (P, H, W) array
    mask : (H, W) bool
    grid : Grid
    boundary : (H, W) array
        u on the mask's edge (:func:`ring`), NaN where unknown (those edge pixels are
        solved when their stencil allows it). Values are also taken on the edge of the
        region where some equation exists and at the pixels without one, where given:
        a shadow cuts the characteristics, whose data then come from its edge.
    scheme : {"sl_backward", "sl_forward", "upwind"}
    step : float, optional
        Semi-Lagrangian step h (default min(dx, dy)); at most min(dx, dy).

    Returns
    -------
    TransportResult
        Pixels whose characteristic, followed the scheme's way, runs into a hole (no
        equation) are solved along the other way, from the other end of their
        characteristic; pixels with neither are holes too, filled from neighbours.

    Examples
    --------
    u = x + 2 y from its values on the edge of a disc:

    >>> import numpy as np
    >>> from hjvision.grid import Grid
    >>> grid = Grid.from_bounds((33, 33))
    >>> X, Y = grid.mesh()
    >>> disc = X**2 + Y**2 < 0.2
    >>> b = np.stack([np.ones_like(X), 0.5 * np.ones_like(X)], axis=-1)
    >>> r = solve_transport(b, np.full(X.shape, 2.0), disc, grid, X + 2 * Y)
    >>> bool(np.allclose(r.u[disc], (X + 2 * Y)[disc])), r.converged
    (True, True)
    """
    check_scheme(scheme)
    mask = np.asarray(mask, bool)
    h = _step(grid, step)
    b, f = np.asarray(b, dtype=np.float64), np.asarray(f, dtype=np.float64)
    if b.ndim == 3:
        b, f = b[None], f[None]
    boundary = np.asarray(boundary, dtype=np.float64)
    equation = np.stack([usable_equation(b[p], f[p]) for p in range(len(b))]) & mask
    region = equation.any(axis=0)
    # data are used where the equations stop: on the mask's edge, on the edge of the
    # region with equations (a shadow cuts the characteristics there) and in the holes
    fixed = mask & np.isfinite(boundary) & (ring(mask) | ring(region) | ~region)
    if not fixed.any():
        raise InputError("no Dirichlet value on the edge of the mask",
                         hint="give boundary values (finite) on the mask's outer pixels")
    active = mask & ~fixed & region
    score = np.stack([np.where(equation[p], np.hypot(b[p, ..., 0], b[p, ..., 1]), -np.inf)
                      for p in range(len(b))])
    other = {"sl_backward": "sl_forward", "sl_forward": "sl_backward"}.get(scheme)
    first = [candidate(b[p], f[p], grid, scheme, h) for p in range(len(b))]
    if other is None:  # the upwind stencil the other way: along -b
        second = [candidate(-b[p], -f[p], grid, "upwind", h) for p in range(len(b))]
    else:
        second = [candidate(b[p], f[p], grid, other, h) for p in range(len(b))]
    stencil, _ = select_passes([(first, score), (second, score)], fixed, active)
    return _run(stencil, boundary, fixed, mask, tol, max_sweeps, callback)


def _step(grid, step):
    hmax = min(grid.dx, grid.dy)
    if step is None:
        return hmax
    if not 0 < step <= hmax * (1 + 1e-12):
        raise InputError(f"semi-Lagrangian step {step} must be in (0, {hmax:.4g}]",
                         hint="the foot must stay in a cell next to the node")
    return float(step)


def _run(stencil, values, fixed, mask, tol, max_sweeps, callback, order=None):
    u0 = np.where(fixed, values, 0.0)
    start = float(np.mean(values[fixed]))
    u0[stencil.status == ACTIVE] = start
    result = solve(stencil, u0, tol=tol, max_sweeps=max_sweeps, callback=callback,
                   order=order)
    holes = mask & (stencil.status == OUTSIDE)
    u = fill_holes(result.u, holes, mask) if holes.any() else result.u
    u[~mask] = np.nan
    return TransportResult(u, holes, result.sweeps, result.converged, result.changes, fixed)


def solve_pairs(b, f, mask, grid, *, scheme="sl_backward", step=None, anchor=None,
                tol=1e-10, max_sweeps=4000, callback=None):
    """Solve the system ``b^p . grad u = f^p`` (p over image pairs) without boundary data.

    Every pixel takes, among the equations p and both orientations +-b^p (b . grad u =
    f is also (-b) . grad u = -f), the one whose direction has the largest component
    along ``d``, the direction of the shortest path inside the mask to an ``anchor``
    pixel (default: the pixel farthest from the mask's edge), where u = 0. Following
    the chosen directions leads every pixel to the anchor, so no boundary data are
    needed and u is fixed up to the constant the anchor sets. The score ``e . d`` is
    |b| cos(angle): it prefers large |b| (the equation least sensitive to noise in
    the images) and directions along the path (the shortest characteristic).

    Returns ``(TransportResult, choice)`` with ``choice`` (H, W) the index 2 p + s of
    the equation taken (s = 1: -b^p), -1 where none.
    """
    check_scheme(scheme)
    mask = np.asarray(mask, bool)
    h = _step(grid, step)
    P = len(b)
    equation = np.stack([usable_equation(b[p], f[p]) for p in range(P)]) & mask
    solvable = equation.any(axis=0)
    if not solvable.any():
        raise InputError("no pixel of the mask gives an equation (every pair has a dark "
                         "image there)", hint="check the mask and the images' exposure")
    anchor = _anchor(solvable, grid) if anchor is None else tuple(anchor)
    if not solvable[anchor]:
        raise InputError(f"the anchor pixel {anchor} has no equation",
                         hint="pick a pixel inside the mask, lit by the images")
    d, distance = _toward(anchor, solvable, grid)
    fixed = np.zeros(mask.shape, bool)
    fixed[anchor] = True
    directions = []
    for p in range(P):
        bp = np.where(equation[p][..., None], b[p], np.nan)
        fp = np.where(equation[p], f[p], np.nan)
        directions += [(bp, fp), (-bp, -fp)]
    score = np.stack([np.einsum("...i,...i->...", e, d) for e, _ in directions])
    score[~np.isfinite(score) | (score <= 0)] = -np.inf

    # both orientations of every equation are candidates: the forward scheme along +e
    # is the backward one along -e, so the two semi-Lagrangian schemes coincide here
    sl = "upwind" if scheme == "upwind" else "sl_backward"
    cands = [candidate(e, g, grid, sl, h) for e, g in directions]
    stencil, best = select(cands, score, fixed, solvable & ~fixed)
    choice = np.where(stencil.status == ACTIVE, best, -1)
    values = np.zeros(mask.shape)
    # by path length: a node's foot is nearer the anchor, so one sweep in this order
    # follows every characteristic (rings of the length in raster order were tried:
    # faster sweeps, but the dependencies inside a ring made them 5x more)
    reached = np.flatnonzero(np.isfinite(distance).ravel())
    order = reached[np.argsort(distance.ravel()[reached], kind="stable")]
    result = _run(stencil, values, fixed, mask, tol, max_sweeps, callback, order)
    return result, choice


def _anchor(region, grid):
    inside = ndimage.distance_transform_edt(np.pad(region, 1), sampling=(grid.dy, grid.dx))
    inside = inside[1:-1, 1:-1]
    return tuple(int(v) for v in np.unravel_index(np.argmax(inside), region.shape))


def _toward(anchor, region, grid):
    """Unit physical direction (H, W, 2) of the first step of the shortest 8-connected
    path inside ``region`` to ``anchor`` (NaN where no path exists), and the length of
    that path (inf)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    ny, nx = region.shape
    index = np.full(region.shape, -1, np.int64)
    index[region] = np.arange(np.count_nonzero(region))
    rows, cols, lengths = [], [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = index[0:ny - di, max(0, -dj):nx - max(0, dj)]
        b = index[di:ny, max(0, dj):nx - max(0, -dj)]
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
        lengths.append(np.full(np.count_nonzero(both), np.hypot(di * grid.dy, dj * grid.dx)))
    n = int(index.max()) + 1
    graph = coo_matrix((np.concatenate(lengths), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(n, n)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=int(index[anchor]),
                          return_predecessors=True)
    where = np.argwhere(region)
    d = np.full(region.shape + (2,), np.nan)
    has = pred >= 0
    step = where[pred[has]] - where[has]
    d[where[has, 0], where[has, 1], 0] = step[:, 1] * grid.dx
    d[where[has, 0], where[has, 1], 1] = -step[:, 0] * grid.dy
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    distance = np.full(region.shape, np.inf)
    distance[region] = dist
    return d, distance
