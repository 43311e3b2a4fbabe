"""What a run saves: which array artifacts, in which precision (the ``outputs:`` section),
and the files of a finished run beside them (:func:`write_run_files`).

By default every array artifact is saved as ``<name>.npy`` except those a step read from
input files (:attr:`hjvision.plugin.Step.from_files`: the images of a loaded data set are
on disk already). ``arrays`` (``default``, ``all``, ``none`` or a list of names) and
``exclude`` choose otherwise; ``dtype: float32`` saves floating-point arrays in single
precision. The choice never changes what is computed, only which files are written.
"""

from __future__ import annotations

import hashlib
import json
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from hjvision import __version__
from hjvision import io as hio
from hjvision.errors import InputError, InputWarning


def check_outputs(options: dict[str, Any], steps, source: str | None = None) -> None:
    """Every artifact name ``outputs.arrays`` and ``outputs.exclude`` mention is one a
    step of the pipeline provides."""
    from hjvision.registry import suggest

    provided = sorted({name for step in steps for name in step.provided_artifacts()})
    named = [("arrays", n) for n in options["arrays"]] if isinstance(
        options["arrays"], list) else []
    named += [("exclude", n) for n in options["exclude"]]
    problems = []
    for key, name in named:
        if name not in provided:
            near = suggest(name, provided)
            problems.append(f"  outputs.{key}: no step provides an artifact {name!r}"
                            + (f"; {near}" if near else "")
                            + f" (provided: {', '.join(provided)})")
    if problems:
        head = f"{source}: " if source else ""
        raise InputError(f"{head}unknown artifacts in outputs\n" + "\n".join(problems))


def saved_names(options: dict[str, Any], artifacts: dict[str, Any], steps) -> list[str]:
    """The artifacts to save, in the order they were provided."""
    choice = options["arrays"]
    if choice == "none":
        chosen: list[str] = []
    elif choice == "all":
        chosen = list(artifacts)
    elif choice == "default":
        # the last step providing a name decides whether it came from a file
        origin: dict[str, bool] = {}
        for step in steps:
            for name in step.provided_artifacts():
                origin[name] = name in step.from_files
        chosen = [name for name in artifacts if not origin.get(name, False)]
    else:
        chosen = [name for name in artifacts if name in choice]
    return [name for name in chosen if name not in options["exclude"]]


def as_array(value: Any) -> np.ndarray | None:
    """The array form of an artifact (arrays, or objects with ``to_array``), or None."""
    if isinstance(value, np.ndarray):
        return value
    to_array = getattr(value, "to_array", None)
    if callable(to_array):
        try:
            return np.asarray(to_array())
        except NotImplementedError:
            return None
    return None


def save_arrays(folder: Path, options: dict[str, Any], artifacts: dict[str, Any],
                steps) -> tuple[list[str], list[str]]:
    """Write the chosen arrays; returns (files written, array artifacts left out)."""
    chosen = set(saved_names(options, artifacts, steps))
    single = options["dtype"] == "float32"
    saved, left_out = [], []
    for name, value in artifacts.items():
        array = as_array(value)
        if array is None:
            continue
        if name not in chosen:
            left_out.append(name)
            continue
        if single and array.dtype == np.float64:
            array = array.astype(np.float32)
        hio.save_npy(folder / f"{name}.npy", array)
        saved.append(f"{name}.npy")
    return saved, left_out


def use_first(value: Any) -> Any:
    """A copy of a config with ``use`` first in every mapping (how people write them)."""
    if isinstance(value, dict):
        keys = sorted(value, key=lambda k: k != "use")
        return {k: use_first(value[k]) for k in keys}
    if isinstance(value, list):
        return [use_first(v) for v in value]
    return value


def config_hash(resolved: dict[str, Any]) -> str:
    canonical = json.dumps(resolved, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def write_run_files(folder: Path, resolved: dict[str, Any], artifacts: dict[str, Any],
                    metrics: dict[str, Any], run_warnings: list[str], steps, timings,
                    started) -> None:
    """The arrays, previews, config.yaml and metrics.json of a finished run into
    ``folder``; ``timings`` gets the previews' time (``run_warnings`` a line when
    non-finite metrics are written as null)."""
    saved, left_out = save_arrays(folder, resolved["outputs"], artifacts, steps)
    previews: list[str] = []
    if resolved["previews"]:
        t0 = time.perf_counter()
        from hjvision.previews import write_previews

        previews = write_previews(folder, artifacts)
        timings.previews = time.perf_counter() - t0
    hio.save_yaml(folder / "config.yaml", resolved)
    metrics, replaced = hio.finite_json(metrics)
    if replaced:
        message = (f"metrics.json: non-finite values written as null: "
                   f"{', '.join(replaced[:10])}{' ...' if len(replaced) > 10 else ''}")
        warnings.warn(message, InputWarning, stacklevel=2)
        run_warnings.append(message)
    hio.save_json(folder / "metrics.json", {
        "pipeline": resolved["name"],
        "config_hash": config_hash(resolved),
        "hjvision_version": __version__,
        "started": started.isoformat(),
        "metrics": metrics,
        "timings_s": timings.steps,
        "recording_s": timings.recording,
        "previews_s": timings.previews,
        "warnings": run_warnings,
        "artifacts": saved,
        "not_saved": left_out,
        "previews": previews,
    })
