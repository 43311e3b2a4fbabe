"""``outputs:``: which arrays are saved and in which precision, and the recording's size."""

from __future__ import annotations

import json
import warnings

import cv2
import numpy as np
import pytest

from hjvision.errors import InputError
from hjvision.outputs import use_first
from hjvision.pipeline import run_pipeline
from hjvision.testing import rrd_entities

PS = [{"use": "scene.synthetic", "surface": "vase", "shape": [32, 32]},
      {"use": "photometric_stereo"}, {"use": "integrate"}, {"use": "evaluate"}]


def _run(tmp_path, name, steps=PS, **top):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_pipeline({"version": 1, "name": name, "steps": steps, **top},
                            output=tmp_path / name, record=False)


def _files(folder):
    return sorted(p.name for p in folder.iterdir() if p.suffix == ".npy")


def test_a_file_left_out_is_absent_and_nothing_else_changes(tmp_path):
    full = _run(tmp_path, "full")
    some = _run(tmp_path, "some", outputs={"arrays": ["normals", "depth", "mask"]})
    assert _files(some.output) == ["depth.npy", "mask.npy", "normals.npy"]
    assert some.metrics == full.metrics
    for name in ("depth", "mask", "normals"):
        assert (some.output / f"{name}.npy").read_bytes() == \
            (full.output / f"{name}.npy").read_bytes()
    written = json.loads((some.output / "metrics.json").read_text())
    assert written["artifacts"] == ["mask.npy", "normals.npy", "depth.npy"]
    assert "images" in written["not_saved"] and "albedo" in written["not_saved"]
    # config.yaml, previews and the mesh do not depend on the choice
    assert sorted(p.name for p in (some.output / "previews").iterdir()) == \
        sorted(p.name for p in (full.output / "previews").iterdir())


def test_exclude_all_and_none(tmp_path):
    full = _run(tmp_path, "full")
    fewer = _run(tmp_path, "fewer", outputs={"exclude": ["images", "gt_normals"]})
    assert _files(fewer.output) == sorted(set(_files(full.output))
                                          - {"images.npy", "gt_normals.npy"})
    assert _files(_run(tmp_path, "none", outputs={"arrays": "none"}).output) == []
    assert _files(_run(tmp_path, "all", outputs={"arrays": "all"}).output) == \
        _files(full.output)


def test_float32_halves_the_floats_and_keeps_the_rest(tmp_path):
    full = _run(tmp_path, "full")
    single = _run(tmp_path, "single", outputs={"dtype": "float32"})
    assert single.metrics == full.metrics
    for name in _files(full.output):
        a, b = np.load(full.output / name), np.load(single.output / name)
        if a.dtype == np.float64:
            assert b.dtype == np.float32
            np.testing.assert_array_equal(b, a.astype(np.float32))
        else:
            assert b.dtype == a.dtype
            np.testing.assert_array_equal(a, b)


def test_unknown_artifact_names_are_refused_with_a_suggestion(tmp_path):
    with pytest.raises(InputError) as info:
        _run(tmp_path, "bad", outputs={"arrays": ["normal"]})
    assert "outputs.arrays" in str(info.value) and "did you mean 'normals'" in str(info.value)
    with pytest.raises(InputError, match="outputs.exclude"):
        _run(tmp_path, "bad", outputs={"exclude": ["imgs"]})
    with pytest.raises(InputError, match="outputs.dtype"):
        _run(tmp_path, "bad", outputs={"dtype": "float16"})


def test_images_of_a_loaded_data_set_are_not_saved_by_default(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    rng = np.random.default_rng(0)
    directions = [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.6, 0.8]]
    for k in range(3):
        cv2.imwrite(str(data / f"{k}.png"), rng.integers(50, 200, (12, 10), dtype=np.uint8))
    np.savetxt(data / "lights.txt", directions)
    steps = [{"use": "scene.load", "path": str(data), "layout": "folder"},
             {"use": "photometric_stereo"}]
    default = _run(tmp_path, "default", steps=steps)
    assert "images.npy" not in _files(default.output)
    assert {"normals.npy", "albedo.npy", "mask.npy"} <= set(_files(default.output))
    every = _run(tmp_path, "every", steps=steps, outputs={"arrays": "all"})
    assert np.load(every.output / "images.npy").shape == (3, 12, 10)


def test_written_config_has_use_first():
    config = {"steps": [{"surface": "vase", "use": "scene.synthetic",
                         "lights": {"directions": [], "use": "directional"}}]}
    assert list(use_first(config)["steps"][0]) == ["use", "surface", "lights"]
    assert list(use_first(config)["steps"][0]["lights"]) == ["use", "directions"]


def test_config_yaml_lists_use_first_in_every_step(tmp_path):
    result = _run(tmp_path, "ps")
    import yaml

    written = yaml.safe_load((result.output / "config.yaml").read_text())
    assert [next(iter(step)) for step in written["steps"]] == ["use"] * len(PS)
    assert next(iter(written["steps"][1]["method"])) == "use"


@pytest.mark.slow
def test_a_long_segmentation_recording_stays_under_a_stated_size(tmp_path):
    """1000 iterations at 128^2, the step asking for the level set at every iteration:
    ``every: 50`` keeps 21 frames (0, 50, ..., 1000) and ``max_image_size: 64`` halves
    each side, so run.rrd stays under 0.8 MB (21 full frames alone are 1.4 MB)."""
    steps = [{"use": "scene.shapes", "shape": [128, 128]},
             {"use": "segment", "sigma": 0.0, "tol": 1e-12, "max_iterations": 1000,
              "log_every": 1, "phi_every": 1,
              "front": [{"type": "circle", "radius": 0.25}]}]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_pipeline({"version": 1, "name": "long", "steps": steps,
                               "outputs": {"recording": {"every": 50, "max_image_size": 64}}},
                              output=tmp_path / "long")
    assert result.metrics["segment.iterations"] == 1000
    rrd = result.output / "run.rrd"
    rows = rrd_entities(rrd)
    assert rows["/levelset/phi"] == rows["/levelset/front"] == 21
    assert rows["/metrics/segment.E_inf"] == 1000 + 1  # every iteration, and the final value
    assert rrd.stat().st_size < 0.8e6
    from rerun.chunk import RrdReader

    widths = {row[0]["width"] for chunk in RrdReader(str(rrd)).store().stream()
              if chunk.entity_path == "/levelset/phi"
              for row in chunk.to_record_batch().column("Image:format").to_pylist()
              if row}
    assert widths == {64}
