"""Issue 13, one test per finding, through the command line as a user meets it.

(Findings 3 and 4, the segmentation's blow-up and stopping rule, are tested with the
segmentation; test_f03 here is the part every run shares: metrics.json is valid JSON.)
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml

from hjvision.testing import write_distribution

from .conftest import (
    cli,
    evolve_step,
    hidden_leftovers,
    load_steps,
    strict_json,
    write_config,
    write_folder,
)

pytestmark = pytest.mark.slow  # hjvision runs in subprocesses
ROOT = Path(__file__).resolve().parents[2]


def test_f01_only_runs_of_ours_are_replaced(tmp_path):
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "thesis.tex").write_text("x")
    result = cli("demo", "-o", precious, code=2)
    assert "not a run of hjvision" in result.stderr
    assert (precious / "thesis.tex").read_text() == "x"
    data = write_folder(tmp_path / "data")
    before = sorted(p.name for p in data.iterdir())
    config = write_config(tmp_path / "c.yaml", load_steps(data))
    for out in (data, data / "sub"):
        result = cli("run", config, "-o", out, "--force", "--no-record", code=2)
        assert "input folder" in result.stderr
    assert sorted(p.name for p in data.iterdir()) == before
    # a folder of ours is replaced with --force
    config = write_config(tmp_path / "e.yaml", [evolve_step()])
    cli("run", config, "-o", tmp_path / "out", "--no-record", code=0)
    cli("run", config, "-o", tmp_path / "out", "--no-record", "--force", code=0)
    assert (tmp_path / "out" / ".hjvision-run").is_file()


def test_f02_blow_up_in_hj_evolve_exits_2(tmp_path):
    result = cli("run", ROOT / "examples" / "eikonal_kink.yaml", "-o", tmp_path / "out",
                 "--no-record", "--set", "steps[0].scheme={use: lax_wendroff}",
                 "--set", "steps[0].cfl=0.7", "--set", "steps[0].t_final=20", code=2)
    assert "blew up" in result.stderr and "max|v|" in result.stderr
    assert list(tmp_path.iterdir()) == []


NAN_METRIC = '''
import hjvision
from hjvision.plugin import Step

class NanMetric(Step):
    name = "nan.metric"
    summary = "a run whose metrics are not finite"
    provides = ("x",)

    def run(self, ctx):
        import numpy as np
        ctx.metric("bad", float("nan"))
        ctx.metric("worse", float("inf"))
        ctx.metric("series", np.array([1.0, np.nan]))
        return {"x": np.zeros(2)}

@hjvision.hookimpl
def hjvision_step():
    return [NanMetric]
'''


def test_f03_metrics_json_is_valid_json(tmp_path):
    site = write_distribution(tmp_path / "site", "hjv-nan", {"hjv_nan": NAN_METRIC},
                              {"nan": "hjv_nan"})
    config = write_config(tmp_path / "c.yaml", [{"use": "nan.metric"}])
    result = cli("run", config, "-o", tmp_path / "out", "--no-record", code=0,
                 extra_path=site)
    assert "non-finite values written as null" in result.stderr
    metrics = strict_json(tmp_path / "out" / "metrics.json")
    assert metrics["metrics"]["nan.metric.bad"] is None
    assert metrics["metrics"]["nan.metric.worse"] is None
    assert metrics["metrics"]["nan.metric.series"] == [1.0, None]


def _long_run(tmp_path, out):
    config = write_config(tmp_path / "long.yaml",
                          [evolve_step(shape=[1, 4001], t_final=0.3, log_every=0)])
    env = {**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", "")}
    env.pop("CI", None)
    return subprocess.Popen([sys.executable, "-m", "hjvision.cli", "run", str(config), "-o",
                             str(out), "--no-record", "--force"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(predicate, timeout=60.0):
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.05)


def test_f05_overlapping_runs_refuse_the_second(tmp_path):
    out = tmp_path / "out"
    first = _long_run(tmp_path, out)
    try:
        _wait_for(lambda: any(tmp_path.glob(".out.partial-*")))
        config = write_config(tmp_path / "c.yaml", [evolve_step()])
        second = cli("run", config, "-o", out, "--force", "--no-record", code=2)
        assert "another run is writing" in second.stderr
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert hidden_leftovers(tmp_path) == []


@pytest.mark.parametrize("name, text", [
    ("date.yaml", "version: 1\nname: x\nsteps:\n- use: hj.evolve\n  when: 2024-01-01\n"),
    ("set.yaml", "version: 1\nname: x\nsteps:\n- use: hj.evolve\n  s: !!set {a, b}\n"),
    ("binary.yaml", "version: 1\nname: x\nsteps:\n- use: hj.evolve\n  b: !!binary aGk=\n"),
    ("recursive.yaml", "version: 1\nname: x\nsteps: &a\n- use: hj.evolve\n  x: *a\n"),
    ("bigint.yaml", "version: 1\nname: x\nseed: " + "9" * 5000 + "\nsteps: []\n"),
    ("deep.yaml", "version: 1\nname: x\nsteps: " + "[" * 3000 + "]" * 3000 + "\n"),
    ("laughs.yaml", "version: 1\nname: x\n" + "".join(
        f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n" for i in range(1, 10)
    ).replace("l1: &l1 [*l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0]",
              "l1: &l1 [a, a, a, a, a, a, a, a, a]") + "steps: [*l9]\n"),
    ("date.toml", 'version = 1\nname = "x"\n[[steps]]\nuse = "hj.evolve"\nwhen = 1979-05-27\n'),
    ("deep.json", '{"version": 1, "name": "x", "steps": ' + "[" * 5000 + "]" * 5000 + "}"),
    ("nested.yaml", "version: 1\nname: x\nsteps:\n- use: hj.evolve\n  scheme: "
     + "{use: filtered, monotone: " * 200 + "{use: llf}" + "}" * 200 + "\n"),
])
def test_f06_values_that_are_not_plain_data_exit_2(tmp_path, name, text):
    config = tmp_path / name
    config.write_text(text)
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30));"
            "from hjvision.cli import main; sys.exit(main(sys.argv[1:]))")
    result = subprocess.run([sys.executable, "-c", code, "validate", str(config)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and str(config) in result.stderr


def test_f07_output_paths_are_checked_before_computing(tmp_path):
    config = write_config(tmp_path / "c.yaml", [evolve_step(shape=[1, 16001], t_final=0.3)])
    (tmp_path / "file").write_text("x")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    cases = {tmp_path / "file" / "out": "is a file", tmp_path / ("n" * 300): "longer",
             Path("/proc/hjvision-out"): "system folder",
             tmp_path / "dangling": "symbolic link"}
    if os.geteuid() != 0:  # root writes into read-only folders
        (tmp_path / "ro").mkdir(mode=0o555)
        cases[tmp_path / "ro" / "out"] = "not writable"
    for out, message in cases.items():
        t0 = time.monotonic()
        result = cli("run", config, "-o", out, "--no-record", code=2)
        assert message in result.stderr, (out, result.stderr)
        assert time.monotonic() - t0 < 30  # refused before the 16001-node evolution ran
    nul = write_config(tmp_path / "nul.yaml", [evolve_step()], output="a\x00b")
    assert "NUL" in cli("run", nul, "--no-record", code=2).stderr


def test_f08_viewer_failures_are_warnings(tmp_path):
    config = write_config(tmp_path / "c.yaml", [evolve_step()])
    for i, args in enumerate([("--connect", "not a url"),
                              ("--connect", "rerun+http://127.0.0.1:1/proxy"),
                              ("--spawn",)]):
        out = tmp_path / f"out{i}"
        env = {"PATH": os.path.dirname(sys.executable), "DISPLAY": ""}
        result = cli("run", config, "-o", out, *args, code=0, env=env)
        assert "warning:" in result.stderr and "viewer" in result.stderr
        assert (out / "run.rrd").stat().st_size > 0
    assert hidden_leftovers(tmp_path) == []


BROKEN = {
    "wrongargs": "@hjvision.hookimpl\ndef hjvision_step(oops):\n    return []\n",
    "aclass": STEP + "@hjvision.hookimpl\ndef hjvision_step():\n    return Good\n"
    if (STEP := '''
import hjvision
from hjvision.plugin import Step

class Good(Step):
    name = "NAME.good"
    summary = "a good step"
    provides = ("y",)

    def run(self, ctx):
        import numpy as np
        return {"y": np.ones(1)}
''') else "",
    "anint": "@hjvision.hookimpl\ndef hjvision_step():\n    return 5\n",
    "gen": "@hjvision.hookimpl\ndef hjvision_step():\n    yield 1 / 0\n",
    "params5": STEP.replace('provides = ("y",)', 'provides = ("y",)\n    Params = 5')
    + "@hjvision.hookimpl\ndef hjvision_step():\n    return [Good]\n",
    "dup": STEP.replace('"NAME.good"', '"hj.evolve"')
    + "@hjvision.hookimpl\ndef hjvision_step():\n    return [Good]\n",
    "unmarked": STEP + "def hjvision_step():\n    return [Good]\n",
    "typo": STEP + "@hjvision.hookimpl\ndef hjvision_stepz():\n    return [Good]\n",
    "crash": STEP.replace('return {"y": np.ones(1)}', 'raise ZeroDivisionError("boom")')
    + "@hjvision.hookimpl\ndef hjvision_step():\n    return [Good]\n",
    "evil": STEP.replace('("y",)', '("../../evil",)')
    + "@hjvision.hookimpl\ndef hjvision_step():\n    return [Good]\n",
}


def test_f09_broken_plugins_are_isolated(tmp_path):
    site = tmp_path / "site"
    for key, source in BROKEN.items():
        source = "import hjvision\n" + source.replace("NAME", key)
        write_distribution(site, f"hjv-{key}", {f"hjv_{key}": source}, {key: f"hjv_{key}"})
    listing = cli("plugins", code=0, extra_path=site)
    for key in ("wrongargs", "aclass", "anint", "gen", "params5", "dup"):
        lines = [line for line in listing.stderr.splitlines() if f"hjv-{key}" in line]
        assert len(lines) == 1, (key, listing.stderr)
    assert "did you mean 'hjvision_step'" in listing.stderr
    assert "not marked @hjvision.hookimpl" in listing.stderr
    assert "crash.good" in listing.stdout and "hj.evolve" in listing.stdout
    debug = cli("plugins", "--debug", extra_path=site)
    assert debug.returncode == 0 and "ZeroDivisionError" in debug.stderr
    quiet = cli("plugins", "-p", "no:gen", "-p", "no:hjv-anint", code=0, extra_path=site)
    assert "hjv-gen" not in quiet.stderr and "hjv-anint" not in quiet.stderr
    config = write_config(tmp_path / "c.yaml", [evolve_step()])
    cli("run", config, "-o", tmp_path / "ok", "--no-record", code=0, extra_path=site)
    crash = write_config(tmp_path / "crash.yaml", [{"use": "crash.good"}])
    result = cli("run", crash, "-o", tmp_path / "crash", "--no-record", code=1,
                 extra_path=site)
    assert "hjv-crash" in result.stderr and "ZeroDivisionError" in result.stderr
    evil = write_config(tmp_path / "evil.yaml", [{"use": "evil.good"}])
    result = cli("run", evil, "-o", tmp_path / "a" / "b" / "evil", "--no-record", code=2,
                 extra_path=site)
    assert "invalid names" in result.stderr
    assert not (tmp_path / "evil.npy").exists() and not (tmp_path / "a").exists()


def test_f10_sigterm_and_stale_staging(tmp_path):
    out = tmp_path / "out"
    config = write_config(tmp_path / "c.yaml", [evolve_step()])
    cli("run", config, "-o", out, "--no-record", code=0)
    before = (out / "metrics.json").read_bytes()
    run = _long_run(tmp_path, out)
    _wait_for(lambda: any(tmp_path.glob(".out.partial-*")))
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 143 and "interrupted" in err
    assert hidden_leftovers(tmp_path) == []
    assert (out / "metrics.json").read_bytes() == before
    (tmp_path / ".out.partial-999999").mkdir()
    cli("run", config, "-o", out, "--no-record", code=2)  # refused (no --force), cleaned
    assert hidden_leftovers(tmp_path) == []


def _png_header(path: Path, width: int, height: int) -> None:
    """A PNG whose header declares width x height (its data is cut short)."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + chunk
                     + struct.pack(">I", zlib.crc32(chunk)) + os.urandom(64))


def test_f11_memory_is_estimated_before_allocating(tmp_path):
    data = write_folder(tmp_path / "data", n_images=0)
    for k in range(5):
        _png_header(data / f"big_{k}.png", 30000, 30000)
    (data / "lights.txt").write_text("0 0 1\n" * 5)
    config = write_config(tmp_path / "c.yaml", load_steps(data))
    result = cli("run", config, "-o", tmp_path / "out", "--no-record", code=2)
    assert "of memory" in result.stderr and "--memory-limit" in result.stderr
    big = write_config(tmp_path / "big.yaml", [evolve_step(shape=[16384, 16384])])
    result = cli("validate", big, "--memory-limit", "1G", code=2)
    assert "GiB of memory" in result.stderr
    cli("validate", big, "--memory-limit", "64G", code=0)


def test_f12_file_parameters_exit_2(tmp_path):
    data = write_folder(tmp_path / "data")
    for images in ("/etc/*.png", ""):
        config = write_config(tmp_path / "c.yaml", load_steps(data, images=images))
        result = cli("validate", config, code=2)
        assert "steps[0].images" in result.stderr
    config = write_config(tmp_path / "c.yaml", load_steps(data))
    result = cli("validate", config, "--set", "steps[0].shape=[8,8]]]", code=2)
    assert "not valid YAML" in result.stderr
    result = cli("validate", config, "--set", "steps[0].images=*.npy", code=2)
    assert "quote" in result.stderr


def test_f13_nested_errors_keep_the_path_and_the_others(tmp_path):
    scheme = {"use": "filtered", "monotone": {"use": "llff"},
              "high_order": {"use": "lax_wendroff"}, "filter": {"use": "continuous"}}
    config = write_config(tmp_path / "c.yaml", [evolve_step(scheme=scheme, cfl=-1)])
    result = cli("validate", config, code=2)
    assert str(config) in result.stderr and "2 problems" in result.stderr
    assert "steps[0].scheme" in result.stderr and "llff" in result.stderr
    assert "steps[0].cfl" in result.stderr


def test_f14_masks_are_never_silently_ignored(tmp_path):
    data = write_folder(tmp_path / "data")
    (data / "mask.png").mkdir()
    config = write_config(tmp_path / "c.yaml", load_steps(data))
    result = cli("run", config, "-o", tmp_path / "o1", "--no-record", code=2)
    assert "mask" in result.stderr and "not a readable file" in result.stderr
    (data / "mask.png").rmdir()
    (data / "mask.png").symlink_to(data / "mask.png")
    cli("run", config, "-o", tmp_path / "o2", "--no-record", code=2)
    (data / "mask.png").unlink()
    empty = write_config(tmp_path / "e.yaml", load_steps(data, mask=""))
    assert "steps[0].mask" in cli("validate", empty, code=2).stderr
    import cv2

    cv2.imwrite(str(data / "mask.png"), np.full((6, 6), 255, np.uint8))
    cv2.imwrite(str(data / "m.png"), np.full((6, 6), 255, np.uint8))
    named = write_config(tmp_path / "n.yaml", load_steps(data, mask="m.png"))
    # the loaded images are saved only on request (they are on disk already)
    cli("run", named, "-o", tmp_path / "o3", "--no-record", "--set", "outputs.arrays=all",
        code=0)
    assert np.load(tmp_path / "o3" / "images.npy").shape[0] == 4


def test_f15_validate_refuses_what_run_refuses(tmp_path):
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump({"version": 1, "name": "x",
                                      "steps": [evolve_step()]}).replace("0.02", ".nan"))
    result = cli("validate", config, code=2)
    assert "steps[0].t_final" in result.stderr and "finite" in result.stderr
    missing = write_config(tmp_path / "m.yaml", load_steps(tmp_path / "nowhere"))
    assert "does not exist" in cli("validate", missing, code=2).stderr


def test_f16_run_files_honour_the_umask(tmp_path):
    config = write_config(tmp_path / "c.yaml", [evolve_step()])
    env = {**os.environ}
    env.pop("CI", None)
    for mask, mode in ((0o022, 0o644), (0o027, 0o640)):
        out = tmp_path / f"out{mask:o}"
        subprocess.run([sys.executable, "-m", "hjvision.cli", "run", str(config), "-o",
                        str(out)], check=True, capture_output=True, env=env,
                       preexec_fn=lambda m=mask: os.umask(m))
        for name in ("config.yaml", "metrics.json", "solution.npy", "run.rrd"):
            assert (out / name).stat().st_mode & 0o777 == mode, name


def test_f17_failed_converge_leaves_no_folder(tmp_path):
    config = write_config(tmp_path / "c.yaml", [evolve_step(max_steps=8)])
    out = tmp_path / "conv"
    cli("converge", config, "--sizes", "11,401", "-o", out, "--no-record", code=2)
    assert not out.exists()
    cli("converge", config, "--sizes", "11,21", "-o", out, "--no-record", code=0)
    assert (out / "metrics.json").is_file()


def _point_light_steps(method):
    lights = {"use": "point", "positions": [[0.0, 0.0, 6.0], [3.0, 0.0, 6.0],
                                            [0.0, 3.0, 6.0], [-3.0, -2.0, 6.0]]}
    return [{"use": "scene.synthetic", "surface": "sphere", "shape": [24, 24],
             "reflectance": {"use": "lambert", "albedo": 0.8}, "lights": lights},
            {"use": "photometric_stereo", "method": method}, {"use": "evaluate"}]


def test_f18_point_lights_refused_by_calibrated_photometric_stereo(tmp_path):
    config = write_config(tmp_path / "c.yaml", _point_light_steps({"use": "least_squares"}))
    for command in (("validate", config), ("run", config, "-o", tmp_path / "out")):
        result = cli(*command, code=2)
        assert "steps[1] (photometric_stereo)" in result.stderr
        assert "'point'" in result.stderr and "distant" in result.stderr
        # the fixes named exist: directional lights, a method that does not read the
        # lights, the sfs step for one image under a point light
        for fix in ("directional", "uncalibrated", "sfs"):
            assert fix in result.stderr, result.stderr
        assert "per-pixel lighting" not in result.stderr
    assert not (tmp_path / "out").exists()
    # uncalibrated photometric stereo never reads the lights: point lights pass
    config = write_config(tmp_path / "u.yaml", _point_light_steps({"use": "uncalibrated"}))
    cli("validate", config, code=0)
    cli("run", config, "-o", tmp_path / "u", "--no-record", code=0)
    assert (tmp_path / "u" / "normals.npy").is_file()


class _Opens:
    """Unpickling it creates a file: the proof that a pickle was loaded."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_f12_front_mask_files_exit_2(tmp_path):
    masks = tmp_path / "masks"
    masks.mkdir()
    (masks / "garbage.npy").write_bytes(b"\x93NUMPY\x07\x00 not an array" * 4)
    (masks / "garbage.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    marker = tmp_path / "unpickled"
    np.save(masks / "pickled.npy", np.array([_Opens(marker)], dtype=object),
            allow_pickle=True)
    (masks / "folder.npy").mkdir()
    fixes = {"garbage.npy": "numpy.save", "garbage.png": "PNG", "pickled.npy": "pickle",
             "folder.npy": "not a file", "missing.npy": "check the path"}
    for name, fix in fixes.items():
        steps = [{"use": "scene.shapes", "shape": [16, 16]},
                 {"use": "segment", "front_mask": str(masks / name), "max_iterations": 3}]
        config = write_config(tmp_path / "c.yaml", steps)
        out = tmp_path / "out"
        result = cli("run", config, "-o", out, "--no-record", code=2)
        assert str(masks / name) in result.stderr and "hint:" in result.stderr, name
        assert fix in result.stderr, (name, result.stderr)
        assert not out.exists() and hidden_leftovers(tmp_path) == [], name
    assert not marker.exists()  # never unpickled
    # validate already sees the missing file
    assert str(masks / "missing.npy") in cli("validate", config, code=2).stderr
