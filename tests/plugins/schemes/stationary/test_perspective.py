"""Perspective Lambert SfS, point light at the optical centre, 1/r^2: no boundary data."""

import numpy as np
import pytest

import hjvision
from hjvision.errors import InputError
from hjvision.plugins.schemes.stationary.perspective import LambertPerspective

from .sfs_cases import orders, perspective_scene

SIZES = (33, 65, 129)


def _errors(surface, disc, sizes=SIZES, method="semi_lagrangian", **params):
    out = []
    for n in sizes:
        camera, light, sc, mask = perspective_scene(surface, n, disc)
        result = hjvision.sfs(sc.images[0], light, mask, camera=camera, method=method,
                              **params)
        assert result.converged and result.method == method
        assert np.isfinite(result.depth[mask]).all() and np.isnan(result.depth[~mask]).all()
        e = np.abs(result.depth - sc.depth)[mask]
        out.append((e.mean(), e.max(), np.ptp(sc.depth[mask])))
    return np.array(out)


def test_equation_vanishes_on_the_rendered_sphere():
    camera, light, sc, mask = perspective_scene("sphere", 65)
    p, q = camera.gradients_from_normals(sc.normals, sc.grid)
    x, y = camera.image_coordinates(sc.grid)
    eq = LambertPerspective(sc.images[0], x, y, camera.params.focal_length)
    r = eq.residual(p, q, np.log(sc.depth))
    assert np.nanmax(np.abs(r[mask])) < 1e-14
    # the upper bound is the depth of a surface facing the light: never below the truth
    assert np.all(np.exp(eq.upper_bound())[mask] >= sc.depth[mask] - 1e-12)


def test_sphere_cap_first_order_without_boundary_data():
    # fine controls: the optimal control |a| = sin(slope) < 0.4 on the cap
    err = _errors("sphere", 0.15, directions=64, radii=32)
    assert err[:, 0] == pytest.approx([2.329e-3, 1.219e-3, 6.284e-4], rel=0.01)
    assert np.all(orders(err[:, 0]) > 0.9)


@pytest.mark.parametrize("surface,reference", [
    ("sphere", [2.756e-2, 1.089e-2, 5.807e-3]),
    ("vase", [2.195e-2, 1.007e-2, 5.025e-3]),
])
def test_full_support_without_boundary_data(surface, reference):
    # the whole object, state constraints on its silhouette: the convex shape, L1
    # order about 1 (Linf stays large at the silhouette, where I -> 0)
    err = _errors(surface, None)
    assert err[:, 0] == pytest.approx(reference, rel=0.01)
    assert np.all(orders(err[:, 0]) > 0.9)
    assert np.all(err[:, 0] < 0.1 * err[:, 2])


def test_intensity_of_the_light_divides_the_image():
    from hjvision.plugins.lights.point import Point

    camera, light, sc, mask = perspective_scene("sphere", 33, 0.15)
    a = hjvision.sfs(sc.images[0], light, mask, camera=camera)
    b = hjvision.sfs(0.5 * sc.images[0], Point(intensities=[0.5]), mask, camera=camera)
    assert np.nanmax(np.abs(a.depth - b.depth)) < 1e-12


def test_only_the_semi_lagrangian_and_lax_friedrichs_schemes_take_it():
    camera, light, sc, mask = perspective_scene("sphere", 17)
    with pytest.raises(InputError, match="cannot solve"):
        hjvision.sfs(sc.images[0], light, mask, camera=camera, method="fast_marching")
    with pytest.raises(InputError, match="cannot solve") as info:
        hjvision.sfs(sc.images[0], light, mask, camera=camera, method="fast_sweeping",
                     update="godunov")
    assert "fast_sweeping for a perspective" in info.value.hint


@pytest.mark.parametrize("surface,reference,semi_lagrangian", [
    ("sphere", [4.998e-2, 2.273e-2, 1.188e-2], [2.756e-2, 1.089e-2, 5.807e-3]),
    ("vase", [4.646e-2, 2.432e-2, 1.278e-2], [2.195e-2, 1.007e-2, 5.025e-3]),
])
def test_lax_friedrichs_sweeping_first_order_without_boundary_data(surface, reference,
                                                                    semi_lagrangian):
    # Kao-Osher-Qian on the whole object, state constraints by one-sided stencils at the
    # silhouette: order about 1, 1.7-2.5x the semi-Lagrangian error (its dissipation
    # a = sqrt(1 + x^2) is the bound over every gradient, also where grad v ~ 0)
    err = _errors(surface, None, method="fast_sweeping")
    assert err[:, 0] == pytest.approx(reference, rel=0.01)
    assert np.all(orders(err[:, 0]) > 0.9)
    ratio = err[:, 0] / np.array(semi_lagrangian)
    assert np.all((ratio > 1.5) & (ratio < 2.6))


def test_lax_friedrichs_sweeping_on_the_cap_is_first_order_from_far():
    # the cap inside the sphere: the error is the dissipation's, largest at the ring
    # (the centre is exact); the orders rise toward 1 (0.40, 0.68, 0.77, 0.83 from 33^2
    # to 513^2): pre-asymptotic, from the dissipation constant a ~ 1 where |H_p| ~ 0
    err = _errors("sphere", 0.15, sizes=(65, 129, 257), method="fast_sweeping")
    assert err[:, 0] == pytest.approx([8.416e-3, 5.258e-3, 3.075e-3], rel=0.01)
    k = orders(err[:, 0])
    assert k[0] > 0.6 and k[1] > k[0]


def test_callback_sees_the_depth_and_bad_boundary_is_refused():
    camera, light, sc, mask = perspective_scene("sphere", 33, 0.15)
    seen = []
    result = hjvision.sfs(sc.images[0], light, mask, camera=camera,
                          callback=lambda k, d, change: seen.append((k, d.copy(), change)))
    assert [k for k, _, _ in seen] == list(range(1, result.iterations + 1))
    assert np.nanmax(np.abs(seen[-1][1] - result.depth)) < 1e-15
    with pytest.raises(InputError, match="boundary data has shape"):
        hjvision.sfs(sc.images[0], light, mask, camera=camera, boundary=np.ones((3, 3)))
    with pytest.raises(InputError, match="optical centre"):
        from hjvision.plugins.lights.point import Point

        hjvision.sfs(sc.images[0], Point(positions=[[0.0, 0.0, 0.5]]), mask, camera=camera)


MODELS = {
    "oren_nayar": lambda: __import__("hjvision.plugins.reflectance.oren_nayar",
                                     fromlist=["OrenNayar"]).OrenNayar(sigma=0.3),
    "blinn_phong": lambda: __import__("hjvision.plugins.reflectance.blinn_phong",
                                      fromlist=["BlinnPhong"]).BlinnPhong(
        k_d=0.6, k_s=0.4, shininess=20.0),
}


def test_model_equation_vanishes_on_the_rendered_images():
    from hjvision.plugins.schemes.stationary.perspective import ModelPerspective

    for make in MODELS.values():
        model = make()
        camera, light, sc, mask = perspective_scene("sphere", 65, reflectance=model)
        p, q = camera.gradients_from_normals(sc.normals, sc.grid)
        x, y = camera.image_coordinates(sc.grid)
        eq = ModelPerspective(sc.images[0], x, y, camera.params.focal_length, model)
        assert np.nanmax(np.abs(eq.residual(p, q, np.log(sc.depth))[mask])) < 1e-14
        assert np.all(np.exp(eq.upper_bound())[mask] >= sc.depth[mask] - 1e-12)


def test_lambert_through_the_model_table_is_the_lambert_equation():
    from hjvision.plugins.reflectance.lambert import Lambert
    from hjvision.plugins.schemes.stationary._inputs import perspective_setup
    from hjvision.plugins.schemes.stationary.base import StationaryProblem
    from hjvision.plugins.schemes.stationary.perspective import ModelPerspective
    from hjvision.plugins.schemes.stationary.semi_lagrangian import SemiLagrangian

    camera, light, sc, mask = perspective_scene("vase", 33)
    grid, xi, eta, _ = perspective_setup(camera, light, sc.grid)
    image = np.where(mask, sc.images[0], np.nan)
    out = []
    for eq in (LambertPerspective(image, xi, eta, 1.0),
               ModelPerspective(image, xi, eta, 1.0, Lambert())):
        pb = StationaryProblem(eq, grid, mask, np.zeros_like(mask), np.zeros(mask.shape),
                               state_constraints=True)
        out.append(SemiLagrangian().solve(pb).u)
    assert np.nanmax(np.abs(out[0] - out[1])) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("model,surface,right,lambert", [
    ("oren_nayar", "sphere", [1.954e-2, 8.610e-3, 4.649e-3], [7.419e-2, 6.975e-2, 6.749e-2]),
    ("oren_nayar", "vase", [1.669e-2, 8.081e-3, 4.133e-3], [8.675e-2, 8.153e-2, 7.920e-2]),
    ("blinn_phong", "sphere", [2.872e-2, 1.180e-2, 6.291e-3], [1.775e-1, 1.501e-1, 1.416e-1]),
    ("blinn_phong", "vase", [2.847e-2, 1.117e-2, 5.961e-3], [1.552e-1, 1.300e-1, 1.206e-1]),
])
def test_other_models_first_order_without_boundary_data(model, surface, right, lambert):
    # Camilli-Tozza: the attenuation makes these well posed too; the whole object, its
    # own model (32 x 8 controls) against the same image solved as Lambert
    reflectance = MODELS[model]()
    own, as_lambert = [], []
    for n in SIZES:
        camera, light, sc, mask = perspective_scene(surface, n, reflectance=reflectance)
        for solve_with, out in ((reflectance, own), (None, as_lambert)):
            r = hjvision.sfs(sc.images[0], light, mask, camera=camera,
                             reflectance=solve_with, directions=32, radii=8)
            assert r.converged and np.isfinite(r.depth[mask]).all()
            out.append(np.abs(r.depth - sc.depth)[mask].mean())
    assert own == pytest.approx(right, rel=0.01)
    assert as_lambert == pytest.approx(lambert, rel=0.01)
    assert np.all(orders(own) > 0.85)
    # the mismatch does not converge: at 129^2 Lambert is 10-20x worse
    assert as_lambert[-1] > 10 * own[-1]


@pytest.mark.slow
@pytest.mark.parametrize("model", ["oren_nayar", "blinn_phong"])
def test_other_models_by_lax_friedrichs_sweeping(model):
    # the table of g^-1 through the same sweeps; the vase touches the image's edge,
    # where the stencil mirrors (a one-sided stencil there drifts without end)
    reflectance = MODELS[model]()
    for surface in ("sphere", "vase"):
        err = []
        for n in SIZES:
            camera, light, sc, mask = perspective_scene(surface, n, reflectance=reflectance)
            r = hjvision.sfs(sc.images[0], light, mask, camera=camera, reflectance=reflectance,
                             method="fast_sweeping")
            assert r.converged and np.isfinite(r.depth[mask]).all()
            err.append(np.abs(r.depth - sc.depth)[mask].mean())
        assert np.all(orders(err) > 0.8), (surface, err)
        assert err[-1] < 2e-2


def test_perspective_refusals_name_the_fix():
    from hjvision.plugins.cameras.perspective import Perspective

    from .test_models import Tilted

    camera, light, sc, mask = perspective_scene("sphere", 17)
    with pytest.raises(InputError, match="focal length") as info:
        hjvision.sfs(sc.images[0], light, mask, camera=Perspective())
    assert "focal_length" in info.value.hint
    with pytest.raises(InputError, match="focal length"):
        hjvision.sfs(sc.images[0], light, mask, camera={"use": "perspective"})
    with pytest.raises(InputError, match="azimuth") as info:
        hjvision.sfs(sc.images[0], light, mask, camera=camera, reflectance=Tilted())
    assert "isotropic" in info.value.hint
