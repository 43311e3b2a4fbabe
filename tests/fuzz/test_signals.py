"""INT, TERM and KILL at random points of a long run into a folder holding a run: the
folder keeps the previous run byte for byte, and no staging survives the next run."""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from hjvision.testing import run_cli

from .conftest import COUNTS, EXAMPLES

pytestmark = pytest.mark.slow


def folder_hash(folder: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        digest.update(str(path.relative_to(folder)).encode())
        if path.is_file():
            digest.update(path.read_bytes())
    return digest.hexdigest()


def assert_complete_run(folder: Path) -> None:
    """A finished run of ours: its marker, a readable metrics.json and every array it
    lists."""
    from hjvision import rundir

    assert rundir.is_run(folder)
    saved = json.loads((folder / "metrics.json").read_text())
    for name in saved["artifacts"]:
        assert (folder / name).is_file() or (folder / f"{name}.npy").is_file(), name


def leftovers(root: Path) -> list[str]:
    return sorted(p.name for p in root.iterdir() if p.name.startswith(".out."))


def test_signals_leave_the_previous_run(tmp_path):
    config = tmp_path / "c.yaml"
    step = {"use": "hj.evolve", "shape": [1, 4001], "hamiltonian": {"use": "burgers"},
            "initial": {"name": "burgers_cos_1d"}, "boundary": "periodic",
            "t_final": 0.3, "scheme": {"use": "llf"}, "log_every": 0}
    config.write_text(yaml.safe_dump({"version": 1, "name": "sig", "steps": [step]}))
    out = tmp_path / "out"
    small = ["--set", "steps[0].shape=[1,41]"]
    first = run_cli("run", str(config), "-o", str(out), *small)
    assert first.returncode == 0, first.stderr
    before = folder_hash(out)
    rng = random.Random(13)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    for _ in range(max(3, EXAMPLES // 8)):
        signum = rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
        run = subprocess.Popen([sys.executable, "-m", "hjvision.cli", "run", str(config),
                                "-o", str(out), "--force"], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        time.sleep(rng.uniform(0.2, 6.0))
        run.send_signal(signum)
        _, err = run.communicate(timeout=120)
        finished = run.returncode == 0
        COUNTS[("signals", f"{signal.Signals(signum).name} "
                           f"{'finished' if finished else 'stopped'}")] += 1
        if finished:  # the signal came too late: the new run is the previous state now
            before = folder_hash(out)
            continue
        assert "Traceback" not in err, err
        if signum != signal.SIGKILL:
            assert run.returncode == 128 + signum, err
            assert leftovers(tmp_path) == []
        elif folder_hash(out) != before:
            # killed after its run was put in place (nothing can tell a SIGKILL apart):
            # then the folder is that whole run, never a part of one
            assert_complete_run(out)
            COUNTS[("signals", "SIGKILL after the run was in place")] += 1
            before = folder_hash(out)
        assert folder_hash(out) == before
        again = run_cli("run", str(config), "-o", str(out), *small)  # refused, cleans up
        assert again.returncode == 2 and "already holds a run" in again.stderr
        assert leftovers(tmp_path) == [] and folder_hash(out) == before
