"""Fuzzing the command line: configs of every registered step, raw files, bad data,
broken plugins. Every case exits 0 or 2 (never 1), shows no traceback, writes nothing
outside its output folder and leaves no staging."""

from __future__ import annotations

import json
import os
import shutil
import uuid

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from hjvision.registry import get_registry
from hjvision.testing import run_cli, write_distribution

from .conftest import FUZZ, check_outcome, run_main

WEIRD = st.sampled_from([
    None, True, 0, -1, 1, 3, 10**30, 2**70, 1e308, -1e-308, 0.5, "", "x", "../..", "/proc",
    "*.png", "\x00", [], [0], [1, 2], [3, 3], [-1, 5], [[1, 2]], {}, {"use": "llf"},
    {"use": "nope"}, {"use": 3}, "é" * 50, [None], {"a": {"b": []}},
])


def _steps():
    return sorted(get_registry().names("step"))


def _fields(step: str) -> list[str]:
    cls = get_registry().get("step", step)
    return sorted(cls.Params.model_fields) + ["unknown_key"]


@st.composite
def step_configs(draw):
    names = _steps()
    steps = []
    for _ in range(draw(st.integers(1, 3))):
        name = draw(st.sampled_from(names))
        step = {"use": name}
        fields = _fields(name)
        for field in draw(st.lists(st.sampled_from(fields), max_size=3, unique=True)):
            step[field] = draw(WEIRD)
        steps.append(step)
    return {"version": 1, "name": "fuzz", "steps": steps}


@pytest.mark.slow
@FUZZ
@given(config=step_configs())
def test_configs_of_every_step_validate_to_0_or_2(workdir, config):
    path = workdir / f"{uuid.uuid4().hex}.yaml"
    path.write_text(yaml.safe_dump(config))
    code, err = run_main("validate", path)
    check_outcome("configs", code, err)


FRAGMENTS = st.sampled_from([
    "version: 1\n", "name: x\n", "steps:\n", "- use: hj.evolve\n", "  shape: [1, 11]\n",
    "  t_final: !!float nan\n", "  x: !!binary aGk=\n", "  y: 2020-01-01\n", "a: &a [*a]\n",
    "  z: " + "[" * 50 + "]" * 50 + "\n", "{", "}", "[", "]", ": ", "- ", "\t",
    "!!python/object:os.system\n",
    "  s: !!set {a}\n", "seed: " + "7" * 500 + "\n", "output: /proc/x\n", "\x00", "~\n",
    "version = 1\n", 'name = "x"\n', "[[steps]]\n", 'use = "hj.evolve"\n', "d = 1979-05-27\n",
    '{"version": 1, "name": "x", "steps": [{"use": "hj.evolve"}]}', "NaN", "Infinity",
])


@pytest.mark.slow
@FUZZ
@given(suffix=st.sampled_from([".yaml", ".toml", ".json", ".yml"]),
       parts=st.lists(FRAGMENTS, max_size=8), noise=st.text(max_size=20))
def test_raw_files_validate_to_0_or_2(workdir, suffix, parts, noise):
    path = workdir / f"{uuid.uuid4().hex}{suffix}"
    path.write_text("".join(parts) + noise, encoding="utf-8", errors="replace")
    code, err = run_main("validate", path)
    check_outcome("raw", code, err)


BAD_FILES = st.sampled_from([
    ("img_0.png", b""), ("img_0.png", b"\x89PNG\r\n\x1a\n garbage"), ("img_0.png", os.urandom(64)),
    ("img_9.png", "dir"), ("lights.txt", b""), ("lights.txt", b"nan nan nan\n" * 4),
    ("lights.txt", b"0 0 1\n"), ("lights.txt", b"\xff\xfe"), ("lights.txt", "dir"),
    ("lights.txt", b"0 0 0\n" * 4), ("lights.txt", b"0 0 -1\n" * 4), ("mask.png", b"junk"),
    ("mask.png", "dir"), ("mask.png", "loop"), ("mask.png", b""), ("img_1.png", "loop"),
    ("filenames.txt", b"../../etc/passwd\n"), ("filenames.txt", b"\xff\xfe"),
])


def _data_folder(root, changes):
    root.mkdir()
    for k in range(4):
        cv2.imwrite(str(root / f"img_{k}.png"), np.full((6, 6), 100 + 20 * k, np.uint8))
    (root / "lights.txt").write_text("0 0 1\n0.6 0 0.8\n0 0.6 0.8\n-0.6 0 0.8\n")
    for name, content in changes:
        target = root / name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif os.path.lexists(target):
            target.unlink()
        if content == "dir":
            target.mkdir()
        elif content == "loop":
            target.symlink_to(target)
        else:
            target.write_bytes(content)


@pytest.mark.slow
@FUZZ
@given(changes=st.lists(BAD_FILES, max_size=3),
       options=st.fixed_dictionaries({}, optional={
           "mask": st.sampled_from(["mask.png", "img_0.png", "nope.png", "sub/m.png"]),
           "images": st.sampled_from(["*.png", "img_*", "*", "**/*.png", "none*"]),
           "layout": st.sampled_from(["auto", "folder", "diligent"])}))
def test_bad_data_files_run_to_0_or_2(workdir, changes, options):
    case = workdir / uuid.uuid4().hex
    case.mkdir()
    data = case / "data"
    _data_folder(data, changes)
    config = case / "c.yaml"
    config.write_text(yaml.safe_dump({"version": 1, "name": "fuzz", "steps": [
        {"use": "scene.load", "path": str(data), **options}, {"use": "photometric_stereo"}]}))
    before = sorted(str(p) for p in case.rglob("*"))
    code, err = run_main("run", config, "-o", case / "out", "--no-record")
    check_outcome("data", code, err, case)
    after = sorted(str(p) for p in case.rglob("*") if not str(p).startswith(str(case / "out")))
    assert after == before


@pytest.mark.slow
@FUZZ
@given(config=step_configs())
def test_runs_of_hj_evolve_mutations_exit_0_or_2(workdir, config):
    config["steps"] = [{"use": "hj.evolve", "shape": [1, 21], "t_final": 0.01,
                        **{k: v for k, v in step.items() if k != "use"}}
                       for step in config["steps"][:1]]
    case = workdir / uuid.uuid4().hex
    case.mkdir()
    path = case / "c.yaml"
    path.write_text(yaml.safe_dump(config))
    code, err = run_main("run", path, "-o", case / "out", "--no-record",
                         "--memory-limit", "1G")
    check_outcome("runs", code, err, case)
    assert sorted(p.name for p in case.iterdir()) in (["c.yaml"], ["c.yaml", "out"])


HOOKS = [
    "@hjvision.hookimpl\ndef hjvision_step(oops):\n    return []\n",
    "@hjvision.hookimpl\ndef hjvision_step():\n    return Good\n",
    "@hjvision.hookimpl\ndef hjvision_step():\n    return 5\n",
    "@hjvision.hookimpl\ndef hjvision_step():\n    yield 1 / 0\n",
    "@hjvision.hookimpl\ndef hjvision_reflectance():\n    return [Good]\n",
    "def hjvision_step():\n    return [Good]\n",
    "@hjvision.hookimpl\ndef hjvision_stepz():\n    return [Good]\n",
    "@hjvision.hookimpl\ndef hjvision_step():\n    return [Good, Good]\n",
    "@hjvision.hookimpl\ndef hjvision_step():\n    return [Good]\n",
    "raise ImportError('broken at import')\n",
]
CLASS_CHANGES = ["", "    Params = 5\n", '    name = "hj.evolve"\n', '    name = "Bad Name"\n',
                 '    provides = ("../../evil",)\n', "    summary = 3\n"]
GOOD = '''
import hjvision
from hjvision.plugin import Step

class Good(Step):
    name = "NAME.good"
    summary = "a step"
    provides = ("y",)
CHANGE
    def run(self, ctx):
        import numpy as np
        return {"y": np.ones(1)}

'''


@pytest.mark.slow
@FUZZ
@given(plugins=st.lists(st.tuples(st.sampled_from(HOOKS), st.sampled_from(CLASS_CHANGES)),
                        min_size=1, max_size=3))
def test_broken_plugin_distributions_exit_0_or_2(workdir, plugins):
    case = workdir / uuid.uuid4().hex
    site = case / "site"
    names = []
    for i, (hook, change) in enumerate(plugins):
        key = f"p{i}"
        names.append(key)
        source = GOOD.replace("NAME", key).replace("CHANGE", change) + hook
        write_distribution(site, f"hjv-fuzz-{key}", {f"hjv_fuzz_{key}": source},
                           {key: f"hjv_fuzz_{key}"})
    listing = run_cli("plugins", "--json", extra_path=site)
    check_outcome("plugins", listing.returncode, listing.stderr)
    assert json.loads(listing.stdout)["plugins"]
    config = case / "c.yaml"
    config.write_text(yaml.safe_dump({"version": 1, "name": "fuzz", "steps": [
        {"use": f"{names[0]}.good"}]}))
    result = run_cli("run", str(config), "-o", str(case / "out"), "--no-record",
                     extra_path=site)
    check_outcome("plugins", result.returncode, result.stderr, case)
