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

The two Jacobi methods (``horn_brooks``, ``durou_courteille``) need O(n^2) sweeps: at
256^2 each takes minutes to reach tol 1e-6. They run on the same surface at n / 2 (the
``n`` column; the surface is scaled with n, so its RMSE in pixels halves too), beside
``poisson`` at n / 2 (the ``x_poisson`` of those rows is against that run), and once at n
capped at ``JACOBI_CAP`` sweeps (``converged`` says whether the cap was hit).

Run: ``.venv/bin/python benchmarks/integration_table.py [n]``.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from _common import print_table, write_results

TALK = {"dct": (9.47, 0.23), "edge_preserving:iterated": (2.87, 81.3),
        "edge_preserving": (0.49, 0.32)}
JACOBI = ("horn_brooks", "durou_courteille")
JACOBI_CAP = 50_000  # sweeps at full size: 0.28 ms each at 256^2 here, about 15 s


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


def _row(registry, label, params, n, repeat):
    grid, z, p, q, mask = crack(n)
    integrator = registry.create("scheme", {"use": label.split(":")[0], **params})
    small = crack(16)
    integrator.integrate(*small[2:4], small[4], small[0])  # compile
    times = []
    for _ in range(repeat):
        start = time.process_time()
        out = integrator.integrate(p, q, mask, grid)
        times.append(time.process_time() - start)
    e = out.depth - z
    rmse = float(np.sqrt(np.mean((e - e.mean()) ** 2)))
    talk = TALK.get(label, (None, None))
    sweeps = out.info.get("sweeps")
    maxiter = dict(integrator.params).get("maxiter")
    row = {"method": label, "n": n, "rmse_px": rmse, "cpu_s": min(times),
           "talk_rmse": talk[0], "talk_cpu_s": talk[1], "params": dict(integrator.params),
           "reweightings": out.info.get("reweightings"),
           "cg_iterations": out.info.get("iterations"), "sweeps": sweeps,
           "converged": None if sweeps is None else bool(sweeps < maxiter)}
    print(f"{label} at {n}: rmse {rmse:.3f} px, cpu {min(times):.3f} s"
          + (f", {sweeps} sweeps" if sweeps is not None else ""), flush=True)
    return row


def main(n: int = 256) -> dict:
    from hjvision.registry import get_registry

    half = n // 2
    methods = [("dct", {}, n, 3), ("frankot_chellappa", {}, n, 3), ("poisson", {}, n, 3),
               ("poisson", {}, half, 3),
               ("horn_brooks", {"tol": 1e-6}, half, 1),
               ("durou_courteille", {"tol": 1e-6}, half, 1),
               ("horn_brooks", {"tol": 1e-6, "maxiter": JACOBI_CAP}, n, 1),
               ("durou_courteille", {"tol": 1e-6, "maxiter": JACOBI_CAP}, n, 1),
               ("edge_preserving", {}, n, 3),
               ("edge_preserving:iterated", {"a": 20.0, "iterations": 10}, n, 3),
               ("bilateral", {}, n, 3),
               ("bilateral:least_squares", {"init": "least_squares"}, n, 1)]
    registry = get_registry()
    rows = [_row(registry, label, params, size, repeat)
            for label, params, size, repeat in methods]
    poisson = {row["n"]: row["cpu_s"] for row in rows if row["method"] == "poisson"}
    for row in rows:
        row["x_poisson"] = row["cpu_s"] / poisson[row["n"]]
    print(f"\n{n}x{n} crack surface (Jacobi methods also at {half}x{half}, the surface "
          f"scaled; at {n} capped at {JACOBI_CAP} sweeps); talk's figures beside (its own "
          "surface and machine); x_poisson: CPU time over poisson's at the same n")
    print_table(rows, ["method", "n", "rmse_px", "cpu_s", "x_poisson", "reweightings",
                       "sweeps", "converged", "talk_rmse", "talk_cpu_s"])
    payload = {"n": n, "jacobi_cap": JACOBI_CAP, "load_average_end": list(os.getloadavg()),
               "rows": rows}
    path = write_results("integration_table", payload)
    print(f"wrote {path}")
    return payload


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 256)
