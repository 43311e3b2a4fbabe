"""Ghost-cell boundary conditions of the HJ grids: periodic, Neumann, extrapolate, Dirichlet.

Conventions: node [i, j] sits at x = x0 + j dx, y = y0 - i dy (rows down, y up).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.kernels import prange, specialize, use_parallel

BC_KINDS = ("periodic", "neumann", "extrapolate", "dirichlet")


# --------------------------------------------------------------------------- boundary


@dataclasses.dataclass(frozen=True)
class BoundaryCondition:
    """How ghost cells around the grid are filled.

    kind
        ``periodic``: wrap around (needs a periodic Grid, whose last node is not the
        first one again); ``neumann``: mirror about the boundary node (zero normal
        derivative to second order); ``extrapolate``: linear extrapolation from the two
        outermost nodes (exact for affine data: distance functions near the edge);
        ``dirichlet``: the given ``values`` at the ghost nodes.
    values
        For ``dirichlet`` only: a number, or a callable ``g(x, y, t)`` evaluated on the
        ghost nodes (numpy arrays of the ghost coordinates).
    """

    kind: str = "extrapolate"
    values: float | Callable[..., Any] | None = None

    def __post_init__(self):
        if self.kind not in BC_KINDS:
            raise InputError(f"unknown boundary condition {self.kind!r}",
                             hint=f"use one of {', '.join(BC_KINDS)}")
        if self.kind == "dirichlet" and self.values is None:
            raise InputError("a dirichlet boundary condition needs values",
                             hint="give values: a number or a callable g(x, y, t); or use "
                                  "'extrapolate' or 'neumann'")
        if self.kind != "dirichlet" and self.values is not None:
            raise InputError(f"boundary condition {self.kind!r} takes no values",
                             hint="values are only for kind 'dirichlet'")

    @classmethod
    def parse(cls, spec) -> BoundaryCondition:
        """From a BoundaryCondition, a kind name or ``{kind: ..., values: ...}``."""
        if isinstance(spec, BoundaryCondition):
            return spec
        if isinstance(spec, str):
            return cls(spec)
        if isinstance(spec, dict):
            unknown = set(spec) - {"kind", "values"}
            if unknown:
                raise InputError(f"unknown boundary condition keys {sorted(unknown)}",
                                 hint="use {kind: dirichlet, values: 0.0}")
            return cls(spec.get("kind", "extrapolate"), spec.get("values"))
        raise InputError(f"cannot read a boundary condition from {spec!r}",
                         hint=f"use one of {', '.join(BC_KINDS)}")

    def check(self, grid: Grid) -> None:
        if self.kind == "periodic" and not grid.periodic:
            raise InputError("a periodic boundary condition needs a periodic grid",
                             hint="build the grid with Grid.from_bounds(..., periodic=True): "
                                  "it leaves out the right/bottom end, the first node again")

    def pad(self, v: np.ndarray, width: int, grid: Grid, t: float = 0.0,
            out: np.ndarray | None = None, ranges: list | None = None) -> np.ndarray:
        """v with ``width`` ghost cells on every side, shape (rows + 2w, cols + 2w).

        With a list ``ranges`` (and ``width`` >= 1), also appends the range
        (p_lo, p_hi, q_lo, q_hi) of the one-sided differences of the result, as
        :func:`difference_ranges` would give it, computed during the copy.
        """
        rows, cols = v.shape
        w = int(width)
        shape = (rows + 2 * w, cols + 2 * w)
        if out is None or out.shape != shape:
            out = np.empty(shape)
        if ranges is not None:
            row_ranges = np.empty((4, rows))
            specialize(_copy_interior_ranges, parallel=use_parallel(v.size), fastmath=True)(
                np.ascontiguousarray(v, dtype=np.float64), out, w, 1.0 / grid.dx,
                1.0 / grid.dy, *row_ranges)
        elif use_parallel(v.size):
            specialize(_copy_interior, parallel=True)(np.ascontiguousarray(v, dtype=np.float64),
                                                      out, w)
        else:
            out[w:w + rows, w:w + cols] = v
        if w == 0:
            return out
        if self.kind == "dirichlet":
            _fill_dirichlet(out, w, grid, t, self.values)
        else:
            # Rows first (interior columns), then full columns including the corners, so
            # the corners follow the same rule applied twice.
            _fill_axis(out, w, axis=0, n=rows, kind=self.kind, lo=w, hi=w + cols)
            _fill_axis(out, w, axis=1, n=cols, kind=self.kind, lo=0, hi=rows + 2 * w)
        if ranges is not None:
            ranges.append(_edge_ranges(out, w, rows, cols, grid, row_ranges))
        return out


def _copy_interior_ranges(v, out, w, idx, idy, lo_p, hi_p, lo_q, hi_q):
    """out[w:-w, w:-w] = v and, per row, the range of the differences inside v.

    p- = (v[i, j] - v[i, j-1]) / dx for j >= 1 and q- = (v[i, j] - v[i+1, j]) / dy for
    i < n - 1: the differences that need no ghost cell, taken while the copy reads v.
    """
    n, m = v.shape
    for i_ in prange(n):
        i = np.int64(i_)  # prange indices are unsigned: mixing them with int64 gives floats
        src = v[i]
        dst = out[i + w]
        below = v[min(i + 1, n - 1)]
        plo = np.inf
        phi = -np.inf
        qlo = np.inf
        qhi = -np.inf
        dst[w] = src[0]
        if i < n - 1:  # one loop over the row for both directions, the copy included
            for j in range(1, m):
                u = src[j]
                dst[j + w] = u
                pm = (u - src[j - 1]) * idx
                qm = (u - below[j]) * idy
                plo = min(plo, pm)
                phi = max(phi, pm)
                qlo = min(qlo, qm)
                qhi = max(qhi, qm)
            qm = (src[0] - below[0]) * idy
            qlo = min(qlo, qm)
            qhi = max(qhi, qm)
        else:
            for j in range(1, m):
                u = src[j]
                dst[j + w] = u
                pm = (u - src[j - 1]) * idx
                plo = min(plo, pm)
                phi = max(phi, pm)
        lo_p[i] = plo
        hi_p[i] = phi
        lo_q[i] = qlo
        hi_q[i] = qhi


def _copy_interior(v, out, w):
    """out[w:-w, w:-w] = v on several threads (a copy is half of a pad's cost)."""
    n, m = v.shape
    for i in prange(n):
        src = v[i]
        dst = out[i + w]
        for j in range(m):
            dst[j + w] = src[j]


def _edge_ranges(out, w, rows, cols, grid, row_ranges):
    """The ranges of the interior differences widened by those across the edges."""
    idx = 1.0 / grid.dx
    idy = 1.0 / grid.dy
    core = out[w:w + rows, w:w + cols]
    # the same products (a - b) * (1 / h) as the stencil loops take
    p_edges = np.concatenate(((core[:, 0] - out[w:w + rows, w - 1]) * idx,
                              (out[w:w + rows, w + cols] - core[:, -1]) * idx))
    q_edges = np.concatenate(((core[-1] - out[w + rows, w:w + cols]) * idy,
                              (out[w - 1, w:w + cols] - core[0]) * idy))
    lo_p, hi_p, lo_q, hi_q = row_ranges
    return (float(min(lo_p.min(), p_edges.min())), float(max(hi_p.max(), p_edges.max())),
            float(min(lo_q.min(), q_edges.min())), float(max(hi_q.max(), q_edges.max())))


def _fill_axis(out, w, axis, n, kind, lo, hi):
    a = out if axis == 0 else out.T
    core = slice(lo, hi)
    if kind == "periodic":
        for k in range(1, w + 1):
            a[w - k, core] = a[w + (n - k) % n, core]
            a[w + n - 1 + k, core] = a[w + (k - 1) % n, core]
    elif kind == "neumann":
        for k in range(1, w + 1):
            kk = min(k, n - 1)
            a[w - k, core] = a[w + kk, core]
            a[w + n - 1 + k, core] = a[w + n - 1 - kk, core]
    else:  # extrapolate
        if n == 1:
            for k in range(1, w + 1):
                a[w - k, core] = a[w, core]
                a[w + n - 1 + k, core] = a[w, core]
            return
        d_lo = a[w, core] - a[w + 1, core]
        d_hi = a[w + n - 1, core] - a[w + n - 2, core]
        for k in range(1, w + 1):
            a[w - k, core] = a[w, core] + k * d_lo
            a[w + n - 1 + k, core] = a[w + n - 1, core] + k * d_hi


def _fill_dirichlet(out, w, grid, t, values):
    rows, cols = grid.shape
    if not callable(values):
        interior = out[w:w + rows, w:w + cols].copy()
        out[...] = float(values)
        out[w:w + rows, w:w + cols] = interior
        return
    xg = grid.x0 + grid.dx * np.arange(-w, cols + w)
    yg = grid.y0 - grid.dy * np.arange(-w, rows + w)
    X, Y = np.meshgrid(xg, yg)
    g = np.broadcast_to(np.asarray(values(X, Y, t), dtype=float), X.shape)
    ghost = np.ones(out.shape, dtype=bool)
    ghost[w:w + rows, w:w + cols] = False
    out[ghost] = g[ghost]
