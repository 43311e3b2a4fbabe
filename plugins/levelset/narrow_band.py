"""The narrow band: the tiles of the grid near the front, packed for any HJ scheme.

The grid is cut into tiles; the tiles near the front, each with a margin of real
neighbour values, are packed one below the other into one array that any scheme
advances as an ordinary HJ problem. Within a tile the packed step equals the full-grid
one as long as the margin covers what the stencil reads over all stages: the margin
nodes themselves (and the seams between the packed tiles) come out wrong and are thrown
away.
"""

from __future__ import annotations

import numpy as np

from hjvision.grid import Grid
from hjvision.kernels import jit, kernel_jit, prange, serial_and_threaded, use_parallel
from hjvision.plugins.levelset._stencil import central_at


def scheme_stages(scheme) -> int:
    """Stencil passes per time step: the Runge-Kutta stages, the most of a composite."""
    name = scheme.time_integrator
    stages = {"euler": 1, "tvd_rk2": 2, "tvd_rk3": 3}
    if name is not None:
        return stages.get(name, 3)
    parts = [getattr(scheme, a, None) for a in ("monotone_scheme", "high_order_scheme")]
    return max([scheme_stages(s) for s in parts if s is not None], default=1)


def band_margin(scheme, extended: bool) -> int:
    """Ghost rows a packed tile needs: (stencil width + 1 + c~'s gradient) per stage.

    The + 1 covers parts that read a cell beyond the declared stencil (a smoothness
    indicator); c~ takes grad v by central differences at every stage.
    """
    return scheme_stages(scheme) * (int(scheme.stencil_width) + 1 + int(extended))


def _fill_ghosts(vp, w, n, m, kind):
    """The ghost strips of the padded vp (as hjvision.hj's boundary pad fills them)."""
    for axis, count, lo, hi in ((0, n, w, w + m), (1, m, 0, n + 2 * w)):
        a = vp if axis == 0 else vp.T
        if kind == "neumann":
            for k in range(1, w + 1):
                kk = min(k, count - 1)
                a[w - k, lo:hi] = a[w + kk, lo:hi]
                a[w + count - 1 + k, lo:hi] = a[w + count - 1 - kk, lo:hi]
        elif count == 1:
            for k in range(1, w + 1):
                a[w - k, lo:hi] = a[w, lo:hi]
                a[w + count - 1 + k, lo:hi] = a[w, lo:hi]
        else:
            d_lo = a[w, lo:hi] - a[w + 1, lo:hi]
            d_hi = a[w + count - 1, lo:hi] - a[w + count - 2, lo:hi]
            for k in range(1, w + 1):
                a[w - k, lo:hi] = a[w, lo:hi] + k * d_lo
                a[w + count - 1 + k, lo:hi] = a[w + count - 1, lo:hi] + k * d_hi


def _gather_rows(src, r0, c0, hr, hc, out):
    """out[k hr + a, b] = src[r0[k] + a, c0[k] + b]: the padded tiles, one below the other.

    On flat views: per-row views of rows this short cost more than the copy.
    """
    sf = src.reshape(-1)
    of = out.reshape(-1)
    stride = src.shape[1]
    for k in prange(r0.size):
        for a in range(hr):
            s = (r0[k] + a) * stride + c0[k]
            o = (k * hr + a) * hc
            for b in range(hc):
                of[o + b] = sf[s + b]



_gather, _gather_threads = serial_and_threaded(_gather_rows)


@jit(inline="always")
def _scatter_tile(pf, k, r0, c0, tr, tc, w, vf, stride):
    hr = tr + 2 * w
    hc = tc + 2 * w
    for a in range(tr):
        s = (k * hr + w + a) * hc + w
        o = (r0[k] + w + a) * stride + c0[k] + w
        for b in range(tc):
            vf[o + b] = pf[s + b]


def _scatter_rows(packed, r0, c0, own_r, own_c, tr, tc, w, vp):
    """The tile interiors of ``packed`` back into the padded full vp (flat views).

    The tiles starting on the tile lattice are disjoint (threads may share them out);
    the last ones, shifted back inside the grid, overlap their neighbours and are
    written after them, in their order, as a serial loop over all tiles would.
    """
    pf = packed.reshape(-1)
    vf = vp.reshape(-1)
    stride = vp.shape[1]
    for k in prange(r0.size):
        if own_r[k] == 0 and own_c[k] == 0:
            _scatter_tile(pf, k, r0, c0, tr, tc, w, vf, stride)
    for k in range(r0.size):
        if own_r[k] != 0 or own_c[k] != 0:
            _scatter_tile(pf, k, r0, c0, tr, tc, w, vf, stride)



_scatter, _scatter_threads = serial_and_threaded(_scatter_rows)


@kernel_jit(inline="always")
def _tile_node(p_old, pa, pb, vf, x, stride, gi, gj, n, m, dx, dy, delta):
    """At a border node of the grid: (in the band of v_old, |v_new - v_old| there or 0,
    v_new, v_old > 0, v_new > 0, v_new has a 4-neighbour of the other sign); v_new is
    vf[x] in the flattened padded state, rows ``stride`` apart."""
    u = p_old[pa, pb]
    vx, vy = central_at(p_old, pa, pb, gi, gj, n, m, dx, dy)
    pos = u > 0.0
    cross = ((gj > 0 and (p_old[pa, pb - 1] > 0.0) != pos)
             or (gj < m - 1 and (p_old[pa, pb + 1] > 0.0) != pos)
             or (gi > 0 and (p_old[pa - 1, pb] > 0.0) != pos)
             or (gi < n - 1 and (p_old[pa + 1, pb] > 0.0) != pos))
    inb = cross or abs(u) <= delta * np.sqrt(vx * vx + vy * vy)
    v = vf[x]
    now = v > 0.0
    crossed = ((gj > 0 and (vf[x - 1] > 0.0) != now)
               or (gj < m - 1 and (vf[x + 1] > 0.0) != now)
               or (gi > 0 and (vf[x - stride] > 0.0) != now)
               or (gi < n - 1 and (vf[x + stride] > 0.0) != now))
    return inb, abs(v - u) if inb else 0.0, v, pos, now, crossed


def _tile_stats_rows(p_old, vp, r0, c0, own_r, own_c, tr, tc, w, n, m, dx, dy, delta,
                     e_max, e_sum, inside_new, inside_old, finite, front):
    """Per packed tile, over the nodes it owns: the band sums of :func:`_band_rows`, the
    counts of v > 0 before and after, and whether the new v crosses zero there.

    As in :func:`_band_rows`, the nodes off the grid's border run a branch-free loop
    (it vectorizes) writing |v_new - v_old| or 0 per node, summed afterwards in the
    tile's row-major order: E_1 is the same running sum as node by node.
    """
    hr = tr + 2 * w
    hc = tc + 2 * w
    # Flat views, indexed with computed offsets: a tile row is short, and taking row
    # views per row (reference counted) cost more than the row's arithmetic.
    po = p_old.reshape(-1)
    vf = vp.reshape(-1)
    stride = vp.shape[1]
    for k in prange(r0.size):
        mx = 0.0
        sm = 0.0
        pos_new = 0
        pos_old = 0
        ok = True
        crossed = False
        gap = np.empty(tc)
        b0 = own_c[k]
        # Columns whose left and right neighbours are both grid nodes.
        inner_lo = b0 if c0[k] + b0 > 0 else b0 + 1
        inner_hi = tc if c0[k] + tc < m else tc - 1
        for a in range(own_r[k], tr):
            gi = r0[k] + a
            pa = k * hr + w + a
            if gi == 0 or gi == n - 1 or m < 3:
                lo, hi = tc, tc
            else:
                lo, hi = inner_lo, inner_hi
            base_o = pa * hc + w  # tile column b at base_o + b of po
            base_v = (gi + w) * stride + c0[k] + w  # and at base_v + b of vf
            in_band = 0
            for part in range(2):  # the columns left and right of the inner ones
                start, stop = (b0, lo) if part == 0 else (hi, tc)
                for b in range(start, stop):
                    inb, d, v, pos, now, cr = _tile_node(p_old, pa, w + b, vf, base_v + b,
                                                         stride, gi, c0[k] + b, n, m, dx,
                                                         dy, delta)
                    ok = ok and np.isfinite(v)
                    pos_old += pos
                    pos_new += now
                    crossed = crossed or cr
                    in_band += inb
                    gap[b] = d
            for b in range(lo, hi):  # vectorizes: no branch, no running float sum
                o = base_o + b
                x = base_v + b
                u = po[o]
                left, right, up, down = po[o - 1], po[o + 1], po[o - hc], po[o + hc]
                vx = (right - left) / (2.0 * dx)
                vy = -(down - up) / (2.0 * dy)
                pos = u > 0.0
                cross = (((left > 0.0) != pos) | ((right > 0.0) != pos)
                         | ((up > 0.0) != pos) | ((down > 0.0) != pos))
                inb = cross | (abs(u) <= delta * np.sqrt(vx * vx + vy * vy))
                v = vf[x]
                ok = ok & np.isfinite(v)
                pos_old += pos
                now = v > 0.0
                pos_new += now
                crossed = crossed | (((vf[x - 1] > 0.0) != now) | ((vf[x + 1] > 0.0) != now)
                                     | ((vf[x - stride] > 0.0) != now)
                                     | ((vf[x + stride] > 0.0) != now))
                in_band += inb
                gap[b] = abs(v - u) if inb else 0.0
            if in_band == 0:
                continue  # most rows: the band is a node or two wide
            for b in range(b0, tc):  # in row-major order: + 0.0 off the band changes nothing
                d = gap[b]
                sm += d
                if d > mx:
                    mx = d
        e_max[k] = mx
        e_sum[k] = sm
        inside_new[k] = pos_new
        inside_old[k] = pos_old
        finite[k] = ok
        front[k] = crossed



_tile_stats, _tile_stats_threads = serial_and_threaded(_tile_stats_rows, error_model="numpy")


class TileBand:
    """The tiles of a grid near the zero level of v, packed for a scheme step.

    ``tile`` nodes a side (clipped to the grid; the last row and column of tiles are
    shifted back inside the grid and overlap their neighbours, which own the overlap),
    ``margin`` ghost rows and columns around each packed tile (:func:`band_margin`).
    The active tiles are those the front crosses and their eight neighbours, rebuilt
    after every step: the front moves at most a node per step (CFL), so it never
    leaves the active tiles, and a tile stays at least ``tile`` nodes ahead of it before
    it is first advanced.

    Outside the active tiles v is frozen at its last values: a frozen node keeps the
    sign it had (the front has not reached it), and only its sign is read (the
    segmentation, the count of nodes inside); no reinitialisation is needed. Its
    magnitude is stale (a node ahead of an expanding front lags by c t), and the step
    that lands it in an active tile sees a kink in v there, a tile's width ahead of the
    front. The front moves with the upwind side of the stencil, and the disturbance
    reaches it only through the scheme's numerical diffusion, damped over those nodes.

    The state is ``vp``: v with ``margin`` ghost cells filled by the boundary condition
    (``neumann`` or ``extrapolate``), as the full-grid pad fills them.
    """

    def __init__(self, v: np.ndarray, grid: Grid, *, tile: int, margin: int,
                 boundary: str):
        n, m = grid.shape
        self.grid, self.w, self.kind = grid, int(margin), boundary
        self.tr, self.tc = min(int(tile), n), min(int(tile), m)
        kr, kc = -(-n // self.tr), -(-m // self.tc)
        start_r = np.arange(kr) * self.tr
        start_c = np.arange(kc) * self.tc
        self.origin_r = np.minimum(start_r, n - self.tr).astype(np.int64)
        self.origin_c = np.minimum(start_c, m - self.tc).astype(np.int64)
        self.own_r = (start_r - self.origin_r).astype(np.int64)
        self.own_c = (start_c - self.origin_c).astype(np.int64)
        self.shape = (kr, kc)
        self.vp = np.empty((n + 2 * self.w, m + 2 * self.w))
        self.vp[self.w:self.w + n, self.w:self.w + m] = v
        _fill_ghosts(self.vp, self.w, n, m, boundary)
        self.inside = int(np.count_nonzero(v > 0))
        self.active = self._dilate(self._front_tiles(v))
        self._buffers: dict = {}
        self.select()

    @property
    def v(self) -> np.ndarray:
        """The level-set function on the grid (a view of the state)."""
        n, m = self.grid.shape
        return self.vp[self.w:self.w + n, self.w:self.w + m]

    def _front_tiles(self, v) -> np.ndarray:
        pos = v > 0
        cross = np.zeros(v.shape, dtype=bool)
        for a, b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                     ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
            d = pos[a] != pos[b]
            cross[a] |= d
            cross[b] |= d
        kr, kc = self.shape
        tiles = np.zeros((kr, kc), dtype=bool)
        rows, cols = np.nonzero(cross)
        tiles[np.minimum(rows // self.tr, kr - 1), np.minimum(cols // self.tc, kc - 1)] = True
        return tiles

    @staticmethod
    def _dilate(tiles: np.ndarray) -> np.ndarray:
        out = tiles.copy()
        out[1:] |= tiles[:-1]
        out[:-1] |= tiles[1:]
        wide = out.copy()
        out[:, 1:] |= wide[:, :-1]
        out[:, :-1] |= wide[:, 1:]
        return out

    def select(self) -> bool:
        """Index arrays of the active tiles; True when they changed."""
        tr, tc = np.nonzero(self.active)
        key = (tr.tobytes(), tc.tobytes())
        if getattr(self, "_key", None) == key:
            return False
        self._key = key
        self.r0, self.c0 = self.origin_r[tr], self.origin_c[tc]
        self.tile_own_r, self.tile_own_c = self.own_r[tr], self.own_c[tc]
        return True

    @property
    def count(self) -> int:
        return int(self.r0.size)

    @property
    def packed_shape(self) -> tuple[int, int]:
        return (self.count * (self.tr + 2 * self.w), self.tc + 2 * self.w)

    def packed_grid(self) -> Grid:
        g = self.grid
        return Grid(self.packed_shape, dx=g.dx, dy=g.dy, x0=g.x0, y0=g.y0)

    def buffer(self, name: str) -> np.ndarray:
        """A reused packed-shape array (regrown only when more tiles are active)."""
        rows, cols = self.packed_shape
        buf = self._buffers.get(name)
        if buf is None or buf.shape[0] < rows:
            buf = np.empty((max(rows, 1) + rows // 4, cols))
            self._buffers[name] = buf
        return buf[:rows]

    def gather(self, full: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The active tiles of a padded full-grid array (``vp`` or a padded speed)."""
        kernel = _gather_threads if use_parallel(out.size) else _gather
        kernel(full, self.r0, self.c0, self.tr + 2 * self.w, self.tc + 2 * self.w, out)
        return out

    def pad(self, field: np.ndarray) -> np.ndarray:
        """A full-grid field with this band's ghost cells (for :meth:`gather`)."""
        n, m = self.grid.shape
        out = np.empty(self.vp.shape)
        out[self.w:self.w + n, self.w:self.w + m] = field
        _fill_ghosts(out, self.w, n, m, "neumann")
        return out

    def advance(self, p_old: np.ndarray, p_new: np.ndarray):
        """Write the stepped tiles into the state; (E_inf, E_1, inside, finite).

        The sums run over the nodes each active tile owns, with the band theta_delta
        of the old v (:func:`front_band`: the nodes of the frozen tiles did not move).
        Rebuilds the active tiles around the new front.
        """
        n, m = self.grid.shape
        g = self.grid
        scatter = _scatter_threads if use_parallel(p_new.size) else _scatter
        scatter(p_new, self.r0, self.c0, self.tile_own_r, self.tile_own_c, self.tr, self.tc,
                self.w, self.vp)
        _fill_ghosts(self.vp, self.w, n, m, self.kind)
        k = self.count
        e_max, e_sum = np.empty(k), np.empty(k)
        inside_new, inside_old = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.int64)
        finite, front = np.empty(k, dtype=np.bool_), np.empty(k, dtype=np.bool_)
        kernel = _tile_stats_threads if use_parallel(p_old.size) else _tile_stats
        kernel(p_old, self.vp, self.r0, self.c0, self.tile_own_r, self.tile_own_c,
               self.tr, self.tc, self.w, n, m, g.dx, g.dy, max(g.dx, g.dy), e_max, e_sum,
               inside_new, inside_old, finite, front)
        self.inside += int(inside_new.sum() - inside_old.sum())
        tiles = np.zeros(self.shape, dtype=bool)
        tiles[np.nonzero(self.active)] = front
        self.active = self._dilate(tiles)
        return (float(e_max.max(initial=0.0)), float(e_sum.sum() * g.dx * g.dy),
                self.inside, bool(finite.all()))
