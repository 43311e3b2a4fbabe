"""Oren-Nayar, Phong, Blinn-Phong and a radiance-only model, orthographic camera."""

import numpy as np
import pytest

import hjvision
from hjvision.errors import InputError
from hjvision.plugin import Params, Reflectance
from hjvision.plugins.cameras.orthographic import Orthographic
from hjvision.plugins.lights.directional import Directional
from hjvision.plugins.reflectance.blinn_phong import BlinnPhong
from hjvision.plugins.reflectance.lambert import Lambert
from hjvision.plugins.reflectance.oren_nayar import OrenNayar
from hjvision.plugins.reflectance.phong import Phong
from hjvision.plugins.scenes.render import render_scene
from hjvision.plugins.schemes.stationary.base import StationaryProblem, mask_boundary
from hjvision.plugins.schemes.stationary.fast_sweeping import FastSweeping
from hjvision.plugins.schemes.stationary.hamiltonians import (
    Eikonal,
    LambertOrthographic,
    RadialEikonal,
    ResidualHamiltonian,
)

from .sfs_cases import OBLIQUE, orders

VERTICAL = Directional(directions=[[0.0, 0.0, 1.0]])
SIZES = (65, 129, 257)
# the vase under the vertical light with exact Dirichlet data, Godunov sweeping
# (test_eikonal_solvers.py and docs/shape_from_shading.md)
LAMBERT_VASE = [1.941e-2, 1.608e-2, 1.303e-2]


class Minnaert(Reflectance):
    """A third-party model that implements only ``radiance``."""

    name = "minnaert_test"

    class Params(Params):
        k: float = 1.2

    def radiance(self, normals, light, view, albedo=None):
        cos_i = np.clip(np.sum(normals * light, -1), 0.0, None)
        cos_r = np.clip(np.sum(normals * view, -1), 1e-12, None)
        return cos_i**self.params.k * cos_r ** (self.params.k - 1.0)


class Tilted(Reflectance):
    """Brighter where the normal leans to +x: depends on the azimuth."""

    name = "tilted_test"

    def radiance(self, normals, light, view, albedo=None):
        n = np.asarray(normals)
        return np.clip(np.sum(n * light, -1), 0, None) * (0.9 + 0.1 * n[..., 0])


def _vase(model, solve_with, sizes=SIZES):
    out = []
    for n in sizes:
        sc = render_scene("vase", (n, n), model, lights=VERTICAL)
        r = hjvision.sfs(sc.images[0], [0.0, 0.0, 1.0], sc.mask, boundary=sc.depth,
                         grid=sc.grid, reflectance=solve_with)
        assert r.converged and np.isfinite(r.depth[sc.mask]).all()
        out.append(np.abs(r.depth - sc.depth)[sc.mask].mean())
    return np.array(out)


def test_oren_nayar_sigma_zero_and_lambert_give_the_lambert_speed():
    image = np.linspace(0.05, 1.0, 40).reshape(5, 8)
    exact = Eikonal.from_image(image).speed
    for model in (OrenNayar(sigma=0.0), Lambert()):
        assert np.max(np.abs(RadialEikonal.from_reflectance(model, image).speed - exact)) \
            < 1e-10


def test_oren_nayar_speed_solves_the_tozza_falcone_equation():
    # I (1 + |p|^2) - A W - B |p|^2 = 0 at |p| = f
    model = OrenNayar(sigma=0.4)
    a, b = model.coefficients
    image = np.linspace(0.3, 0.8, 30)  # within [R(pi/2), R(0)] = [B, A]
    f = RadialEikonal.from_reflectance(model, image).speed
    w = np.sqrt(1 + f**2)
    assert np.max(np.abs(image * w**2 - a * w - b * f**2)) < 1e-12


@pytest.mark.parametrize("model", [OrenNayar(sigma=0.2),
                                   Phong(k_d=0.6, k_s=0.4, shininess=1.0)],
                         ids=["oren_nayar_0.2", "phong_ks_0.4"])
def test_vase_vertical_light_right_model_recovers_the_lambert_accuracy(model):
    # the right model inverts the image to the Lambert slope: the same fixed point
    err = _vase(model, model)
    assert err == pytest.approx(LAMBERT_VASE, rel=0.01)


@pytest.mark.parametrize("model,reference", [
    (OrenNayar(sigma=0.2), [3.245e-2, 3.576e-2, 3.951e-2]),
    (Phong(k_d=0.6, k_s=0.4, shininess=1.0), [5.871e-2, 6.978e-2, 7.791e-2]),
    (OrenNayar(sigma=0.3), [3.594e-2, 4.189e-2, 4.780e-2]),
    (BlinnPhong(k_d=0.6, k_s=0.4, shininess=20.0), [8.433e-2, 9.827e-2, 1.089e-1]),
], ids=["oren_nayar_0.2", "phong_0.4", "oren_nayar_0.3", "blinn_phong"])
def test_vase_solved_with_lambert_converges_to_another_surface(model, reference):
    err = _vase(model, Lambert())
    assert err == pytest.approx(reference, rel=0.01)
    assert np.all(np.diff(err) > 0)  # refining does not help: the model is wrong


def test_residual_form_of_lambert_is_the_lambert_equation():
    from hjvision.grid import Grid
    from hjvision.plugins.scenes import surfaces

    grid = Grid.from_bounds((33, 33))
    X, Y = grid.mesh()
    _, ux, uy, mask = surfaces.sphere(X, Y)
    mask &= X**2 + Y**2 < 0.09
    ux, uy = np.where(mask, ux, 0.0), np.where(mask, uy, 0.0)
    image = (-ux * OBLIQUE[0] - uy * OBLIQUE[1] + OBLIQUE[2]) / np.sqrt(1 + ux**2 + uy**2)
    exact = LambertOrthographic(image, OBLIQUE)
    table = ResidualHamiltonian.from_reflectance(
        Lambert(), image, Directional(directions=[list(OBLIQUE)]), Orthographic(), grid)
    assert np.max(np.abs(table.residual(ux, uy) - exact.residual(ux, uy))[mask]) < 2e-4
    ax, ay = table.bounds()
    assert 1.0 < ax < 1.5 and 1.0 < ay < 1.5


@pytest.mark.slow
def test_radiance_only_model_with_lax_friedrichs_sweeping():
    model = Minnaert()
    light = Directional(directions=[list(OBLIQUE)])
    out = []
    for n in SIZES:
        sc = render_scene("sphere", (n, n), model, lights=light)
        X, Y = sc.grid.mesh()
        mask = sc.mask & (X**2 + Y**2 < 0.09)
        r = hjvision.sfs(sc.images[0], OBLIQUE, mask, boundary=sc.depth, grid=sc.grid,
                         reflectance=model, tol=1e-10, max_iterations=5000)
        assert r.converged and r.method == "fast_sweeping"
        out.append(np.abs(r.depth - sc.depth)[mask].mean())
    assert out == pytest.approx(MINNAERT_OBLIQUE, rel=0.01)
    assert np.all(orders(out) > 0.6)


MINNAERT_OBLIQUE = [1.066e-2, 5.866e-3, 3.064e-3]


@pytest.mark.slow
def test_azimuth_dependent_model_takes_the_residual_form():
    out = []
    for n in SIZES:
        sc = render_scene("sphere", (n, n), Tilted(), lights=VERTICAL)
        X, Y = sc.grid.mesh()
        mask = sc.mask & (X**2 + Y**2 < 0.09)
        if n == SIZES[0]:
            with pytest.raises(InputError, match="cannot solve the ResidualHamiltonian"):
                hjvision.sfs(sc.images[0], [0.0, 0.0, 1.0], mask, boundary=sc.depth,
                             grid=sc.grid, reflectance=Tilted(), method="fast_marching")
        r = hjvision.sfs(sc.images[0], [0.0, 0.0, 1.0], mask, boundary=sc.depth,
                         grid=sc.grid, reflectance=Tilted(), tol=1e-10, max_iterations=5000)
        assert r.converged
        out.append(np.abs(r.depth - sc.depth)[mask].mean())
    assert out == pytest.approx(TILTED, rel=0.01)
    assert np.all(orders(out) > 0.6)


TILTED = [1.355e-2, 7.435e-3, 3.871e-3]


def test_lax_friedrichs_sweeping_of_the_residual_matches_problem_api():
    sc = render_scene("sphere", (33, 33), Minnaert(), lights=VERTICAL)
    eq = ResidualHamiltonian.from_reflectance(Minnaert(), sc.images[0], VERTICAL,
                                              Orthographic(), sc.grid)
    pb = StationaryProblem(eq, sc.grid, sc.mask, mask_boundary(sc.mask),
                           np.where(sc.mask, sc.depth, np.nan))
    with pytest.raises(InputError, match="eikonal only"):
        FastSweeping(update="godunov").solve(pb)


def _oblique_cap(model, solve_with):
    light = Directional(directions=[list(OBLIQUE)])
    out = []
    for n in SIZES:
        sc = render_scene("sphere", (n, n), model, lights=light)
        X, Y = sc.grid.mesh()
        mask = sc.mask & (X**2 + Y**2 < 0.09)
        r = hjvision.sfs(sc.images[0], OBLIQUE, mask, boundary=sc.depth, grid=sc.grid,
                         reflectance=solve_with, tol=1e-10, max_iterations=5000)
        assert r.converged and r.clipped == 0
        out.append(np.abs(r.depth - sc.depth)[mask].mean())
    return np.array(out)


@pytest.mark.slow
def test_oblique_blinn_phong_highlight_right_model_and_lambert():
    model = BlinnPhong(k_d=0.6, k_s=0.4, shininess=20.0)
    right, lambert = _oblique_cap(model, model), _oblique_cap(model, None)
    assert right == pytest.approx([1.300e-2, 8.457e-3, 4.831e-3], rel=0.01)
    assert lambert == pytest.approx([5.956e-2, 7.593e-2, 8.470e-2], rel=0.01)
    assert np.all(orders(right) > 0.6) and np.all(np.diff(lambert) > 0)


@pytest.mark.slow
def test_oblique_oren_nayar_mismatch_does_not_converge():
    model = OrenNayar(sigma=0.3)
    right, lambert = _oblique_cap(model, model), _oblique_cap(model, None)
    assert right == pytest.approx([2.575e-2, 1.535e-2, 8.151e-3], rel=0.01)
    assert lambert == pytest.approx([5.730e-3, 5.789e-3, 6.333e-3], rel=0.01)
    # the right model converges (order -> 1); the mismatch stalls at 6e-3
    assert orders(right)[-1] > 0.9 and np.all(orders(lambert) < 0.0)
