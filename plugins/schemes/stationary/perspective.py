"""Perspective Lambert shape-from-shading with a point light at the optical centre.

Camera conventions of :class:`~hjvision.plugins.cameras.perspective.Perspective`: a pixel
(x, y) (pixels, from the principal point) of depth d sees the point d (x/f, y/f, -1);
with v = ln d the normal is n ~ (f v_x, f v_y, 1 + x . grad v). The light at the optical
centre points along -P/|P|, so N . L = Q / W with

    W(grad v) = sqrt(f^2 |grad v|^2 + (1 + x . grad v)^2),   Q = f / sqrt(|x|^2 + f^2),

and the distance to the light is r = d / Q. Lambert with 1/r^2 attenuation gives

    I W(grad v) - Q^3 exp(-2 v) = 0

(the Prados-Faugeras equation written in log-depth rather than log-distance; the test
``test_equation_vanishes_on_the_rendered_sphere`` checks it on a ray-cast image to 1e-15).
The v-dependence makes the equation strictly increasing in v, which is what makes the
problem well posed without boundary data: the solution is the state-constrained one,
the largest subsolution, and W >= Q bounds it above by v_max = ln(Q / sqrt(I)) (the
surface facing the light), reached at the points of maximal brightness.

Control form (W = sup over the upper half of the unit sphere of b . (f p, 1 + x . p), with
b = (a, s), |a| <= 1, s = sqrt(1 - |a|^2)): dividing by I,

    sup_a { (f a + s x) . p + s } = E(v),   E(v) = Q^3 exp(-2 v) / I.

The semi-Lagrangian step along beta = -(f a + s x) over one cell, tau = h / |beta|_inf,
reads v(x) - tau E(v(x)) <= v(x + tau beta) - tau s for every control, with equality at
the optimal one. ``v - tau E(v)`` is increasing in v, so each control gives a candidate
by a Newton solve and the update is the smallest, capped by v_max; controls whose
interpolation stencil leaves the mask are not admissible (the state constraint), so the
boundary ring is solved like any node and no boundary data is needed.

Other models (Camilli-Tozza; Tozza): with the light at the optical centre L = V at
every point, so an isotropic model's radiance is a function g(cos theta) of
cos theta = N . L = Q / W alone (Oren-Nayar A c + B (1 - c^2), Blinn-Phong
k_D c + k_S c^s, Phong k_D c + k_S max(0, 2 c^2 - 1)^alpha), and the image is
I = g(Q / W) Q^2 exp(-2 v). Where g increases, W = E(v) = Q / g^-1(I exp(2 v) / Q^2),
again decreasing in v: the same scheme with this E, g^-1 tabulated from the model's own
``radiance`` (:class:`ModelPerspective`), and v_max = ln(Q sqrt(g(1) / I)).

Lax-Friedrichs sweeping (fast_sweeping.py, Kao-Osher-Qian) solves the
same W(grad v) = E(v) with the dissipation a_x = sqrt(f^2 + x^2) >= |dW/dv_x|, one-sided
stencils at the mask's edge: first order, about twice the semi-Lagrangian error.

References
----------
.. [1] E. Prados, O. Faugeras, "Shape from shading: a well-posed problem?", IEEE
   Conference on Computer Vision and Pattern Recognition (2005).
   doi:10.1109/CVPR.2005.319
.. [2] F. Camilli, S. Tozza, "A unified approach to the well-posedness of some
   non-Lambertian models in shape-from-shading theory", SIAM J. Imaging Sci. 10(1)
   (2017) 26-46. arXiv:1603.06336
.. [3] S. Tozza, "A unified convergence result for non-Lambertian shape-from-shading
   models", J. Imaging (2022). (No DOI recorded here.)
.. [4] E. Cristiani, M. Falcone, A. Seghini, "Some remarks on perspective shape-from-
   shading models", Scale Space and Variational Methods in Computer Vision, LNCS 4485
   (2007) 276-287.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from hjvision.kernels import kernel_jit
from hjvision.plugins.schemes.stationary.hamiltonians import SfSEquation
from hjvision.plugins.schemes.stationary.semi_lagrangian import _lattice_neighbours, _snap


class LambertPerspective(SfSEquation):
    """I W(grad v) - Q^3 exp(-2 v) = 0: Lambert, pinhole camera, point light at the
    optical centre with 1/r^2 fall-off, v = ln(depth)."""

    forms: ClassVar[tuple[str, ...]] = ("perspective_control", "perspective_hamiltonian")
    control_set = "disc"

    def __init__(self, image: np.ndarray, x: np.ndarray, y: np.ndarray, focal: float):
        self.image = np.ascontiguousarray(image, dtype=np.float64)
        self.x = np.asarray(x, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.float64)
        self.focal = float(focal)
        self.q = self.focal / np.sqrt(self.x**2 + self.y**2 + self.focal**2)

    def coefficients(self) -> np.ndarray:
        """Rows: I, x, y, Q^3 / I (the E of the module doc at v = 0)."""
        image = np.where(np.isfinite(self.image) & (self.image > 0), self.image, 1.0)
        return np.ascontiguousarray(np.stack([image, self.x, self.y, self.q**3 / image]))

    def upper_bound(self) -> np.ndarray:
        """v_max = ln(Q / sqrt(I)): the log-depth if the surface faced the light."""
        image = np.where(np.isfinite(self.image) & (self.image > 0), self.image, 1.0)
        return np.log(self.q / np.sqrt(image))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per node a_x >= |dW/dv_x|, a_y >= |dW/dv_y| for every gradient: with
        b = (f grad v, 1 + x . grad v), dW/dv_x = (f, x) . (f v_x, b_3) / |b|, at most
        sqrt(f^2 + x^2) by Cauchy-Schwarz (the dissipation of Lax-Friedrichs sweeping)."""
        f2 = self.focal * self.focal
        return (np.ascontiguousarray(np.sqrt(f2 + self.x**2)),
                np.ascontiguousarray(np.sqrt(f2 + self.y**2)))

    def residual(self, p, q, v=None) -> np.ndarray:
        f = self.focal
        w = np.sqrt(f * f * (p * p + q * q) + (1.0 + self.x * p + self.y * q) ** 2)
        return self.image * w - self.q**3 * np.exp(-2.0 * np.asarray(v))

    def table(self) -> np.ndarray:
        return np.zeros(1)

    def e_kernel(self):
        return _lambert_e


@kernel_jit
def _lambert_e(c, table, i, j, v):
    # E(v) = Q^3 exp(-2 v) / I and -dE/dv
    e = c[3, i, j] * np.exp(-2.0 * v)
    return e, 2.0 * e


@kernel_jit
def _model_e(c, table, i, j, v):
    # E(v) = Q / g^-1(rho), rho = I exp(2 v) / Q^2; table = (g(1), g^-1 on [0, g(1)])
    n = table.shape[0] - 1
    top = table[0]
    q = c[3, i, j]
    rho = c[0, i, j] * np.exp(2.0 * v) / (q * q)
    f = min(max(rho / top, 0.0), 1.0) * (n - 1)
    k = min(int(f), n - 2)
    t = f - k
    lo = table[1 + k]
    hi = table[2 + k]
    cos = max(lo + t * (hi - lo), 1e-9)
    e = q / cos
    slope = (hi - lo) * (n - 1) / top if rho < top else 0.0
    return e, 2.0 * rho * e * slope / cos


class ModelPerspective(LambertPerspective):
    """g(Q / W(grad v)) Q^2 exp(-2 v) = I: an isotropic model (Oren-Nayar, Phong,
    Blinn-Phong, any plugin with ``radiance``) lit from the optical centre.

    ``g`` is the model's radiance for N . L = N . V = cos theta; it is tabulated on
    ``samples`` values of theta and inverted on a uniform grid of g (linear
    interpolation in the kernel). ValueError when the model is not isotropic or g does
    not increase with cos theta (then it has no perspective solver here).
    """

    SAMPLES = 4097

    def __init__(self, image, x, y, focal, reflectance, albedo=None):
        super().__init__(image, x, y, focal)
        from hjvision.plugins.schemes.stationary.hamiltonians import _vertical_normals

        theta = np.linspace(0.5 * np.pi, 0.0, self.SAMPLES)
        z = np.array([0.0, 0.0, 1.0])

        def g(t, phi=0.0):
            return np.asarray(reflectance.radiance(_vertical_normals(t, phi), z, z, albedo),
                              dtype=np.float64)

        values = g(theta)
        for phi in (0.7, 2.1, 4.0):
            if np.max(np.abs(g(theta, phi) - values)) > 1e-9:
                raise ValueError("the radiance with the light at the viewer depends on the "
                                 "azimuth of the normal")
        lit = values > 0
        if np.any(np.diff(values[lit]) <= 0):
            raise ValueError("the radiance with the light at the viewer does not increase "
                             "with cos theta")
        self.top = float(values[-1])
        grid = np.linspace(0.0, self.top, self.SAMPLES)
        cos = np.interp(grid, values, np.cos(theta), left=0.0)
        self._table = np.ascontiguousarray(np.concatenate([[self.top], cos]))
        self._g = g

    def upper_bound(self) -> np.ndarray:
        """v_max = ln(Q sqrt(g(1) / I)): the log-depth if the surface faced the light."""
        image = np.where(np.isfinite(self.image) & (self.image > 0), self.image, 1.0)
        return np.log(self.q * np.sqrt(self.top / image))

    def coefficients(self) -> np.ndarray:
        """Rows: I, x, y, Q."""
        image = np.where(np.isfinite(self.image) & (self.image > 0), self.image, 1.0)
        return np.ascontiguousarray(np.stack([image, self.x, self.y, self.q]))

    def table(self) -> np.ndarray:
        return self._table

    def e_kernel(self):
        return _model_e

    def residual(self, p, q, v=None) -> np.ndarray:
        f = self.focal
        w = np.sqrt(f * f * (p * p + q * q) + (1.0 + self.x * p + self.y * q) ** 2)
        cos = np.clip(self.q / w, 0.0, 1.0)
        return self._g(np.arccos(cos)) * self.q**2 * np.exp(-2.0 * np.asarray(v)) - self.image


def log_depth_start(problem):
    """``(v, vmax, free, domain, c, table)`` of a perspective solve: the log-depth at its
    upper bound on the mask (+inf outside, never read), the data on fixed nodes, and the
    contiguous arrays the kernels take."""
    eq = problem.equation
    vmax = np.ascontiguousarray(eq.upper_bound())
    v = np.where(problem.mask, vmax, np.inf)
    v[problem.fixed] = problem.values[problem.fixed]
    return (v, vmax, np.ascontiguousarray(problem.free), np.ascontiguousarray(problem.mask),
            eq.coefficients(), np.ascontiguousarray(eq.table()))


def sl_perspective_cycle(v, c, table, free, domain, vmax, controls, dx, dy, focal, last,
                         active, nd, nr, local):
    """Four Gauss-Seidel sweeps of the semi-Lagrangian update (module doc); the sup-norm
    change. ``v`` is the log-depth, +inf never read outside ``domain``. A template:
    ``E(c, table, i, j, v) -> (E(v), -E'(v))`` is the equation's ``e_kernel``.
    ``last``, ``active`` and ``local``: the locking and the local search over the control
    lattice of the orthographic cycle (semi_lagrangian.py), seeded with the optimal
    control b* = (f p, 1 + x . p) / W at the central-difference gradient of v."""
    rows, cols = v.shape
    ncontrols = controls.shape[0]
    cand = np.empty(ncontrols + 2 * max(nd, 9) + 2, np.int64)
    change = 0.0
    for s_ in range(4):
        for ki in range(rows):
            i = ki if s_ == 0 or s_ == 3 else rows - 1 - ki
            step = 1 if s_ < 2 else -1
            for kj in range(cols):
                j = kj if s_ < 2 else cols - 1 - kj
                if not free[i, j] or not active[i, j]:
                    continue
                active[i, j] = False
                x = c[1, i, j]
                y = c[2, i, j]
                v0 = v[i, j]
                k0, s0 = E(c, table, i, j, v0)  # noqa: F821
                inner = (i > 0 and j > 0 and i + 1 < rows and j + 1 < cols
                         and domain[i - 1, j - 1] and domain[i - 1, j + 1]
                         and domain[i + 1, j - 1] and domain[i + 1, j + 1]
                         and domain[i - 1, j] and domain[i + 1, j]
                         and domain[i, j - 1] and domain[i, j + 1])
                start = last[i, j]
                if start < 0 and local:
                    jp = j - step
                    if 0 <= jp < cols and free[i, jp]:
                        start = last[i, jp]
                # next to the mask's edge the state constraint removes controls: all
                full = start < 0 or not local or not inner
                if full:
                    ncand = ncontrols
                    for k in range(ncontrols):
                        cand[k] = k
                else:
                    ncand = _lattice_neighbours(start, nd, nr, True, cand)
                    p = (v[i, j + 1] - v[i, j - 1]) / (2.0 * dx)
                    q = (v[i - 1, j] - v[i + 1, j]) / (2.0 * dy)
                    g3 = 1.0 + x * p + y * q
                    w = np.sqrt(focal * focal * (p * p + q * q) + g3 * g3)
                    seed = _snap(focal * p / w, focal * q / w, nd, nr, True)
                    if seed != start:
                        ncand += _lattice_neighbours(seed, nd, nr, True, cand[ncand:])
                best = vmax[i, j]
                best_tau = -1.0
                best_c = 0.0
                best_k = -1
                center = start
                skip = -1
                for _climb in range(ncontrols):
                    for m in range(ncand):
                        k = cand[m]
                        if k == skip:
                            continue
                        a1 = controls[k, 0]
                        a2 = controls[k, 1]
                        r2 = a1 * a1 + a2 * a2
                        s = np.sqrt(1.0 - r2) if r2 < 1.0 else 0.0
                        b1 = -(focal * a1 + s * x)
                        b2 = -(focal * a2 + s * y)
                        speed = max(abs(b1) / dx, abs(b2) / dy)
                        if speed <= 1e-12:
                            continue
                        tau = 1.0 / speed
                        row = i - tau * b2 / dy
                        col = j + tau * b1 / dx
                        r0 = min(max(int(np.floor(row)), i - 1), i)
                        c0 = min(max(int(np.floor(col)), j - 1), j)
                        fr = row - r0
                        fc = col - c0
                        foot = 0.0
                        ok = True
                        for corner in range(4):
                            rr = r0 + corner // 2
                            cc = c0 + corner % 2
                            wc = ((fr if corner // 2 else 1.0 - fr)
                                  * (fc if corner % 2 else 1.0 - fc))
                            if wc <= 1e-14:
                                continue
                            if (rr < 0 or cc < 0 or rr >= rows or cc >= cols
                                    or not domain[rr, cc]):
                                ok = False
                                break
                            foot += wc * v[rr, cc]
                        if not ok:
                            continue
                        target = foot - tau * s
                        # one Newton step of v - tau E(v) = target from v0 ranks controls
                        value = v0 + (target + tau * k0 - v0) / (1.0 + tau * s0)
                        if value < best:
                            best = value
                            best_tau = tau
                            best_c = target
                            best_k = k
                    if full or best_k < 0 or best_k == center:
                        break
                    center = best_k
                    skip = best_k
                    ncand = _lattice_neighbours(center, nd, nr, True, cand)
                if best_tau > 0.0:
                    last[i, j] = best_k
                    w = best
                    for _ in range(4):
                        ew, sw = E(c, table, i, j, w)  # noqa: F821
                        w -= (w - best_tau * ew - best_c) / (1.0 + best_tau * sw)
                    best = min(w, vmax[i, j])
                d = abs(v0 - best)
                v[i, j] = best
                if d > 0.0 or not np.isfinite(d):
                    for ii in range(max(i - 1, 0), min(i + 2, rows)):
                        for jj in range(max(j - 1, 0), min(j + 2, cols)):
                            active[ii, jj] = True
                if d > change or not np.isfinite(d):
                    change = d
    return change
