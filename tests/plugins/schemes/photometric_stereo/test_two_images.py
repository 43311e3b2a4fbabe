"""PS2: two images and a known albedo, the candidate normals chosen by the least curl,
against the differential two-image solver on the same data."""

from __future__ import annotations

import numpy as np
import pytest

import hjvision
from hjvision.errors import InputError
from hjvision.plugins.lights.directional import Directional
from hjvision.plugins.reflectance.lambert import Lambert
from hjvision.plugins.scenes.render import render_scene
from hjvision.plugins.schemes.photometric_stereo.two_images import TwoImages

LIGHTS = Directional(directions=[[0.3, 0.1, 0.95], [-0.2, 0.3, 0.93]])


def rmse_percent(depth, gt, mask):
    d, g = depth[mask], gt[mask]
    d = d + np.mean(g - d)
    return 100 * np.sqrt(np.mean((d - g) ** 2)) / np.ptp(g)


def scene(surface, n, noise=0.0):
    sc = render_scene(surface, (n, n), Lambert(albedo=0.7), None, LIGHTS, noise=noise,
                      seed=1)
    mask = sc.mask & (sc.images > 0).all(axis=0) & (sc.normals[..., 2] > 0.3)
    return sc, mask


def angles(normals, truth, mask):
    cos = np.clip(np.einsum("...i,...i->...", normals, truth), -1.0, 1.0)
    return np.degrees(np.arccos(cos))[mask]


# (surface): finest-grid depth RMSE % of PS2 + poisson, differential two images + edge
MEASURED = {"sphere": (0.0069, 0.871), "vase": (0.0193, 0.981), "peaks": (0.0403, 0.376)}


@pytest.mark.slow
@pytest.mark.parametrize("surface", list(MEASURED))
def test_least_curl_picks_the_true_candidates(surface):
    ps2, dps = [], []
    for n in (65, 129, 257):
        sc, mask = scene(surface, n)
        r = hjvision.photometric_stereo(sc.images, LIGHTS, mask, method="two_images",
                                        albedo=0.7)
        assert r.diagnostics["method"] == "two_images" and r.diagnostics["pieces"] >= 2
        wrong = angles(r.normals, sc.normals, mask) > 15.0  # the mirrored candidate
        # a few pixels of the band where the candidates meet may follow a neighbour
        assert np.count_nonzero(wrong) <= 0.0025 * mask.sum()  # peaks at 65: 9 of 4225
        # away from the band where the two candidates meet, the normals are exact
        assert np.median(angles(r.normals, sc.normals, mask)) < 1e-6
        z = hjvision.integrate_normals(r.normals, mask, grid=sc.grid)
        ps2.append(rmse_percent(z.depth, sc.depth, mask))
        d = hjvision.differential_ps(sc.images, LIGHTS, mask, grid=sc.grid,
                                     boundary=sc.depth)
        dps.append(rmse_percent(d.depth, sc.depth, mask))
    bound_ps2, bound_dps = MEASURED[surface]
    assert ps2[-1] < 1.2 * bound_ps2 and dps[-1] < 1.05 * bound_dps
    # noise-free normals integrated at second order, against the first-order transport
    assert np.all(np.array(ps2) < 0.25 * np.array(dps))
    assert np.log2(dps[0] / dps[-1]) / 2 > 0.9


@pytest.mark.slow
@pytest.mark.parametrize("surface,noise,ps2_bound,dps_bound", [
    ("vase", 0.01, 0.6, 1.95),    # measured 0.545 and 1.906
    ("peaks", 0.005, 4.5, 0.8),   # measured 4.216 and 0.759: PS2 loses pieces' signs
])
def test_noise_the_two_solvers_side_by_side(surface, noise, ps2_bound, dps_bound):
    """With noise the curl no longer decides the sign of every piece (peaks: ~5 % of
    the pixels take the mirrored normal); the differential solver has its edge data
    and no sign to choose."""
    sc, mask = scene(surface, 129, noise=noise)
    r = TwoImages(albedo=0.7).solve(sc.images, LIGHTS.directions(), mask)
    z = hjvision.integrate_normals(r.normals, mask, grid=sc.grid)
    d = hjvision.differential_ps(sc.images, LIGHTS, mask, grid=sc.grid, boundary=sc.depth)
    ps2, dps = rmse_percent(z.depth, sc.depth, mask), rmse_percent(d.depth, sc.depth, mask)
    assert ps2 < ps2_bound and dps < dps_bound


def test_three_images_are_least_squares():
    sc = render_scene("sphere", (33, 33), Lambert(albedo=0.6), None,
                      Directional(directions=[[0.3, 0.1, 0.95], [-0.2, 0.3, 0.93],
                                              [0.0, -0.3, 0.95]]))
    r = TwoImages(albedo=0.9).solve(sc.images, sc.lights.directions(), sc.mask)
    assert r.diagnostics["method"] == "least_squares"
    lit = sc.mask & (sc.images > 0).all(axis=0)
    assert np.allclose(r.albedo[lit], 0.6)


def test_parallel_lights_are_refused():
    images = np.ones((2, 4, 4)) * 0.5
    with pytest.raises(InputError, match="parallel"):
        TwoImages().solve(images, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]),
                          np.ones((4, 4), bool))
