"""Level-set segmentation at 512^2, 1024^2, 2048^2: ``segment`` vs SimpleITK, same run.

At every size the solvers get the same image, the same speed and the same initial front:

- image: the rhombus |x| + |y| <= 1.5/sqrt(2) on [-2, 2]^2 (``scene.shapes`` at N^2),
  intensities 0.2 / 0.8, blurred by 2 pixels (a soft edge, no noise);
- speed: c1 = 1 / (1 + (|grad(G * I)| / k)^2), G of 2 pixels (the step's own velocity),
  k = (N - 1) / 1023 (``edge_scale``): the gradient is per unit length on a domain of
  fixed size, so k keeps c the same function of the pixels at every size (the speed of
  the 1024^2 case; with k = 1 the edge is weaker at 512^2 and both solvers leak out);
- initial front: the circle of radius 0.25 at the centre (v0 its signed distance);
- ours: ``segment`` on the sparse field (``sparse_field=True``: the nodes next to the
  front and one distance layer each side) with c and with c~, CFL 1 (the front moves
  half a node per iteration, as ITK's), stopping at |v_t| < 0.01 on the front (E_inf
  per unit time); also with the defaults (CFL 0.5, tol 0.1), and the full grid (llf,
  c, CFL 1, same tol) at 512^2 for its masks and its cost per node;
- SimpleITK: ``ShapeDetectionLevelSetImageFilter`` (Malladi-Sethian-Vemuri on ITK's
  sparse field) on the same c as feature image, initial level set -v0 in pixels (ITK is
  negative inside), no curvature term, propagation scaling 1, stopping at RMS change
  below 0.02 (ITK's examples) or 5000 iterations.

Reported per row: iterations, total time, time per iteration, Dice against the exact
mask, the nodes of the mask missed and the nodes added outside it (which side of the
edge the front stopped on), the ratios to SimpleITK's times, and the time per
iteration per front node (the nodes with a 4-neighbour on the other side of the final
front, 2x its length in nodes): constant when the work follows the front, as it
should, and growing with the area on the full grid. Writes benchmarks/results/segment.json.
Run: ``.venv/bin/python benchmarks/bench_segment.py [--sizes 512,1024,2048]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import machine_info, peak_rss_mb, print_table, write_results  # noqa: E402

from hjvision.grid import Grid  # noqa: E402
from hjvision.plugins.levelset import (  # noqa: E402
    initial_levelset,
    normal_speed,
    pixel_errors,
    segment,
)
from hjvision.plugins.steps.scene_shapes import SceneShapes  # noqa: E402

SIZES = (512, 1024, 2048)
FULL_GRID_UP_TO = 512
SIGMA, MU, TOL, CFL = 2.0, 2.0, 0.01, 1.0
START = [{"type": "circle", "center": (0.0, 0.0), "radius": 0.25}]


def scene(n):
    images, grid, gt = SceneShapes(shape=(n, n), foreground=0.8, background=0.2,
                                   blur=2.0).generate()
    return images[0], grid, gt


def edge_scale(n) -> float:
    return (n - 1) / 1023.0


def dice(seg, gt):
    return float(pixel_errors(seg, gt, Grid(gt.shape))["dice"])


def front_nodes(seg) -> int:
    cross = np.zeros(seg.shape, dtype=bool)
    d = seg[1:] != seg[:-1]
    cross[1:] |= d
    cross[:-1] |= d
    d = seg[:, 1:] != seg[:, :-1]
    cross[:, 1:] |= d
    cross[:, :-1] |= d
    return int(cross.sum())


def row(method, n, iterations, converged, total, seg, gt):
    return {"method": method, "size": n, "iterations": iterations, "converged": converged,
            "total_s": total, "per_iteration_ms": 1e3 * total / max(iterations, 1),
            "dice": dice(seg, gt), "front_nodes": front_nodes(seg),
            "p_err_rel": abs(int(seg.sum()) - int(gt.sum())) / int(gt.sum()),
            # which side of the edge the front stopped on: Dice counts a node missing
            # inside as more than one added outside (2(E - k)/(2E - k) < 2E/(2E + k))
            "nodes_inside_missed": int(np.count_nonzero(gt & ~seg)),
            "nodes_outside_added": int(np.count_nonzero(seg & ~gt))}


def run_ours(image, grid, gt, label, **params):
    params = {"velocity": "c1", "mu": MU, "sigma": SIGMA, "direction": "expand",
              "edge_scale": edge_scale(image.shape[0]), "max_iterations": 50000, **params}
    small = SceneShapes(shape=(64, 64)).generate()  # compile the kernels outside the timing
    segment(small[0][0], START, grid=small[1], **params)
    t0 = time.perf_counter()
    result = segment(image, START, grid=grid, **params)
    total = time.perf_counter() - t0
    return row(label, image.shape[0], result.iterations, result.converged, total,
               result.segmentation, gt), result.segmentation


def run_simpleitk(speed, v0, dx, gt):
    try:
        import SimpleITK as sitk
    except ImportError:
        return {"method": "SimpleITK ShapeDetection", "skipped": "pip install SimpleITK"}, None
    feature = sitk.GetImageFromArray(speed.astype(np.float32))
    initial = sitk.GetImageFromArray((-v0 / dx).astype(np.float32))  # pixels, < 0 inside
    f = sitk.ShapeDetectionLevelSetImageFilter()
    f.SetPropagationScaling(1.0)
    f.SetCurvatureScaling(0.0)
    f.SetMaximumRMSError(0.02)
    f.SetNumberOfIterations(5000)
    t0 = time.perf_counter()
    out = f.Execute(initial, feature)
    total = time.perf_counter() - t0
    iterations = int(f.GetElapsedIterations())
    seg = sitk.GetArrayFromImage(out) < 0
    r = row("SimpleITK ShapeDetection", gt.shape[0], iterations, iterations < 5000, total,
            seg, gt)
    r["rms_change"] = float(f.GetRMSChange())
    return r, seg


def run_size(n) -> list[dict]:
    image, grid, gt = scene(n)
    speed = -normal_speed(image, grid, velocity="c1", mu=MU, sigma=SIGMA,
                          edge_scale=edge_scale(n))  # c >= 0
    v0 = initial_levelset(START, grid)
    rows = []
    itk, itk_seg = run_simpleitk(speed, v0, grid.dx, gt)
    sparse = {"sparse_field": True, "cfl": CFL, "tol": TOL}
    r, seg_c = run_ours(image, grid, gt, "segment sparse field, c", **sparse)
    rows.append(r)
    r, _ = run_ours(image, grid, gt, "segment sparse field, c~", extended=True, **sparse)
    rows.append(r)
    r, _ = run_ours(image, grid, gt, "segment sparse field, c, defaults (cfl 0.5, tol 0.1)",
                    sparse_field=True)
    rows.append(r)
    if n <= FULL_GRID_UP_TO:
        r, seg_full = run_ours(image, grid, gt, "segment full grid llf, c", cfl=CFL, tol=TOL)
        r["nodes_differing_from_sparse_field_c"] = int(np.count_nonzero(seg_full != seg_c))
        rows.append(r)
    rows.append(itk)
    if itk_seg is not None:
        rows[0]["nodes_differing_from_itk"] = int(np.count_nonzero(seg_c != itk_seg))
    for r in rows:
        if "skipped" not in r:
            r["us_per_iteration_per_front_node"] = (1e3 * r["per_iteration_ms"]
                                                    / max(r["front_nodes"], 1))
            if "skipped" not in itk:
                r["per_iteration_vs_itk"] = r["per_iteration_ms"] / itk["per_iteration_ms"]
                r["total_vs_itk"] = r["total_s"] / itk["total_s"]
    return rows


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)))
    args = parser.parse_args(argv if argv is not None else [])
    start = machine_info()
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        rows += run_size(n)
        print(f"  {n}: done (load {os.getloadavg()[0]:.2f})", flush=True)
    print("segmentation of the rhombus (expansion), same speed and initial front per size")
    print_table(rows, ["size", "method", "iterations", "converged", "total_s",
                       "per_iteration_ms", "total_vs_itk", "per_iteration_vs_itk", "dice",
                       "us_per_iteration_per_front_node", "nodes_inside_missed",
                       "nodes_outside_added", "nodes_differing_from_itk",
                       "nodes_differing_from_sparse_field_c"])
    payload = {"sizes": args.sizes, "sigma": SIGMA, "mu": MU, "tol": TOL, "cfl": CFL,
               "rows": rows, "peak_rss_mb": peak_rss_mb(), "machine_at_start": start,
               "load_average_at_end": [round(x, 2) for x in os.getloadavg()]}
    write_results("segment", payload)
    return payload


if __name__ == "__main__":
    main(sys.argv[1:])
