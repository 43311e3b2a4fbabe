"""Measured convergence orders of the HJ schemes on the Osher-Shu Burgers problem.

H = (p + q + 1)^2 / 2, v0 = -cos(pi (x + y) / 2), periodic on [-2, 2]^2 (and the 1D
version -cos(pi x) on [-1, 1]); exact solution by characteristics (hj.evolve). Before
the kink (t = 0.5 / pi^2) every scheme shows its formal order; after it
(t = 1.5 / pi^2) the convergent ones converge and only Lax-Wendroff overshoots.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from hj_cases import KINK, errors, evolve, observed_orders, overshoot  # noqa: E402

SIZES_2D = (40, 80, 160)
SIZES_1D = (50, 100, 200, 400)

# scheme spec, CFL, allowed band of the observed L1 orders before the kink
SMOOTH = {
    "llf": ({"use": "llf"}, 0.5, (0.9, 1.2)),
    "lax_wendroff": ({"use": "lax_wendroff"}, 0.5, (1.85, 2.2)),
    # CFL 0.1 so that the O(dt^3) of TVD-RK3 stays below the O(h^5) of WENO5.
    "weno5": ({"use": "weno5"}, 0.1, (4.0, 6.0)),
    "filtered": ({"use": "filtered", "eps0": 20.0}, 0.5, (1.85, 2.2)),
    "adaptive_filtered": ({"use": "adaptive_filtered"}, 0.5, (1.85, 2.2)),
    "adaptive_filtered_1d_indicator": (
        {"use": "adaptive_filtered", "indicator": {"use": "weno_1d"}}, 0.5, (1.85, 2.2)),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", SMOOTH, ids=list(SMOOTH))
def test_orders_before_the_kink_2d(case):
    spec, cfl, (lo, hi) = SMOOTH[case]
    l1, linf = zip(*(errors(*evolve(spec, n, 0.5 * KINK, cfl=cfl)) for n in SIZES_2D),
                   strict=True)
    orders = observed_orders(l1)
    assert np.all(orders >= lo) and np.all(orders <= hi), f"L1 orders {orders}"
    assert np.all(observed_orders(linf) > lo - 0.5), f"Linf orders {observed_orders(linf)}"


@pytest.mark.slow
@pytest.mark.parametrize("case", ["llf", "lax_wendroff", "weno5", "adaptive_filtered"])
def test_orders_before_the_kink_1d(case):
    spec, cfl, (lo, hi) = SMOOTH[case]
    l1 = [errors(*evolve(spec, n, 0.5 * KINK, cfl=cfl, one_d=True))[0] for n in SIZES_1D]
    orders = observed_orders(l1)
    assert np.all(orders >= lo) and np.all(orders <= hi), f"L1 orders {orders}"


# after the kink: scheme spec, CFL, smallest allowed L1 order
AFTER = {
    "llf": ({"use": "llf"}, 0.5, 0.9),
    "weno5": ({"use": "weno5"}, 0.5, 1.5),
    "filtered": ({"use": "filtered", "eps0": 20.0}, 0.5, 1.5),
    "adaptive_filtered": ({"use": "adaptive_filtered"}, 0.5, 1.5),
}


@pytest.fixture(scope="module")
def after_kink():
    """Solutions at t = 1.5 / pi^2 for every scheme and 2D grid (computed once)."""
    specs = {**{k: v[:2] for k, v in AFTER.items()}, "lax_wendroff": ({"use": "lax_wendroff"},
                                                                       0.5)}
    return {name: [evolve(spec, n, 1.5 * KINK, cfl=cfl) for n in SIZES_2D]
            for name, (spec, cfl) in specs.items()}


@pytest.mark.parametrize("case", AFTER, ids=list(AFTER))
@pytest.mark.slow
def test_convergent_schemes_converge_after_the_kink_without_overshoot(after_kink, case):
    runs = after_kink[case]
    l1 = [errors(v, e)[0] for v, e in runs]
    assert np.all(observed_orders(l1) >= AFTER[case][2]), f"L1 orders {observed_orders(l1)}"
    linf = [errors(v, e)[1] for v, e in runs]
    assert np.all(np.diff(linf) < 0), f"Linf errors {linf}"
    # no new extremum: the kink is the maximum of v and none of them rises above it
    assert all(overshoot(v, e) <= 1e-9 for v, e in runs)


@pytest.mark.slow
def test_lax_wendroff_alone_oscillates_after_the_kink(after_kink):
    runs = after_kink["lax_wendroff"]
    over = [overshoot(v, e) for v, e in runs]
    # stays bounded (no blow-up) but rises above the exact maximum by >= 1e-2 on every grid
    assert all(1e-2 < o < 0.2 for o in over), over
    # a row across the kinks: Lax-Wendroff adds total variation, the filtered schemes do not
    def tv_excess(v, e):
        return np.abs(np.diff(v[0])).sum() - np.abs(np.diff(e[0])).sum()

    assert all(tv_excess(v, e) > 0.02 for v, e in runs)
    for name in ("filtered", "adaptive_filtered"):
        assert all(tv_excess(v, e) <= 1e-12 for v, e in after_kink[name])


@pytest.mark.slow
def test_filtered_schemes_beat_the_monotone_scheme_after_the_kink(after_kink):
    for k in range(len(SIZES_2D)):
        llf = errors(*after_kink["llf"][k])[0]
        for name in ("filtered", "adaptive_filtered"):
            assert errors(*after_kink[name][k])[0] < 0.5 * llf
