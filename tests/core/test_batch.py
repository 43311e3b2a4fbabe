"""Sweeps without Dask: the sweep file, point validation, the table, resume, converge.

The points run here one after the other (``workers=0``), through the same code as on a
cluster; tests/core/test_batch_dask.py runs them on real clusters.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from hjvision.batch import load_sweep, run_sweep
from hjvision.batch.engine import Job, run_jobs
from hjvision.errors import InputError
from hjvision.pipeline import run_pipeline

BASE = {"version": 1, "name": "burgers-small",
        "steps": [{"use": "hj.evolve", "shape": [20, 20], "hamiltonian": {"use": "burgers"},
                   "initial": {"name": "burgers_cos"}, "boundary": "periodic",
                   "t_final": 0.05, "scheme": {"use": "llf"}, "log_every": 0}]}


def write_sweep(tmp_path, axes, **extra):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(BASE))
    sweep = {"version": 1, "name": "small", "base": "base.yaml", "axes": axes, **extra}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(sweep, sort_keys=False))
    return path


AXES = {"steps[0].scheme.use": ["llf", "lax_wendroff"], "steps[0].cfl": [0.25, 0.5]}


def test_points_are_the_product_of_the_axes_with_readable_ids(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, AXES))
    assert [p.id for p in sweep.points] == ["000-llf-0.25", "001-llf-0.5",
                                            "002-lax_wendroff-0.25", "003-lax_wendroff-0.5"]
    assert sweep.points[2].config["steps"][0]["scheme"] == {"use": "lax_wendroff"}
    assert sweep.points[2].config["steps"][0]["cfl"] == 0.25
    assert len({p.config_hash for p in sweep.points}) == 4
    zipped = load_sweep(write_sweep(tmp_path, AXES, combine="zip"))
    assert [p.values for p in zipped.points] == [
        {"steps[0].scheme.use": "llf", "steps[0].cfl": 0.25},
        {"steps[0].scheme.use": "lax_wendroff", "steps[0].cfl": 0.5}]


def test_a_dataset_axis_has_one_point_per_folder(tmp_path):
    for name in ("b_obj", "a_obj"):
        (tmp_path / "data" / name).mkdir(parents=True)
    (tmp_path / "data" / "not_a_folder").write_text("")
    sweep = load_sweep(write_sweep(tmp_path, {}, datasets={"path": "output",
                                                           "glob": "data/*"}))
    assert [p.id for p in sweep.points] == ["000-a_obj", "001-b_obj"]
    assert sweep.points[1].config["output"] == str((tmp_path / "data" / "b_obj").resolve())
    with pytest.raises(InputError, match="matches no folder"):
        load_sweep(write_sweep(tmp_path, {}, datasets={"path": "output", "glob": "nope/*"}))


@pytest.mark.parametrize("axes, message", [
    ({"steps[0].sheme.use": ["llf"]}, r"axis 'steps\[0\].sheme.use' is not in the config: "
                                      r"steps.0 has no key 'sheme'"),
    ({"steps[3].cfl": [0.5]}, r"steps is a list of 1 items, '3'"),
    ({"steps[0].cfl.x": [0.5]}, r"steps.0.cfl is a value"),
    ({"steps[0].cfl": []}, r"axes.steps\[0\].cfl: the list of values is empty"),
    ({"steps[0].cfl": 0.5}, r"the values must be a list"),
    ({}, "the sweep has no axes"),
])
def test_bad_axes_are_refused_with_the_path(tmp_path, axes, message):
    with pytest.raises(InputError, match=message) as err:
        load_sweep(write_sweep(tmp_path, axes))
    if "sheme" in str(axes):
        assert "did you mean 'scheme'" in err.value.hint


def test_every_point_is_validated_and_the_bad_ones_named_before_anything_runs(tmp_path):
    path = write_sweep(tmp_path, {"steps[0].cfl": [0.5, -1.0, 2.0],
                                  "steps[0].scheme.use": ["llf", "wenno5"]})
    with pytest.raises(InputError) as err:
        run_sweep(path, output=tmp_path / "out", workers=0)
    text = str(err.value)
    assert "4 of 6 points are not valid (nothing was run)" in text  # cfl 2.0 is allowed
    assert "point 002--1.0-llf (steps[0].cfl=-1.0, steps[0].scheme.use=llf)" in text
    assert "steps[0].cfl" in text and "did you mean 'weno5'" in text
    assert "point 000-" not in text and "point 004-" not in text
    assert not (tmp_path / "out").exists()


def test_unknown_sweep_keys_and_versions(tmp_path):
    with pytest.raises(InputError, match="did you mean 'axes'"):
        load_sweep(write_sweep(tmp_path, AXES, axis={}))
    with pytest.raises(InputError, match="'version' must be 1"):
        load_sweep(write_sweep(tmp_path, AXES, version=2))
    with pytest.raises(InputError, match="zip needs axes of equal length"):
        load_sweep(write_sweep(tmp_path, {**AXES, "seed": [1, 2, 3]}, combine="zip"))


@pytest.mark.slow
def test_the_table_holds_the_metrics_of_the_same_runs_done_one_by_one(tmp_path):
    path = write_sweep(tmp_path, AXES)
    result = run_sweep(path, output=tmp_path / "out", workers=0)
    assert [r.status for r in result.results] == ["ok"] * 4
    with open(tmp_path / "out" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["point"] for r in rows] == [p.id for p in result.sweep.points]
    assert list(rows[0])[:5] == ["point", "steps[0].scheme.use", "steps[0].cfl", "status",
                                 "time_s"]
    for point, row in zip(result.sweep.points, rows, strict=True):
        alone = run_pipeline(point.config, write=False, record=False)
        for name in ("hj.evolve.error_l1", "hj.evolve.error_linf", "hj.evolve.steps"):
            assert float(row[name]) == alone.metrics[name]  # every digit in the CSV
        saved = json.loads((tmp_path / "out" / point.id / "metrics.json").read_text())
        assert saved["config_hash"] == point.config_hash
        assert (tmp_path / "out" / point.id / "config.yaml").exists()
    assert rows[1]["steps[0].cfl"] == "0.5" and rows[2]["steps[0].scheme.use"] == "lax_wendroff"
    # the recording: each metric against the point index and each axis
    from rerun.chunk import RrdReader

    summary = RrdReader(tmp_path / "out" / "summary.rrd").store().summary()
    assert "/batch/metrics/hj.evolve.error_l1" in summary and "/batch/table" in summary
    # the same folder again: refused unless resume or force
    with pytest.raises(InputError, match="already holds files"):
        run_sweep(path, output=tmp_path / "out", workers=0)


def test_a_failing_point_is_reported_and_the_others_complete(tmp_path):
    # A valid config whose run fails: a data folder that does not exist.
    base = {"version": 1, "name": "load",
            "steps": [{"use": "scene.load", "path": str(tmp_path / "missing")}]}
    jobs = [Job("bad", base, tmp_path / "out" / "bad"),
            Job("good", BASE, tmp_path / "out" / "good")]
    bad, good = run_jobs(jobs, workers=0)
    assert bad.status == "failed" and "missing" in bad.error and bad.input_error
    assert good.status == "ok" and good.metrics["hj.evolve.error_l1"] > 0
    assert not (tmp_path / "out" / "bad").exists()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["good"]


def test_resume_runs_only_the_points_without_a_finished_run_of_the_same_config(tmp_path):
    path = write_sweep(tmp_path, AXES)
    out = tmp_path / "out"
    first = run_sweep(path, output=out, workers=0)
    ids = [p.id for p in first.sweep.points]
    # an interrupted sweep: one point never ran, one ran with another config, one left
    # a staging folder behind (its process died)
    import shutil

    shutil.rmtree(out / ids[1])
    saved = json.loads((out / ids[2] / "metrics.json").read_text())
    saved["config_hash"] = "0" * 64
    (out / ids[2] / "metrics.json").write_text(json.dumps(saved))
    (out / f".{ids[3]}.partial-999999").mkdir()
    before = (out / ids[0] / "metrics.json").stat().st_mtime_ns
    again = run_sweep(path, output=out, workers=0, resume=True)
    assert [r.status for r in again.results] == ["resumed", "ok", "ok", "resumed"]
    assert (out / ids[0] / "metrics.json").stat().st_mtime_ns == before
    assert not list(out.glob(".*partial*"))
    for a, b in zip(first.results, again.results, strict=True):
        assert a.metrics == b.metrics


def test_converge_runs_through_the_engine_with_the_numbers_of_a_direct_run(tmp_path):
    from hjvision.converge import run_convergence

    config = {"version": 1, "name": "burgers-1d",
              "steps": [{"use": "hj.evolve", "shape": [1, 10],
                         "initial": {"name": "burgers_cos_1d"}, "scheme": {"use": "llf"}}]}
    table = run_convergence(config, [20, 40], output=tmp_path / "c", record=False)
    for row in table.rows:
        direct = dict(config, steps=[dict(config["steps"][0], shape=[1, row.n])])
        metrics = run_pipeline(direct, write=False, record=False).metrics
        assert row.errors == {"error_l1": metrics["hj.evolve.error_l1"],
                              "error_linf": metrics["hj.evolve.error_linf"]}
    np.testing.assert_array_less(0.5, table.orders())


@pytest.mark.parametrize("path", sorted(
    (Path(__file__).resolve().parents[2] / "examples").glob("sweep_*.yaml")),
    ids=lambda p: p.stem)
def test_the_example_sweeps_are_valid(path):
    sweep = load_sweep(path)
    assert len(sweep.points) >= 5
    assert len({p.config_hash for p in sweep.points}) == len(sweep.points)
