"""The per-step lines of a run: once on a terminal (live), once in a file or a pipe."""

from __future__ import annotations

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

