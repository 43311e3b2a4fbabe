"""semi_lagrangian: the local search over the controls against trying all of them."""

import numpy as np
import pytest

from hjvision.plugins.schemes.stationary.semi_lagrangian import SemiLagrangian

from .sfs_cases import OBLIQUE, VERTICAL, errors, orders, problem

SIZES = (65, 129, 257)


def _solve(search, light, n, surface="sphere", disc=0.3):
    pb, exact = problem(surface, n, light, disc=disc)
    result = SemiLagrangian(directions=32, radii=8, search=search).solve(pb)
    assert result.converged and np.isfinite(result.u[pb.mask]).all()
    return result, exact, pb.mask


@pytest.mark.slow
@pytest.mark.parametrize("light,reference", [
    (OBLIQUE, [3.793e-3, 1.850e-3, 7.799e-4]),
    (VERTICAL, [3.974e-3, 2.088e-3, 1.033e-3]),
], ids=["oblique", "vertical"])
def test_local_search_gives_the_fixed_point_of_the_full_search(light, reference):
    local, full = [], []
    for n in SIZES:
        a, exact, mask = _solve("local", light, n)
        b, _, _ = _solve("all", light, n)
        local.append(errors(a.u, exact, mask))
        full.append(errors(b.u, exact, mask))
        # a subset of the controls: never below the full search's fixed point, and
        # above it at a few nodes only (by at most 10 % of the max error, 5e-4 here)
        d = (a.u - b.u)[mask]
        assert d.min() >= -1e-12
        assert d.max() < 0.12 * np.abs(b.u - exact)[mask].max()
    local, full = np.array(local), np.array(full)
    assert local[:, 0] == pytest.approx(reference, rel=0.01)
    assert local == pytest.approx(full, rel=1e-3)
    assert np.all(orders(local[:, 0]) > 0.9)


@pytest.mark.slow
def test_local_search_on_the_whole_vase():
    # unbounded slope at the silhouette: the nodes next to the edge try every control
    local, full = [], []
    for n in SIZES:
        a, exact, mask = _solve("local", VERTICAL, n, "vase", None)
        b, _, _ = _solve("all", VERTICAL, n, "vase", None)
        local.append(errors(a.u, exact, mask))
        full.append(errors(b.u, exact, mask))
        d = (a.u - b.u)[mask]
        assert d.min() >= -1e-12 and d.max() < 0.05 * full[-1][1]
    assert np.array(local)[:, 0] == pytest.approx([2.542e-2, 2.177e-2, 1.801e-2], rel=1e-3)
    assert np.array(local) == pytest.approx(np.array(full), rel=1e-3)


@pytest.mark.slow
def test_local_search_in_perspective_is_the_full_search():
    # the perspective cycle with the same descent (seeded by b* = (f p, 1 + x . p) / W):
    # the same depths to rounding on the whole vase, no boundary data
    import hjvision

    from .sfs_cases import perspective_scene

    for n, reference in ((33, 2.1948e-2), (65, 1.0070e-2), (129, 5.0246e-3)):
        camera, light, sc, mask = perspective_scene("vase", n)
        depth = {}
        for search in ("local", "all"):
            r = hjvision.sfs(sc.images[0], light, mask, camera=camera, search=search,
                             directions=32, radii=8)
            assert r.converged and r.iterations == 3
            depth[search] = r.depth
        assert np.nanmax(np.abs(depth["local"] - depth["all"])) < 1e-12
        assert np.abs(depth["local"] - sc.depth)[mask].mean() == pytest.approx(reference,
                                                                              rel=1e-3)
