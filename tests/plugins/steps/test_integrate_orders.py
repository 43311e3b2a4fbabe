"""Every integrator through ``hjvision.integrate_normals`` (what the integrate step calls)
on the closed-form sphere, vase and peaks, orthographic and perspective: the orders of
the methods that integrate on the mask, and the distortion of the rectangle methods
(dct, frankot_chellappa) once the object does not fill the rectangle.

Scenes come from ``surface_geometry`` (the ray caster of scene.synthetic): orthographic
on the unit square, perspective with focal length 1.5 n and the base square over 90 % of
the image. Sphere and vase are cut to 0.9 of their support so that the slopes stay
bounded. Error: RMS after removing the mean, of the height (orthographic) or of the
log-depth (perspective: the depth up to its scale). Sizes 33, 65, 129 (Jacobi methods 17,
33, 65). The bounds are the measured last orders (docs/integration.md) less 0.1.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import hjvision
from hjvision.plugins.cameras.orthographic import Orthographic
from hjvision.plugins.scenes import surfaces
from hjvision.plugins.scenes.render import surface_geometry
from hjvision.registry import get_registry

pytestmark = pytest.mark.slow  # 3 sizes per case, Jacobi methods to tol 1e-12

METHODS = {"dct": {"use": "dct"},
           "frankot_chellappa": {"use": "frankot_chellappa", "boundary": "mirror"},
           "poisson": {"use": "poisson", "tol": 1e-12},
           "horn_brooks": {"use": "horn_brooks", "tol": 1e-12},
           "durou_courteille": {"use": "durou_courteille", "tol": 1e-12},
           "edge_preserving": {"use": "edge_preserving", "tol": 1e-12},
           "bilateral": {"use": "bilateral", "tol": 1e-10}}
JACOBI = ("horn_brooks", "durou_courteille")

# Last measured order (65 -> 129, Jacobi 33 -> 65) of the methods on the mask.
ORDERS = {
    ("orthographic", "sphere"): {"poisson": 2.00, "edge_preserving": 1.99, "bilateral": 1.84,
                                 "horn_brooks": 1.89, "durou_courteille": 1.98},
    ("orthographic", "vase"): {"poisson": 1.56, "edge_preserving": 1.77, "bilateral": 1.29,
                               "horn_brooks": 0.95, "durou_courteille": 2.03},
    ("orthographic", "peaks"): {"poisson": 1.99, "edge_preserving": 1.99, "bilateral": 1.76,
                                "horn_brooks": 1.98, "durou_courteille": 1.98, "dct": 1.99,
                                "frankot_chellappa": 1.99},
    ("perspective", "sphere"): {"poisson": 1.81, "edge_preserving": 1.78, "bilateral": 1.74,
                                "horn_brooks": 0.56, "durou_courteille": 1.14},
    ("perspective", "vase"): {"poisson": 1.23, "edge_preserving": 1.46, "bilateral": 1.27,
                              "horn_brooks": 0.75, "durou_courteille": 2.09},
    ("perspective", "peaks"): {"poisson": 1.96, "edge_preserving": 1.96, "bilateral": 1.97,
                               "horn_brooks": 2.03, "durou_courteille": 2.01},
}
CASES = [(camera, surface, method) for (camera, surface), table in ORDERS.items()
         for method in table]
# The rectangle methods where the object does not fill the rectangle: every case but
# the orthographic peaks (perspective: the base square covers 90 % of the image).
DISTORTED = [(camera, surface, method) for camera, surface in ORDERS
             if (camera, surface) != ("orthographic", "peaks")
             for method in ("dct", "frankot_chellappa")]


def scene(surface, n, camera):
    cam = (get_registry().create("camera", {"use": "perspective", "focal_length": 1.5 * n})
           if camera == "perspective" else Orthographic())
    g = surface_geometry(surface, (n, n), cam)
    mask = g.mask.copy()
    if surface in ("sphere", "vase"):
        X, Y = g.points[..., 0], g.points[..., 1]
        with np.errstate(invalid="ignore"):
            mask &= surfaces.surface(surface)(np.where(mask, X / 0.9, 0.0),
                                              np.where(mask, Y / 0.9, 0.0))[3]
    return g, cam, mask


@functools.cache
def errors(method, surface, camera):
    out = []
    for n in (17, 33, 65) if method in JACOBI else (33, 65, 129):
        g, cam, mask = scene(surface, n, camera)
        normals = np.where(mask[..., None], g.normals, np.nan)
        result = hjvision.integrate_normals(normals, mask, method=METHODS[method],
                                            camera=cam, grid=g.grid)
        got, truth = ((result.integral, np.log(g.depth)) if camera == "perspective"
                      else (result.depth, g.depth))
        e = got[mask] - truth[mask]
        out.append(float(np.sqrt(np.mean((e - e.mean()) ** 2))))
    return out


def last_order(e):
    return float(np.log2(e[-2] / e[-1]))


@pytest.mark.parametrize("camera, surface, method", CASES)
def test_order_on_the_mask(camera, surface, method):
    e = errors(method, surface, camera)
    assert last_order(e) > ORDERS[camera, surface][method] - 0.1, e
    assert e[-1] < 6e-3  # the largest measured: horn_brooks on the vase, 5.5e-3


@pytest.mark.parametrize("camera, surface, method", DISTORTED)
def test_rectangle_methods_distort_an_object_that_does_not_fill_the_rectangle(camera, surface,
                                                                             method):
    rectangle, on_mask = errors(method, surface, camera), errors("poisson", surface, camera)
    assert rectangle[-1] > 3 * on_mask[-1], (rectangle, on_mask)
    assert last_order(rectangle) < 1.4, rectangle
