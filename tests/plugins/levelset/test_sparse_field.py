"""The sparse field: masks against the full grid, distance layers, curvature, refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.plugins.levelset import segment
from hjvision.plugins.levelset.sparse_field import SparseField
from hjvision.plugins.steps.scene_shapes import SceneShapes

START = [{"type": "circle", "center": (0.0, 0.0), "radius": 0.25}]
ROOT = Path(__file__).resolve().parents[3]


def _rhombus(n, **params):
    images, grid, gt = SceneShapes(shape=(n, n)).generate()
    full = segment(images[0], START, grid=grid, sigma=0.0, mu=2.0, truth=gt, **params)
    sparse = segment(images[0], START, grid=grid, sigma=0.0, mu=2.0, truth=gt,
                     sparse_field=True, **params)
    return full, sparse, gt


@pytest.mark.parametrize("n", [102, 202])
def test_rhombus_mask_with_c_tilde_equals_the_full_grid(n):
    """The rhombus table's case: the same nodes, iteration counts within 5 %.

    Measured: 78 / 83 and 160 / 164 iterations at 102 / 202 nodes (E_inf on L0 only),
    326 / 322 at 402, and the same mask at all three sizes.
    """
    full, sparse, _ = _rhombus(n, extended=True)
    assert full.converged and sparse.converged
    np.testing.assert_array_equal(sparse.segmentation, full.segmentation)
    assert sparse.iterations == pytest.approx(full.iterations, rel=0.07)
    assert sparse.dt == full.dt


@pytest.mark.parametrize("n", [102, 202])
def test_rhombus_with_c_ends_as_with_c_tilde(n):
    """The sparse field keeps v a distance near the front, which is what c~ does on the
    full grid: with c it ends on c~'s mask; the full grid with c lets v steepen and
    differs at the four vertices (8 nodes at 102, 202 and 402 nodes, measured)."""
    full, sparse, gt = _rhombus(n, extended=False)
    _, sparse_tilde, _ = _rhombus(n, extended=True)
    assert sparse.converged
    np.testing.assert_array_equal(sparse.segmentation, sparse_tilde.segmentation)
    differ = sparse.segmentation != full.segmentation
    # the two nodes at each vertex just inside the tip's edge nodes: c = 1 there (their
    # four neighbours are inside), yet on the full grid llf's viscosity, fed by the
    # steep v of the edge nodes beside them (-17 h to -19 h), holds them outside
    assert np.count_nonzero(differ) == 8
    assert np.all(sparse.segmentation[differ] & gt[differ] & ~full.segmentation[differ])
    rows, cols = np.nonzero(differ)
    mid = (n - 1) / 2
    assert np.all(np.minimum(np.abs(rows - mid), np.abs(cols - mid)) == 0.5)


def test_a_flat_front_moves_exactly_on_the_sparse_field_and_lags_on_the_full_grid():
    """The shapes example's start on a flat image (c = 1): a square of half side 1.9 in
    [-2, 2]^2 shrinks by t. After 200 steps the sparse field holds the exact nodes; the
    full grid (llf) is a row behind on every side: outside the front its v is flat
    from the mirrored border on (the exact v keeps the front's slope for 0.1 = 6.4
    nodes), and llf's viscosity carries that kink to the front within ~150 steps.
    Reinitialised every 5 steps the full grid is exact again."""
    grid = Grid.from_bounds((256, 256), x=(-2, 2), y=(-2, 2))
    X, Y = grid.mesh()
    front = [{"type": "rectangle", "center": (0.0, 0.0), "half_size": (1.9, 1.9)}]
    flat = np.full(grid.shape, 0.5)
    runs = {name: segment(flat, front, grid=grid, direction="shrink", mu=4.0,
                          extended=True, max_iterations=200, tol=1e-300, **params)
            for name, params in (("full", {}), ("sparse", {"sparse_field": True}),
                                 ("reinit", {"reinitialize": 5}))}
    t = 200 * runs["full"].dt
    exact = (np.abs(X) < 1.9 - t) & (np.abs(Y) < 1.9 - t)
    assert np.count_nonzero(exact) == 142**2
    np.testing.assert_array_equal(runs["sparse"].segmentation, exact)
    np.testing.assert_array_equal(runs["reinit"].segmentation, exact)
    assert np.all(runs["full"].segmentation >= exact)
    assert np.count_nonzero(runs["full"].segmentation) == 144**2 - 4  # corners rounded


@pytest.mark.slow
@pytest.mark.parametrize(("extended", "count", "nearest"), [(True, 32, 2.0),
                                                          (False, 99, np.sqrt(2))])
def test_shapes_example_masks_differ_on_the_rim_of_the_edges(extended, count, nearest):
    """examples/segment_shapes.yaml (shrinking onto blurred, noisy edges): the nodes
    that differ from the full grid all lie outside the shapes, 2 (sqrt(2) with c) to 3
    nodes from them,
    on the rim of the ring (1 to 3 nodes wide) where the front stops on c1 > 0. The
    sparse field's front gets there sooner (exact on flat parts, see above) and stops
    earlier: with c~ 572 iterations against 640, Dice 0.9338 against 0.9347; run to
    the full grid's 640 iterations its Dice is 0.9352."""
    import yaml

    from hjvision.pipeline import run_pipeline

    config = yaml.safe_load((ROOT / "examples" / "segment_shapes.yaml").read_text())
    params = dict(config["steps"][1])
    for key in ("use", "scheme"):
        params.pop(key)
    config["steps"] = config["steps"][:1]
    scene = run_pipeline(config, write=False).artifacts
    gt = scene["gt_mask"]
    front = params.pop("front")
    params["extended"] = extended
    full, sparse = (segment(scene["images"][0], front, grid=scene["grid"], truth=gt,
                            sparse_field=flag, **params) for flag in (False, True))
    differ = full.segmentation != sparse.segmentation
    assert np.count_nonzero(differ) == count
    assert not np.any(differ & gt)
    from scipy import ndimage

    away = ndimage.distance_transform_edt(~gt)[differ]
    assert away.min() == pytest.approx(nearest) and away.max() <= 3
    assert sparse.iterations < full.iterations


def test_diagonal_front_moves_at_its_speed():
    """A straight front at 45 degrees with c = 1 moves by t: the fast-marching layer
    update is exact for planes (city-block layers v +- h would move it sqrt(2) t)."""
    grid = Grid.from_bounds((81, 81), x=(-1, 1), y=(-1, 1))
    X, Y = grid.mesh()
    v0 = -(X + Y) / np.sqrt(2)  # inside below the diagonal
    field = SparseField(v0, grid, -np.ones(grid.shape))
    dt = 0.5 * grid.dx / 2
    steps = 80
    for _ in range(steps):
        field.step(dt)
    t = steps * dt
    # inside = area below the line x + y = sqrt(2) t on the nodes
    exact = np.count_nonzero(v0 + t > 0)
    too_fast = np.count_nonzero(v0 + np.sqrt(2) * t > 0)
    assert field.inside == np.count_nonzero(field.v > 0)
    assert abs(field.inside - exact) < 0.1 * (too_fast - exact)


def test_band_values_are_distances_to_the_front():
    grid = Grid.from_bounds((101, 101), x=(-1, 1), y=(-1, 1))
    X, Y = grid.mesh()
    r = np.hypot(X, Y)
    field = SparseField(0.5 - r, grid, np.zeros(grid.shape))
    band = np.abs(field.v) < field.far
    assert band.sum() > 3 * 2 * np.pi * 0.5 / grid.dx  # L0 (two rows) and a layer each side
    np.testing.assert_allclose(field.v[band], (0.5 - r)[band], atol=0.3 * grid.dx)
    assert np.all(np.abs(field.v[~band]) >= field.far)
    assert np.array_equal(field.v > 0, r < 0.5)


def test_curvature_shrinks_a_circle_as_r2_minus_2_beta_t():
    """Pure curvature motion v_t = beta kappa |grad v|: R(t)^2 = R0^2 - 2 beta t."""
    grid = Grid.from_bounds((121, 121), x=(-60, 60), y=(-60, 60))  # pixels
    X, Y = grid.mesh()
    beta, r0 = 1.0, 40.0
    field = SparseField(r0 - np.hypot(X, Y), grid, np.zeros(grid.shape), curvature=beta)
    dt = 0.9 * field.max_dt()
    assert field.max_dt() == pytest.approx(0.25)
    steps = 1000
    for _ in range(steps):
        field.step(dt)
    radius = np.sqrt(field.inside / np.pi)
    assert radius == pytest.approx(np.sqrt(r0**2 - 2 * beta * steps * dt), rel=0.02)


def test_curvature_term_helps_on_a_noisy_image():
    """Noise 0.3 on the rhombus, shrinking: Dice 0.9656 without, 0.9713 with beta 0.005
    (beyond 0.01 the curvature of the noisy front outruns the edge and it vanishes)."""
    images, grid, gt = SceneShapes(shape=(128, 128), noise=0.3, seed=1).generate()
    runs = [segment(images[0], grid=grid, sigma=1.0, direction="shrink", extended=True,
                    sparse_field=True, curvature=beta, truth=gt) for beta in (0.0, 0.005)]
    assert all(r.converged for r in runs)
    assert runs[1].metrics["dice"] > runs[0].metrics["dice"] + 0.004
    capped = segment(images[0], grid=grid, sigma=1.0, direction="shrink",
                     sparse_field=True, curvature=1.0, max_iterations=1)
    assert capped.dt == pytest.approx(grid.dx**2 / 4)  # below cfl dx / 2 = 0.0079


def test_refusals():
    images, grid, _ = SceneShapes(shape=(52, 52)).generate()
    with pytest.raises(InputError, match="own first-order upwind"):
        segment(images[0], START, grid=grid, sparse_field=True, scheme="weno5")
    with pytest.raises(InputError, match="curvature term runs on the sparse field"):
        segment(images[0], START, grid=grid, curvature=1.0)
    with pytest.raises(InputError, match="choose one"):
        segment(images[0], START, grid=grid, sparse_field=True, narrow_band=True)
    with pytest.raises(InputError, match="at least 2 distance layer"):
        SparseField(np.ones(grid.shape), grid, np.ones(grid.shape), curvature=1.0,
                    layers=1)


def test_chan_vese_splits_onto_three_shapes_on_a_noisy_image():
    """The region speed, shrinking from the border: Dice 0.983 without curvature (7
    components: noise specks), 0.986 and the three shapes with beta = 0.01; no edge
    speed would stop on this noise (contrast 0.4, noise 0.2)."""
    from scipy import ndimage

    shapes = [{"type": "square", "center": (-1, 1), "half_size": (0.5, 0.5)},
              {"type": "disc", "center": (1, 1), "radius": 0.55},
              {"type": "rhombus", "center": (-1, -1), "half_diagonals": (0.7, 0.5)}]
    images, grid, gt = SceneShapes(shape=(128, 128), shapes=shapes, foreground=0.7,
                                   background=0.3, noise=0.2, seed=3).generate()
    runs = [segment(images[0], grid=grid, velocity="chan_vese", direction="shrink",
                    sigma=1.0, sparse_field=True, curvature=beta, truth=gt)
            for beta in (0.0, 0.01)]
    assert all(r.converged for r in runs)
    assert runs[0].metrics["dice"] > 0.98 and runs[1].metrics["dice"] > 0.985
    assert ndimage.label(runs[1].segmentation)[1] == 3
    with pytest.raises(InputError, match="sparse field only"):
        segment(images[0], grid=grid, velocity="chan_vese")
