"""The per-step lines of a run: once on a terminal (live), once in a file or a pipe."""

from __future__ import annotations

import contextlib
import io
import types

import pytest

from hjvision import cli, progress


def _result():
    return types.SimpleNamespace(
        config={"name": "toy"}, output="/tmp/out",
        timings={"steps[0].scene.synthetic": 0.25, "steps[1].integrate": 1.5},
        recording={"steps[0].scene.synthetic": 0.002}, metrics={"integrate.iterations": 10})


class _Stdout(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


@pytest.mark.parametrize(("terminal", "stdout_tty", "lines"),
                         [(True, True, 0), (True, False, 2), (False, False, 2),
                          (False, True, 2)])
def test_step_lines_are_printed_once(monkeypatch, terminal, stdout_tty, lines):
    out = _Stdout(stdout_tty)
    monkeypatch.setattr("sys.stdout", out)
    monkeypatch.setattr(progress, "interactive", lambda: terminal)
    cli._print_summary(_result())
    text = out.getvalue()
    step_lines = [line for line in text.splitlines() if line.strip().startswith("steps[")]
    assert len(step_lines) == lines
    assert text.count("integrate.iterations") == 1
    if lines:
        assert step_lines[0] == "  " + progress.step_line("steps[0].scene.synthetic", 0.25,
                                                          0.002)
        assert "(recording 2 ms)" in step_lines[0]
        assert step_lines[1].split()[1:] == ["1.50", "s"]



class _CountingBar:
    def __init__(self) -> None:
        self.advanced = 0

    def advance(self, n: int = 1) -> None:
        self.advanced += n


def _scene_with_bars(**params):
    from hjvision.registry import get_registry
    from hjvision.testing import run_context

    ctx = run_context()
    ctx.artifacts.update(
        get_registry().create("step", {"use": "scene.synthetic", **params}).run(ctx))
    bars = []

    @contextlib.contextmanager
    def bar(total, description):
        counting = _CountingBar()
        bars.append((total, description, counting))
        yield counting

    ctx.progress = bar
    return ctx, bars


def _run_step(ctx, spec):
    from hjvision.registry import get_registry

    return get_registry().create("step", spec).run(ctx)


def test_the_sfs_step_advances_its_bar_once_per_iteration():
    ctx, bars = _scene_with_bars(surface="sphere", shape=[33, 33], lights={
        "use": "directional", "directions": [[0.1, 0.0, 1.0]]})
    _run_step(ctx, {"use": "sfs", "method": {"use": "fast_sweeping",
                                             "max_iterations": 500}})
    assert [(total, text) for total, text, _ in bars] == [(500, "sfs (fast_sweeping)")]
    assert ctx.metrics["sfs.converged"]
    assert bars[0][2].advanced == ctx.metrics["sfs.iterations"] > 1


def test_the_differential_ps_step_advances_its_bar_once_per_sweep():
    ctx, bars = _scene_with_bars(surface="sphere", shape=[33, 33])
    _run_step(ctx, {"use": "differential_ps", "max_sweeps": 300})
    [(total, text, bar)] = bars
    assert total == 300 and text.startswith("differential_ps (")
    assert bar.advanced == ctx.metrics["sweeps"] > 1
