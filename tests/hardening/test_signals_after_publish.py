"""Signals that come once the new run is in place (found by the fuzz suite's signal
test): the run is complete, so the command exits 0 with the new run, never "interrupted:
nothing was written" (exit 130) nor killed by the signal while Python shuts down."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import warnings

import pytest

from hjvision import rundir

from .conftest import evolve_step, write_config

# The CLI in a child process whose publish (or exit) sends the signal to itself: the
# moment the fuzz suite hit by chance, made certain.
CHILD = textwrap.dedent("""
    import atexit, os, signal, sys
    from hjvision import cli, rundir
    signum, when = int(sys.argv[1]), sys.argv[2]
    if when == "publish":
        publish = rundir.publish
        def publish_then_signal(staging, out):
            publish(staging, out)
            os.kill(os.getpid(), signum)
        rundir.publish = publish_then_signal
    elif when == "unlock":  # the run in place, the lock on the output being released
        import contextlib
        lock = rundir.output_lock
        @contextlib.contextmanager
        def lock_then_signal(out):
            with lock(out):
                yield
            os.kill(os.getpid(), signum)
        rundir.output_lock = lock_then_signal
    else:  # while the interpreter shuts down, after the command returned
        atexit.register(os.kill, os.getpid(), signum)
    sys.argv = ["hjvision", *sys.argv[3:]]
    sys.exit(cli.console_main())
""")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("when", ["publish", "unlock", "exit"])
def test_a_signal_after_the_run_is_in_place_exits_0_with_the_new_run(tmp_path, signum,
                                                                     when):
    config = write_config(tmp_path / "c.yaml", [evolve_step()])
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-c", CHILD, str(int(signum)), when, "run",
                          str(config), "-o", str(out), "--no-record"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, (run.returncode, run.stderr)
    assert "nothing was written" not in run.stderr and "Traceback" not in run.stderr
    assert rundir.is_run(out) and (out / "metrics.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "out"]  # no staging
    if when == "publish":
        assert "came while the finished run was put in place" in run.stderr
    if when == "unlock":
        assert "after the run was written" in run.stderr and "it is complete" in run.stderr


def test_signals_deferred_holds_a_signal_back_and_drops_it_with_a_warning():
    with pytest.warns(RuntimeWarning, match="SIGINT came while"):
        with rundir.signals_deferred():
            signal.raise_signal(signal.SIGINT)  # would raise KeyboardInterrupt here
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with rundir.signals_deferred():
            pass  # no signal, no warning
    with pytest.raises(KeyboardInterrupt):  # the handler is back afterwards
        signal.raise_signal(signal.SIGINT)
