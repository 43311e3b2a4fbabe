"""frankot_chellappa, horn_brooks and durou_courteille: exactness, orders on the closed-form
surfaces (sphere, vase, peaks), the rectangle methods' distortion on a non-rectangular
domain, perspective integration through the camera, and the limits of each method."""

from __future__ import annotations

import numpy as np
import pytest

import hjvision
from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.plugin import Integrator
from hjvision.plugins.scenes.surfaces import peaks, sphere, vase
from hjvision.plugins.schemes.integration.dct import DCT
from hjvision.plugins.schemes.integration.durou_courteille import DurouCourteille
from hjvision.plugins.schemes.integration.frankot_chellappa import FrankotChellappa
from hjvision.plugins.schemes.integration.horn_brooks import HornBrooks, boundary_ring, horn_brooks
from hjvision.plugins.schemes.integration.poisson import Poisson
from hjvision.registry import get_registry
from hjvision.testing import check_plugin

JACOBI_SIZES = (17, 33, 65)
SIZES = (33, 65, 129)


def rms(z, u, mask):
    e = z[mask] - u[mask]
    e = e - e.mean()
    return float(np.sqrt(np.mean(e**2)))


def orders(errors):
    return [float(np.log2(a / b)) for a, b in zip(errors[:-1], errors[1:], strict=True)]


def case(surface, n, shrink=None):
    """Gradient of a closed-form surface on n x n nodes of [-1/2, 1/2]^2; sphere and vase
    are cut to ``shrink`` times their support so that the slopes stay bounded."""
    grid = Grid.from_bounds((n, n))
    X, Y = grid.mesh()
    u, ux, uy, mask = surface(X, Y)
    if shrink is not None:
        mask = mask & surface(X / shrink, Y / shrink)[3]
    return grid, u, np.where(mask, ux, 0.0), np.where(mask, uy, 0.0), mask


def errors_of(integrator, surface, sizes, shrink=None):
    out = []
    for n in sizes:
        grid, u, p, q, mask = case(surface, n, shrink)
        out.append(rms(integrator.integrate(p, q, mask, grid).depth, u, mask))
    return out


@pytest.mark.parametrize("cls, params", [(FrankotChellappa, {"boundary": "mirror"}),
                                         (HornBrooks, {}), (DurouCourteille, {"tol": 1e-13})])
def test_registered_and_conformant(cls, params):
    check_plugin(cls, params=params)
    assert issubclass(get_registry().get("scheme", cls.name, base=Integrator), cls)


# ------------------------------------------------------------------ Frankot-Chellappa

def test_frankot_chellappa_mirror_is_the_neumann_dct_solution():
    grid, u, p, q, mask = case(peaks, 48)
    fc = FrankotChellappa(boundary="mirror").integrate(p, q, mask, grid).depth
    dct = DCT().integrate(p, q, mask, grid).depth
    assert np.max(np.abs(fc - dct)) < 1e-12


def test_frankot_chellappa_periodic_is_second_order_on_a_periodic_surface():
    errors = []
    for n in (32, 64, 128):
        grid = Grid.from_bounds((n, n), periodic=True)
        X, Y = grid.mesh()
        w = 2 * np.pi
        u = np.sin(w * X) * np.cos(2 * w * Y)
        p, q = w * np.cos(w * X) * np.cos(2 * w * Y), -2 * w * np.sin(w * X) * np.sin(2 * w * Y)
        mask = np.ones(grid.shape, bool)
        errors.append(rms(FrankotChellappa().integrate(p, q, mask, grid).depth, u, mask))
    assert errors[-1] < 4e-4
    assert min(orders(errors)) > 1.95


def test_frankot_chellappa_periodic_does_not_converge_on_non_periodic_peaks():
    periodic = errors_of(FrankotChellappa(), peaks, SIZES)
    mirror = errors_of(FrankotChellappa(boundary="mirror"), peaks, SIZES)
    assert min(orders(mirror)) > 1.95 and mirror[-1] < 6e-5
    # The wrap-around edges join opposite borders: an error that does not shrink
    # (measured 1.04e-3, 8.8e-4, 9.7e-4 with the mean gradient integrated as a plane).
    assert max(orders(periodic)) < 0.5 and periodic[-1] > 15 * mirror[-1]


@pytest.mark.parametrize("surface", [sphere, vase])
def test_rectangle_methods_distort_a_non_rectangular_object(surface):
    """The flat ground outside the mask bends the object (the Durou talk's "simple but
    wrong idea"); integrating on the mask itself converges."""
    on_mask = errors_of(Poisson(tol=1e-12), surface, SIZES, shrink=0.9)
    for rectangle in (FrankotChellappa(), FrankotChellappa(boundary="mirror"), DCT()):
        distorted = errors_of(rectangle, surface, SIZES, shrink=0.9)
        assert distorted[-1] > 10 * on_mask[-1]
        assert distorted[-1] > 3e-4
        assert orders(distorted)[-1] < 1.4
    assert orders(on_mask)[-1] > 1.5


# ------------------------------------------------------------------------ Horn-Brooks

@pytest.mark.slow
@pytest.mark.parametrize("surface, shrink, sizes, bound", [(sphere, 0.9, SIZES, 1.5e-4),
                                                           (peaks, None, JACOBI_SIZES, 2.1e-4)])
def test_horn_brooks_is_second_order(surface, shrink, sizes, bound):
    errors = errors_of(HornBrooks(tol=1e-12), surface, sizes, shrink)
    assert errors[-1] < bound
    assert min(orders(errors)) > 1.85


def test_horn_brooks_with_exact_dirichlet_data_is_second_order_in_max_norm():
    errors = []
    for n in JACOBI_SIZES:
        grid, u, p, q, mask = case(peaks, n)
        ring = boundary_ring(mask)
        out = horn_brooks(p, q, mask, grid, np.where(mask, u, 0.0), ring, tol=1e-13)
        assert out.info["fixed_pixels"] == int(ring.sum()) == 4 * (n - 1)
        assert np.array_equal(out.depth[ring], u[ring])
        # The boundary fixes the constant: no re-centring.
        errors.append(float(np.max(np.abs(out.depth[mask] - u[mask]))))
    assert min(orders(errors)) > 1.9


def test_horn_brooks_refuses_no_held_pixel():
    grid, u, p, q, mask = case(peaks, 9)
    with pytest.raises(InputError, match="no boundary pixel"):
        horn_brooks(p, q, mask, grid, u, np.zeros_like(mask))


def test_horn_brooks_reports_sweeps_of_order_n_squared():
    sweeps = []
    for n in (17, 33):
        grid, u, p, q, mask = case(peaks, n)
        sweeps.append(HornBrooks(tol=1e-10).integrate(p, q, mask, grid).info["sweeps"])
    # Jacobi's contraction is 1 - O(h^2): twice the resolution, about four times the sweeps.
    assert 3.0 < sweeps[1] / sweeps[0] < 5.0


# -------------------------------------------------------------------- Durou-Courteille

@pytest.mark.parametrize("surface, shrink", [(sphere, 0.9), (vase, 0.9), (peaks, None)])
def test_durou_courteille_converges_to_the_poisson_solution(surface, shrink):
    grid, u, p, q, mask = case(surface, 33, shrink)
    jacobi = DurouCourteille(tol=1e-13).integrate(p, q, mask, grid)
    direct = Poisson(tol=1e-13).integrate(p, q, mask, grid).depth
    assert np.max(np.abs(jacobi.depth[mask] - direct[mask])) < 1e-9
    assert jacobi.info["sweeps"] > 100


@pytest.mark.slow
@pytest.mark.parametrize("surface, shrink, sizes, bound", [(sphere, 0.9, SIZES, 3e-5),
                                                           (peaks, None, JACOBI_SIZES, 2.1e-4)])
def test_durou_courteille_is_second_order(surface, shrink, sizes, bound):
    errors = errors_of(DurouCourteille(tol=1e-12), surface, sizes, shrink)
    assert min(orders(errors)) > 1.9
    assert errors[-1] < bound


def test_durou_courteille_on_two_components():
    grid = Grid.from_bounds((30, 40), x=(-1, 1), y=(-0.75, 0.75))
    X, Y = grid.mesh()
    mask = ((X + 0.5) ** 2 + Y**2 < 0.16) | ((X - 0.5) ** 2 + Y**2 < 0.09)
    out = DurouCourteille(tol=1e-13).integrate(np.where(mask, 2 * X, 0), 0 * X, mask, grid)
    direct = Poisson(tol=1e-13).integrate(np.where(mask, 2 * X, 0), 0 * X, mask, grid)
    assert np.nanmax(np.abs(out.depth - direct.depth)) < 1e-9


# ---------------------------------------------------------------------- perspective

def perspective_case(n):
    """Log-depth v = ln(2) + smooth bump seen by a pinhole camera; exact normals."""
    grid = Grid.pixels((n, n))
    X, Y = grid.mesh()
    s = n / 2.0
    v = np.log(2.0) + 0.2 * np.exp(-((X / s) ** 2 + (Y / s - 0.1) ** 2))
    g = v - np.log(2.0)
    vx, vy = -2 * X / s**2 * g, -2 * (Y / s - 0.1) / s * g
    camera = hjvision.registry.get_registry().create("camera", {"use": "perspective",
                                                                "focal_length": 1.5 * n})
    normals = camera.normals_from_gradients(vx, vy, grid)
    return grid, camera, normals, v


@pytest.mark.slow
@pytest.mark.parametrize("method, sizes", [({"use": "frankot_chellappa", "boundary": "mirror"},
                                             SIZES),
                                            ({"use": "horn_brooks", "tol": 1e-12}, JACOBI_SIZES),
                                            ({"use": "durou_courteille", "tol": 1e-12},
                                             JACOBI_SIZES)])
def test_perspective_log_depth_is_second_order(method, sizes):
    errors = []
    for n in sizes:
        grid, camera, normals, v = perspective_case(n)
        out = hjvision.integrate_normals(normals, method=method, camera=camera, grid=grid)
        mask = np.ones(grid.shape, bool)
        errors.append(rms(out.integral, v, mask))
        # depth = exp(integral): equal to the truth up to one scale factor
        ratio = out.depth / np.exp(v)
        assert np.std(ratio) / np.mean(ratio) < 50 * errors[-1]
    assert min(orders(errors)) > 1.85


def test_frankot_chellappa_periodic_integrates_a_plane_exactly():
    # the mean gradient is the zero frequency: it is integrated as a plane
    grid = Grid.from_bounds((12, 15), (-1.0, 1.0), (-0.8, 0.8))
    X, Y = grid.mesh()
    z = FrankotChellappa().integrate(np.full(grid.shape, 0.3), np.full(grid.shape, -0.2),
                                     np.ones(grid.shape, bool), grid).depth
    plane = 0.3 * X - 0.2 * Y
    assert np.abs((z - z.mean()) - (plane - plane.mean())).max() < 1e-12
