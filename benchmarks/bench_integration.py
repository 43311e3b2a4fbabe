"""Normal integration: dct against the DCT floor, poisson on a masked megapixel.

- ``dct`` on n x n grids (256 to 2048) against ``scipy.fft.dctn`` + ``idctn`` of one
  array of the same size with the same transform options, measured in the same run: the
  ratio is what the rest of the method costs (aim: <= 1.5).
- ``poisson`` on a disc of about 1 Mpx inside a 1130 x 1130 grid (aim: < 2 s), beside
  ``dct`` on the same grid (the fast solver that distorts a non-rectangular object) and
  on a quarter of the pixels (the cost should grow linearly).
- ``edge_preserving`` (aim at 1 Mpx: < 2 s) and ``bilateral`` on the 1024 x 1024 crack
  surface of ``integration_table.py``, each beside ``poisson`` timed in the same child:
  time ratio, RMSE in pixels, reweightings.

Each case runs in a forked child (``_common.isolated``); its peak RSS is measured from
the moment its inputs exist (``rss_inputs_mb``), so the difference is the method's own.
"""

from __future__ import annotations

import os

import numpy as np
from _common import isolated, peak_rss_mb, print_table, reset_peak_rss, timeit, write_results

DCT_SIZES = (256, 512, 1024, 2048)
POISSON_SIDE = 1130  # the inscribed disc holds 1.0 Mpx


def surface(grid):
    """Exact gradient of a smooth surface (the content does not change the cost)."""
    X, Y = grid.mesh()
    g = np.exp(-4 * (X**2 + Y**2))
    p = g * (-8 * X * np.cos(3 * X) - 3 * np.sin(3 * X))
    q = g * (-8 * Y) * np.cos(3 * X) + 0.1
    return p, q


def dct_case(n: int, repeat: int) -> dict:
    from scipy import fft

    from hjvision.grid import Grid
    from hjvision.plugins.schemes.integration.dct import DCT

    grid = Grid.from_bounds((n, n))
    p, q = surface(grid)
    mask = np.ones(grid.shape, bool)
    integrator = DCT()
    x = np.random.default_rng(0).normal(size=grid.shape)

    def floor():
        spectrum = fft.dctn(x, type=2, norm="ortho", workers=-1)
        fft.idctn(spectrum, type=2, norm="ortho", overwrite_x=True, workers=-1)

    floor_best, floor_median = timeit(floor, repeat)
    reset_peak_rss()
    inputs_mb = peak_rss_mb()
    best, median = timeit(lambda: integrator.integrate(p, q, mask, grid), repeat)
    return {"n": n, "pixels": n * n, "rss_inputs_mb": inputs_mb,
            "peak_rss_mb": peak_rss_mb(), "dct_best_s": best, "dct_median_s": median,
            "floor_best_s": floor_best, "floor_median_s": floor_median,
            "ratio_best": best / floor_best, "ratio_median": median / floor_median}


def poisson_case(side: int, solver: str, repeat: int) -> dict:
    from hjvision.grid import Grid
    from hjvision.plugins.schemes.integration.dct import DCT
    from hjvision.plugins.schemes.integration.poisson import Poisson

    grid = Grid.from_bounds((side, side), x=(-1.0, 1.0), y=(-1.0, 1.0))
    X, Y = grid.mesh()
    mask = X**2 + Y**2 < 1.0
    p, q = surface(grid)
    integrator = Poisson(solver=solver)
    reset_peak_rss()
    inputs_mb = peak_rss_mb()
    best, median = timeit(lambda: integrator.integrate(p, q, mask, grid), repeat)
    peak_mb = peak_rss_mb()
    info = integrator.integrate(p, q, mask, grid).info
    dct_best, dct_median = timeit(lambda: DCT().integrate(p, q, mask, grid), repeat)
    return {"solver": solver, "grid": f"{side}x{side}", "unknowns": int(mask.sum()),
            "best_s": best, "median_s": median, "iterations": info["iterations"],
            "relative_residual": info["relative_residual"],
            "tol": integrator.params.tol, "dct_same_grid_best_s": dct_best,
            "ratio_to_dct_best": best / dct_best, "rss_inputs_mb": inputs_mb,
            "peak_rss_mb": peak_mb}


def discontinuity_case(n: int, method: str, params: dict, repeat: int) -> dict:
    from integration_table import crack

    from hjvision.registry import get_registry

    grid, z, p, q, mask = crack(n)
    registry = get_registry()
    poisson = registry.create("scheme", {"use": "poisson"})
    integrator = registry.create("scheme", {"use": method, **params})
    small = crack(16)
    integrator.integrate(small[2], small[3], small[4], small[0])  # compile
    poisson_best, _ = timeit(lambda: poisson.integrate(p, q, mask, grid), 3)
    reset_peak_rss()
    inputs_mb = peak_rss_mb()
    out = []
    best, median = timeit(lambda: out.append(integrator.integrate(p, q, mask, grid)), repeat)
    e = out[-1].depth - z
    return {"method": method, "params": params, "grid": f"{n}x{n}", "best_s": best,
            "median_s": median, "poisson_best_s": poisson_best,
            "ratio_to_poisson": best / poisson_best,
            "rmse_px": float(np.sqrt(np.mean((e - e.mean()) ** 2))),
            "reweightings": out[-1].info.get("reweightings"),
            "cg_iterations": out[-1].info.get("iterations"), "rss_inputs_mb": inputs_mb,
            "peak_rss_mb": peak_rss_mb()}


DISCONTINUITY_CASES = (("edge_preserving", {}, 3), ("bilateral", {}, 3),
                       ("bilateral", {"init": "least_squares"}, 1))


def discontinuity_rows(n: int = 1024) -> list[dict]:
    rows = [isolated(discontinuity_case, n, method, params, repeat)[0]
            for method, params, repeat in DISCONTINUITY_CASES]
    print(f"\ndiscontinuity-preserving integrators on the {n}x{n} crack surface, "
          "poisson in the same child")
    print_table(rows, ["method", "params", "best_s", "poisson_best_s", "ratio_to_poisson",
                       "rmse_px", "reweightings", "rss_inputs_mb", "peak_rss_mb"])
    return rows


def main() -> dict:
    load_start = [round(x, 2) for x in os.getloadavg()]
    # Compile the numba kernels once so that no case pays for it.
    isolated(dct_case, 64, 1)
    isolated(poisson_case, 64, "ruge_stuben", 1)

    dct_rows = []
    for n in DCT_SIZES:
        row, _ = isolated(dct_case, n, 5 if n < 2048 else 3)
        dct_rows.append(row)
    print("dct vs scipy.fft dctn + idctn (same size, same options, same run)")
    print_table(dct_rows, ["n", "dct_best_s", "floor_best_s", "ratio_best", "ratio_median",
                           "rss_inputs_mb", "peak_rss_mb"])

    poisson_rows = []
    for side, solver in ((POISSON_SIDE // 2, "ruge_stuben"), (POISSON_SIDE, "ruge_stuben"),
                         (POISSON_SIDE, "smoothed_aggregation")):
        row, _ = isolated(poisson_case, side, solver, 3)
        poisson_rows.append(row)
    print("\npoisson on a disc (AMG-preconditioned CG), dct on the same grid as baseline")
    print_table(poisson_rows, ["solver", "grid", "unknowns", "best_s", "median_s",
                               "iterations", "ratio_to_dct_best", "rss_inputs_mb", "peak_rss_mb"])
    small, large = poisson_rows[0], poisson_rows[1]
    scaling = (large["best_s"] / small["best_s"]) / (large["unknowns"] / small["unknowns"])
    print(f"\npoisson time per unknown, 1 Mpx vs 0.25 Mpx: {scaling:.2f} (1 = linear)")

    discontinuity = discontinuity_rows()
    payload = {"load_average_start": load_start, "dct": dct_rows, "poisson": poisson_rows,
               "poisson_linear_scaling": scaling, "discontinuity": discontinuity,
               "aims": {"dct_ratio_max": 1.5, "poisson_1mpx_s_max": 2.0,
                        "edge_preserving_1mpx_s_max": 2.0}}
    path = write_results("integration", payload)
    print(f"wrote {path}")
    return payload


if __name__ == "__main__":
    main()
