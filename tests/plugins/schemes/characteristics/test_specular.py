"""The diffuse + specular blend on Blinn-Phong surfaces with highlights, against least
squares that treats the highlights as Lambertian, and the separations."""

from __future__ import annotations

import numpy as np
import pytest

import hjvision
from hjvision.errors import InputError
from hjvision.plugins.cameras.orthographic import Orthographic
from hjvision.plugins.lights.directional import Directional
from hjvision.plugins.reflectance.blinn_phong import BlinnPhong
from hjvision.plugins.scenes.render import render_scene
from hjvision.plugins.schemes.characteristics import (
    Separation,
    blinn_phong_fit,
    from_components,
    lambertian_fit,
)

SLANT = np.deg2rad(40.0)
DIRS = [[np.sin(SLANT) * np.cos(a), np.sin(SLANT) * np.sin(a), np.cos(SLANT)]
        for a in np.deg2rad([10.0, 100.0, 190.0, 280.0])]
LIGHTS = Directional(directions=DIRS)


def rmse_percent(depth, gt, mask):
    d, g = depth[mask], gt[mask]
    d = d + np.mean(g - d)
    return 100 * np.sqrt(np.mean((d - g) ** 2)) / np.ptp(g)


def shiny(surface, n, c, k_s):
    sc = render_scene(surface, (n, n), BlinnPhong(k_d=1 - k_s, k_s=k_s, shininess=c),
                      Orthographic(), LIGHTS)
    mask = sc.mask & (sc.normals[..., 2] > 0.5) & (sc.images > 0).all(axis=0)
    view = np.zeros(sc.grid.shape + (3,))
    view[..., 2] = 1.0
    spec = BlinnPhong(k_d=0.0, k_s=k_s, shininess=c).specular(
        np.nan_to_num(sc.normals)[None], LIGHTS.unit_directions[:, None, None], view[None])
    spec[:, ~mask] = 0.0
    return sc, mask, spec


def least_squares_poisson(sc, mask):
    ps = hjvision.photometric_stereo(sc.images, LIGHTS, mask)
    z = hjvision.integrate_normals(ps.normals, mask, grid=sc.grid)
    return rmse_percent(z.depth, sc.depth, mask & np.isfinite(z.depth))


# (surface, c, k_S): least squares + poisson (highlights as Lambertian) stays at its
# model error on every grid; the blend with the true separation converges at first order
CASES = {("sphere", 20, 0.5): 10.3, ("vase", 50, 0.6): 7.9, ("sphere", 10, 0.3): 5.4}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES), ids=lambda c: f"{c[0]}-c{c[1]}-ks{c[2]}")
def test_blend_with_true_separation_converges_where_lambertian_least_squares_does_not(case):
    surface, c, k_s = case
    blend, two, baseline = [], [], []
    for n in (65, 129, 257):
        sc, mask, spec = shiny(surface, n, c, k_s)
        sep = from_components(sc.images - spec, spec)
        r = hjvision.differential_ps(sc.images, LIGHTS, mask, grid=sc.grid, separation=sep,
                                     shininess=c)
        blend.append(rmse_percent(r.depth, sc.depth, mask))
        # two images with Dirichlet data (Tozza et al.'s setting)
        pair = from_components(sc.images[:2] - spec[:2], spec[:2])
        r2 = hjvision.differential_ps(sc.images[:2], DIRS[:2], mask, grid=sc.grid,
                                      boundary=sc.depth, separation=pair, shininess=c)
        assert r2.diagnostics["specular_pixels"] > 0
        two.append(rmse_percent(r2.depth, sc.depth, mask))
        baseline.append(least_squares_poisson(sc, mask))
    assert min(baseline) > CASES[case]
    assert blend[-1] < 0.5 and two[-1] < 0.9
    # sphere c = 20: 1.97, 0.95, 0.47 %; vase c = 50: 1.47, 0.78, 0.45 %
    assert np.log2(blend[0] / blend[-1]) / 2 > 0.8
    assert np.log2(two[0] / two[-1]) / 2 > 0.9
    assert max(baseline) / min(baseline) < 1.1


def test_automatic_separations_beat_lambertian_least_squares():
    # sharp lobes: leaving out each pixel's brightest image; broad lobes: the model fit
    sc, mask, _ = shiny("vase", 129, 50, 0.6)
    r = hjvision.differential_ps(sc.images, LIGHTS, mask, grid=sc.grid,
                                 separation="lambertian_fit", shininess=50)
    assert rmse_percent(r.depth, sc.depth, mask) < 1.7  # least squares: 7.98
    sc, mask, _ = shiny("sphere", 129, 10, 0.3)
    r = hjvision.differential_ps(sc.images, LIGHTS, mask, grid=sc.grid,
                                 separation="blinn_phong_fit", shininess=10)
    assert rmse_percent(r.depth, sc.depth, mask) < 1.0  # least squares: 5.49


def test_lambertian_fit_recovers_a_single_highlight_exactly():
    rng = np.random.default_rng(0)
    lights = np.asarray(LIGHTS.directions())
    normals = rng.normal(size=(6, 7, 3)) * [0.2, 0.2, 0.0] + [0.0, 0.0, 1.0]
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    diffuse = 0.6 * np.einsum("kc,hwc->khw", lights, normals)
    specular = np.zeros_like(diffuse)
    specular[2, 3, 4] = 0.3
    sep = lambertian_fit(diffuse + specular, lights, threshold=0.01)
    assert np.allclose(sep.diffuse, diffuse) and np.allclose(sep.specular, specular)
    assert sep.alpha[3, 4] == 0.0 and sep.alpha.sum() == sep.alpha.size - 1


def test_blinn_phong_fit_recovers_k_s():
    sc, mask, spec = shiny("sphere", 65, 10, 0.3)
    sep = blinn_phong_fit(sc.images, LIGHTS.directions(), mask, 10.0, threshold=0.0)
    error = np.abs(sep.specular - spec)[:, mask]
    assert error.mean() < 0.008 and error.max() < 0.12  # of specular parts up to 0.3


def test_separations_refuse_what_they_cannot_do():
    sc, mask, spec = shiny("sphere", 33, 20, 0.5)
    with pytest.raises(InputError, match="at least 4 images"):
        lambertian_fit(sc.images[:3], LIGHTS.directions()[:3])
    with pytest.raises(InputError, match="alpha"):
        Separation(sc.images, spec, np.full(mask.shape, 2.0))
    with pytest.raises(InputError, match="unknown separation"):
        hjvision.differential_ps(sc.images, LIGHTS, mask, grid=sc.grid, separation="magic",
                                 shininess=20)
