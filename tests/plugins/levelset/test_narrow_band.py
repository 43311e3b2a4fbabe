"""The narrow band: packed tiles near the front against the full-grid step."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from hjvision.hj import HJProblem, cfl_dt
from hjvision.plugins.hamiltonians import extended_eikonal
from hjvision.plugins.hamiltonians.eikonal import Eikonal
from hjvision.plugins.hamiltonians.extended_eikonal import ExtendedEikonal
from hjvision.plugins.levelset import initial_levelset, normal_speed, segment
from hjvision.plugins.levelset import segmentation as S
from hjvision.plugins.schemes.hj.llf import LocalLaxFriedrichs
from hjvision.plugins.steps.scene_shapes import SceneShapes

START = [{"type": "circle", "center": (0.0, 0.0), "radius": 0.25}]
SHAPES = [{"type": "square", "center": (-1, 1), "half_size": (0.5, 0.5)},
          {"type": "disc", "center": (1, 1), "radius": 0.55},
          {"type": "rhombus", "center": (-1, -1), "half_diagonals": (0.7, 0.5)},
          {"type": "rectangle", "center": (1, -1), "half_size": (0.6, 0.3), "angle": 30.0}]


def _first_steps(image, grid, scheme, count, *, extended, direction="expand", front=START,
                 tile=8):
    """(full-grid advance result, narrow-band advance result) after ``count`` steps."""
    speed = normal_speed(image, grid, sigma=0.0, direction=direction)
    v0 = initial_levelset(front, grid, direction)
    h = (ExtendedEikonal() if extended else Eikonal()).with_speed(speed)
    dt = cfl_dt(grid, h, v0, 0.5)
    full = S._full_grid(v0.copy(), grid, scheme, HJProblem(grid, h, "neumann"), dt)
    band = S._narrow_band(v0.copy(), grid, scheme, h, speed, dt, tile=tile,
                          extended=extended, interpolation="nearest", boundary="neumann")
    for k in range(count):
        a, b = full(k * dt), band(k * dt)
    return a, b


@pytest.mark.parametrize("extended", [False, True])
@pytest.mark.parametrize("case", ["expand", "shrink"])
def test_narrow_band_step_equals_the_full_grid_step_near_the_front(case, extended):
    """Within the margin argument the packed tiles give the full-grid values exactly.

    The shrinking front starts three cells inside the image border: the tiles there get
    their ghost rows from the boundary condition as the full-grid pad does.
    """
    if case == "expand":
        images, grid, _ = SceneShapes(shape=(96, 96)).generate()
        runs = _first_steps(images[0], grid, LocalLaxFriedrichs(), 6, extended=extended)
    else:
        images, grid, _ = SceneShapes(shape=(96, 96), shapes=SHAPES).generate()
        runs = _first_steps(images[0], grid, LocalLaxFriedrichs(), 6, extended=extended,
                            direction="shrink", front=None)
    (v_full, *full), (v_band, *band) = runs
    near = np.abs(v_full) < 3 * grid.dx
    assert near.sum() > 100
    np.testing.assert_array_equal(v_band[near], v_full[near])
    np.testing.assert_array_equal(v_band > 0, v_full > 0)
    e_inf, e_1, inside, finite = band
    assert e_inf == full[0] and inside == full[2] and finite
    assert e_1 == pytest.approx(full[1], rel=1e-12)  # summed tile by tile, not row by row


@pytest.mark.parametrize("extended", [False, True])
@pytest.mark.parametrize("integrator", ["tvd_rk2", "tvd_rk3"])
def test_narrow_band_multistage_step_equals_the_full_grid_step(integrator, extended):
    """Every stage reads the margin: the tiles give the full-grid values up to rounding.

    Not bit for bit as with euler: measured, 2 of 280 nodes near the front differ by
    one unit in the last place (1.5e-16 relative) after 6 steps, the stages' sums
    being rounded differently where a node sits at another column of the packed array.
    """
    images, grid, _ = SceneShapes(shape=(96, 96)).generate()
    scheme = LocalLaxFriedrichs(time_integrator=integrator)
    (v_full, *full), (v_band, *band) = _first_steps(images[0], grid, scheme, 6,
                                                    extended=extended)
    near = np.abs(v_full) < 3 * grid.dx
    assert near.sum() > 100
    np.testing.assert_allclose(v_band[near], v_full[near], rtol=1e-14, atol=1e-17)
    np.testing.assert_array_equal(v_band > 0, v_full > 0)
    assert band[0] == pytest.approx(full[0], rel=1e-12) and band[2] == full[2]


@pytest.mark.parametrize("integrator", ["euler", "tvd_rk2", "tvd_rk3"])
def test_narrow_band_skips_c_tilde_only_where_no_kept_value_reads_it(integrator,
                                                                      monkeypatch):
    """c~ left out on the margin's outer ring (the margin over the stages) changes no
    bit against c~ computed on every margin node but the outermost."""
    images, grid, _ = SceneShapes(shape=(96, 96)).generate()
    scheme = LocalLaxFriedrichs(time_integrator=integrator)
    (_, *_), (v_ring, *ring) = _first_steps(images[0], grid, scheme, 8, extended=True)
    original = extended_eikonal.extended_velocity_tiles
    monkeypatch.setattr(extended_eikonal, "extended_velocity_tiles",
                        lambda c, p, band, interp, ring=1: original(c, p, band, interp, 1))
    (_, *_), (v_one, *one) = _first_steps(images[0], grid, scheme, 8, extended=True)
    np.testing.assert_array_equal(v_ring, v_one)
    assert ring == one


@pytest.mark.parametrize("tile", [7, 8, 13])
def test_narrow_band_statistics_on_overlapping_tiles_equal_the_full_grid(tile):
    """Tiles that do not divide the grid overlap at the far border (the owned part only
    counts); the front three cells inside the border crosses the border tiles' edge
    rows and columns, which take the scalar path of the statistics."""
    images, grid, _ = SceneShapes(shape=(101, 94), shapes=SHAPES).generate()
    for count in (1, 5):
        (v_full, *full), (v_band, *band) = _first_steps(
            images[0], grid, LocalLaxFriedrichs(), count, extended=False,
            direction="shrink", front=None, tile=tile)
        np.testing.assert_array_equal(v_band > 0, v_full > 0)
        e_inf, e_1, inside, finite = band
        assert e_inf == full[0] and inside == full[2] and finite == full[3]
        assert e_1 == pytest.approx(full[1], rel=1e-12)  # summed tile by tile


@pytest.mark.slow
@pytest.mark.parametrize("extended", [False, True])
@pytest.mark.parametrize("n", [102, 202])
def test_narrow_band_segments_the_rhombus_as_the_full_grid(n, extended):
    images, grid, gt = SceneShapes(shape=(n, n)).generate()
    full, band = [segment(images[0], START, grid=grid, sigma=0.0, mu=2.0, extended=extended,
                          narrow_band=nb, tile=16, scheme=LocalLaxFriedrichs(), truth=gt)
                  for nb in (False, True)]
    assert full.converged and band.converged
    np.testing.assert_array_equal(band.segmentation, full.segmentation)
    for name in ("p_err_rel", "p_err_1", "dice"):
        assert band.metrics[name] == full.metrics[name]


@pytest.mark.parametrize("extended", [False, True])
@pytest.mark.slow
def test_narrow_band_on_the_shapes_differs_by_a_node_at_most(extended):
    """Frozen v ahead of the front reaches it through the scheme's diffusion only.

    Measured on the four shapes at 128^2 with tiles of 16: one node differs (Dice
    0.94239 vs 0.94226 with c~, 0.94513 vs 0.94526 with c); the rhombus is exact.
    With c~ that node is a single pixel left inside between the shapes (a fifth
    component of one node), so the count of components is checked on the full grid only.
    """
    images, grid, gt = SceneShapes(shape=(128, 128), shapes=SHAPES).generate()
    full, band = [segment(images[0], grid=grid, sigma=0.0, mu=2.0, extended=extended,
                          direction="shrink", narrow_band=nb, tile=16,
                          scheme=LocalLaxFriedrichs(), truth=gt) for nb in (False, True)]
    assert full.converged and band.converged
    assert np.count_nonzero(band.segmentation != full.segmentation) <= 1
    assert abs(band.metrics["dice"] - full.metrics["dice"]) <= 2e-4
    assert ndimage.label(full.segmentation)[1] == 4
    _, sizes = np.unique(ndimage.label(band.segmentation)[0], return_counts=True)
    assert np.sort(sizes[1:])[-4:].min() > 500  # the four shapes, whatever else is left
