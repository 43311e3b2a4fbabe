"""The Durou talk's integration table in trend: RMSE and CPU time on a discontinuous surface.

The surface (pixel units, 256 x 256 by default) is a smooth bump of 30 px with a crack:
along x = 0, y < 0 the lower-left quadrant is raised by -0.6 y, from 0 at the crack's
tip to 77 px at the border. Its exact gradient is given away from the crack, so the
field is non-integrable exactly there; every integrator gets the same (p, q) on the full
rectangle. RMSE (pixels) after removing the mean offset, best CPU time of 3 runs
(numba kernels compiled before timing). The talk's figures (its own discontinuous
surface, so only the trend compares): direct quadratic (Simchony, here ``dct``) 9.47 /
0.23 s; iterative non-quadratic (Durou et al. 2009) 2.87 / 81.3 s; the edge-preserving
method 0.49 / 0.32 s. ``bilateral`` runs from its default edge-preserving start and, as
``bilateral:least_squares``, from the reference implementation's least-squares start.

Run: ``.venv/bin/python benchmarks/integration_table.py [n]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from _common import print_table, write_results

TALK = {"dct": (9.47, 0.23), "edge_preserving:iterated": (2.87, 81.3),
        "edge_preserving": (0.49, 0.32)}


def crack(n):
    from hjvision.grid import Grid

    grid = Grid.pixels((n, n))
    X, Y = grid.mesh()
    s = n / 256
    f = 30 * s * np.exp(-((X - 20 * s) ** 2 + (Y + 10 * s) ** 2) / (2 * (60 * s) ** 2))
    lower = (X < 0) & (Y < 0)
    z = f + np.where(lower, -0.6 * Y, 0.0)
    p = -(X - 20 * s) / (60 * s) ** 2 * f
    q = -(Y + 10 * s) / (60 * s) ** 2 * f + np.where(lower, -0.6, 0.0)
    return grid, z, p, q, np.ones((n, n), bool)


def main(n: int = 256) -> dict:
    from hjvision.registry import get_registry

    grid, z, p, q, mask = crack(n)
    methods = [("dct", {}), ("frankot_chellappa", {}), ("poisson", {}),
               ("horn_brooks", {"tol": 1e-6}), ("durou_courteille", {"tol": 1e-6}),
               ("edge_preserving", {}),
               ("edge_preserving:iterated", {"a": 20.0, "iterations": 10}),
               ("bilateral", {}), ("bilateral:least_squares", {"init": "least_squares"})]
    registry = get_registry()
    small = crack(16)
    rows = []
    for label, params in methods:
        integrator = registry.create("scheme", {"use": label.split(":")[0], **params})
        integrator.integrate(*small[2:4], small[4], small[0])  # compile
        times = []
        slow = ("durou_courteille", "horn_brooks", "bilateral:least_squares")
        for _ in range(1 if label in slow else 3):
            start = time.process_time()
            out = integrator.integrate(p, q, mask, grid)
            times.append(time.process_time() - start)
        e = out.depth - z
        rmse = float(np.sqrt(np.mean((e - e.mean()) ** 2)))
        talk = TALK.get(label, (None, None))
        rows.append({"method": label, "rmse_px": rmse, "cpu_s": min(times),
                     "talk_rmse": talk[0], "talk_cpu_s": talk[1],
                     "params": dict(integrator.params),
                     "reweightings": out.info.get("reweightings"),
                     "cg_iterations": out.info.get("iterations")})
        print(f"{label}: rmse {rmse:.3f} px, cpu {min(times):.3f} s", flush=True)
    poisson = next(row["cpu_s"] for row in rows if row["method"] == "poisson")
    for row in rows:
        row["x_poisson"] = row["cpu_s"] / poisson
    print(f"\n{n}x{n} crack surface; talk's figures beside (its own surface and machine); "
          f"x_poisson: CPU time over poisson's in this run")
    print_table(rows, ["method", "rmse_px", "cpu_s", "x_poisson", "reweightings",
                       "talk_rmse", "talk_cpu_s"])
    payload = {"n": n, "rows": rows}
    path = write_results("integration_table", payload)
    print(f"wrote {path}")
    return payload


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 256)
