"""Reinitialisation of v to a signed distance (fast sweeping), on demand and every N."""

from __future__ import annotations

import numpy as np
import pytest

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.plugins.levelset import redistance, segment
from hjvision.plugins.steps.scene_shapes import SceneShapes

START = [{"type": "circle", "center": (0.0, 0.0), "radius": 0.25}]


def test_a_plane_becomes_its_distance_exactly():
    """Exact for a front along the columns; a tilted front is exact where both upwind
    neighbours lie in the grid (near the borders the distance is to the part of the
    line inside the image, not to the whole line)."""
    grid = Grid.from_bounds((41, 61), x=(-1, 2), y=(-1, 1))
    X, Y = grid.mesh()
    np.testing.assert_allclose(redistance(7.0 * (X - 0.2), grid), X - 0.2, atol=1e-12)
    # a tilted front: exact on the diagonal, whose upwind neighbours stay in the grid
    d = (X + Y) / np.sqrt(2)
    out = redistance(3.0 * d, grid)
    assert abs(out[20, 20] - d[20, 20]) < 1e-12


def test_a_distorted_circle_keeps_its_front_and_gets_its_distance():
    grid = Grid.from_bounds((101, 101), x=(-1, 1), y=(-1, 1))
    X, Y = grid.mesh()
    exact = 0.5 - np.hypot(X, Y)
    d = redistance(4 * exact**3 + exact, grid)
    assert np.array_equal(d > 0, exact > 0)
    assert np.abs(d - exact).max() < 0.9 * grid.dx  # first order (measured 0.79 dx)
    near = np.abs(exact) < 0.2
    # measured 0.207 dx: the crossings of the grid lines by linear interpolation, on a
    # curved front of a cubic v (|v| / |grad v| gave 0.154 dx here, but has no bound
    # where central differences cancel: test_reinitialised_every_iteration_converges)
    assert np.abs(d - exact)[near].max() < 0.21 * grid.dx


@pytest.mark.slow
def test_every_n_iterations_keeps_v_a_distance_with_c():
    """With c the level sets pile up at the edge (median |grad v| 12 and 32 on the band
    at 102, 202 nodes); reinitialised every 10 iterations v stays a distance and the
    front stops on the sampled rhombus, as on the sparse field."""
    for n in (102, 202):
        images, grid, gt = SceneShapes(shape=(n, n)).generate()
        runs = [segment(images[0], START, grid=grid, sigma=0.0, truth=gt, reinitialize=k)
                for k in (0, 10)]
        slopes = []
        for r in runs:
            gx, gy = grid.gradient(r.levelset)
            slopes.append(np.median(np.hypot(gx, gy)[np.abs(r.levelset) < 3 * grid.dx]))
        assert slopes[0] > 10 and slopes[1] == pytest.approx(1.0, abs=0.2)
        assert runs[1].converged
        np.testing.assert_array_equal(runs[1].segmentation, gt)
    with pytest.raises(InputError, match="full grid"):
        segment(images[0], START, grid=grid, sparse_field=True, reinitialize=5)


def test_the_distance_next_to_a_thin_ridge_stays_within_a_cell():
    """A ridge of v one node wide: its central differences vanish at the ridge, where
    |v| / |grad v| would be unbounded; from the crossings it is half a cell here."""
    grid = Grid.from_bounds((21, 21), x=(-1, 1), y=(-1, 1))
    v = -np.ones(grid.shape)
    v[:, 10] = 1.0  # a ridge along one column: the front half-way to each neighbour
    d = redistance(v, grid)
    np.testing.assert_allclose(d[:, 10], 0.5 * grid.dx, atol=1e-15)
    np.testing.assert_allclose(d[:, 9], -0.5 * grid.dx, atol=1e-15)
    np.testing.assert_allclose(d[:, 0], -9.5 * grid.dx, atol=1e-12)


@pytest.mark.slow
def test_reinitialised_every_iteration_converges():
    """examples/segment_shapes.yaml on the full grid, reinitialised at every iteration:
    with |v| / |grad v| next to the front it diverged at iteration 23 (exit 2)."""
    import yaml

    from hjvision.pipeline import run_pipeline

    config = yaml.safe_load(open("examples/segment_shapes.yaml"))
    config["steps"][1].update(reinitialize=1, sparse_field=False)
    run = run_pipeline(config, write=False, record=False, show_progress=False)
    assert run.metrics["segment.converged"]
    assert run.metrics["segment.dice"] > 0.95  # measured 0.9575 (0.9347 without reinit)
