"""Schemes of b . grad u = f: exactness on planes, first-order convergence on the sphere,
vase and peaks (orthographic height and perspective log-depth) with the coefficients of
exactly rendered images, loops and holes."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from hjvision.grid import Grid
from hjvision.plugins.cameras.orthographic import Orthographic
from hjvision.plugins.cameras.perspective import Perspective
from hjvision.plugins.lights.directional import Directional
from hjvision.plugins.reflectance.lambert import Lambert
from hjvision.plugins.scenes.render import render_scene
from hjvision.plugins.schemes.characteristics import SCHEMES, solve_pairs, solve_transport
from hjvision.plugins.schemes.characteristics.transport import ring

DIRS = [[0.3, 0.1, 0.95], [-0.2, 0.3, 0.93], [0.05, -0.35, 0.94]]
SIZES = {"orthographic": (41, 81, 161), "perspective": (48, 96, 192)}


@functools.cache
def scene(surface, n, camera_name):
    """Exact images of a closed-form surface, the true z and a mask where every image is
    lit and the slope is moderate (the sphere and vase rims have unbounded gradients)."""
    camera = Orthographic() if camera_name == "orthographic" else Perspective(
        focal_length=4.0 * n)  # the same field of view at every size
    sc = render_scene(surface, (n, n), Lambert(), camera, Directional(directions=DIRS))
    z = sc.depth if camera_name == "orthographic" else np.log(sc.depth)
    mask = sc.mask & (sc.images > 0).all(axis=0)
    if surface == "sphere":
        mask &= sc.normals[..., 2] > 0.6
    if surface == "vase":
        mask &= sc.normals[..., 2] > 0.5
    b, f = Lambert().ps_linear_coefficients(sc.images, sc.lights, camera, sc.grid)
    for a in (b, f, z, mask):
        a.flags.writeable = False  # shared by the tests through the cache
    return sc.grid, b, f, z, mask


def errors(surface, camera_name, scheme):
    dirichlet, anchored = [], []
    for n in SIZES[camera_name]:
        grid, b, f, z, mask = scene(surface, n, camera_name)
        r = solve_transport(b[0], f[0], mask, grid, np.where(mask, z, np.nan), scheme=scheme)
        assert r.converged and not r.holes.any()
        dirichlet.append(np.abs(r.u - z)[mask].max())
        r, choice = solve_pairs(b, f, mask, grid, scheme=scheme)
        assert r.converged
        assert r.holes.sum() <= 25  # rims of the perspective vase's mask only
        d = (r.u - z)[mask & ~r.holes]
        anchored.append(np.abs(d - d.mean()).max())
    return np.array(dirichlet), np.array(anchored)


# finest-grid max errors (two images + Dirichlet data, three images anchored), measured
BOUNDS = {
    ("orthographic", "sphere"): (0.0105, 0.0040),
    ("orthographic", "vase"): (0.0115, 0.0170),
    ("orthographic", "peaks"): (0.0150, 0.0190),
    ("perspective", "sphere"): (0.0025, 0.0010),
    ("perspective", "vase"): (0.0032, 0.0025),
    ("perspective", "peaks"): (0.0030, 0.0038),
}


@pytest.mark.slow
@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("surface", ["sphere", "vase", "peaks"])
@pytest.mark.parametrize("camera_name", ["orthographic", "perspective"])
def test_first_order_on_closed_form_surfaces(camera_name, surface, scheme):
    dirichlet, anchored = errors(surface, camera_name, scheme)
    # observed order over the factor 4 of refinement
    order_d = np.log2(dirichlet[0] / dirichlet[-1]) / 2
    order_a = np.log2(anchored[0] / anchored[-1]) / 2
    bound_d, bound_a = BOUNDS[(camera_name, surface)]
    assert dirichlet[-1] < bound_d
    assert anchored[-1] < bound_a
    assert order_d > 0.65, dirichlet
    assert order_a > 0.55, anchored
    assert np.all(np.diff(dirichlet) < 0) and np.all(np.diff(anchored) < 0)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("n", [9, 17, 33])
def test_planes_are_exact(scheme, n):
    """Bilinear interpolation and one-sided differences are exact on linear u."""
    grid = Grid.from_bounds((n, n + 4))
    X, Y = grid.mesh()
    disc = X**2 + Y**2 < 0.2
    u = 0.7 * X - 0.4 * Y + 0.1


    def field(angle, scale):  # directions that turn across the domain, |b| varying
        theta = angle + 1.5 * X * Y + X
        return (scale + X**2)[..., None] * np.stack([np.cos(theta), np.sin(theta)], -1)

    b = field(0.4, 0.5)
    f = 0.7 * b[..., 0] - 0.4 * b[..., 1]
    r = solve_transport(b, f, disc, grid, u, scheme=scheme)
    assert r.converged
    assert np.abs(r.u - u)[disc].max() < 1e-9
    b3 = np.stack([field(a, s) for a, s in ((0.2, 1.0), (2.0, 0.3), (4.0, 0.6))])
    f3 = 0.7 * b3[..., 0] - 0.4 * b3[..., 1]
    r, choice = solve_pairs(b3, f3, disc, grid, scheme=scheme)
    d = (r.u - u)[disc]
    assert np.abs(d - d.mean()).max() < 1e-9
    assert set(np.unique(choice[disc])) <= set(range(-1, 6))


def test_forward_and_backward_differ_with_dirichlet_data_only_by_the_direction():
    """With data on the whole edge, each follows its own end of the characteristic:
    different discrete solutions with the same first-order error."""
    grid, b, f, z, mask = scene("peaks", 81, "orthographic")
    edge = np.where(mask, z, np.nan)
    back = solve_transport(b[0], f[0], mask, grid, edge, scheme="sl_backward").u
    fwd = solve_transport(b[0], f[0], mask, grid, edge, scheme="sl_forward").u
    assert np.abs(back - fwd)[mask].max() > 1e-3
    assert 0.5 < np.abs(fwd - z)[mask].max() / np.abs(back - z)[mask].max() < 1.0


def test_a_hole_across_characteristics_is_solved_from_their_other_end():
    """A line without equations cuts characteristics; the pixels between it and the
    far edge take their data from that edge instead (no loop, a converged solve)."""
    grid, b, f, z, mask = scene("sphere", 81, "orthographic")
    b, f = b[0].copy(), f[0].copy()
    cut = np.zeros(mask.shape, bool)
    cut[40, 20:61] = True
    b[cut] = np.nan
    r = solve_transport(b, f, mask, grid, np.where(ring(mask), z, np.nan))
    assert r.converged and r.sweeps < 20
    assert r.holes.sum() == np.count_nonzero(cut & mask & ~ring(mask))
    solved = mask & ~r.holes
    assert np.abs(r.u - z)[solved].max() < 0.02
    assert np.abs(r.u - z)[r.holes].max() < 0.03  # filled from the neighbours


def test_zero_b_is_no_equation():
    grid, b, f, z, mask = scene("sphere", 41, "orthographic")
    b = b[0].copy()
    b[20, 20] = 0.0
    r = solve_transport(b, f[0], mask, grid, np.where(ring(mask), z, np.nan))
    assert r.holes.sum() == 1 and r.holes[20, 20]
    assert abs(r.u[20, 20] - z[20, 20]) < 0.02


def test_data_inside_the_mask_are_taken_where_the_equations_stop():
    """With a full depth map as data, a pixel without equation is held at its value and
    the pixels around it take their data from there."""
    grid, b, f, z, mask = scene("sphere", 41, "orthographic")
    b = b[0].copy()
    b[20, 20] = 0.0
    r = solve_transport(b, f[0], mask, grid, np.where(mask, z, np.nan))
    assert not r.holes.any() and r.fixed[20, 20] and r.u[20, 20] == z[20, 20]
