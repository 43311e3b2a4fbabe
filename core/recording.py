"""One rerun recording per run: the sinks, the blueprint and a few logging helpers.

A run always gets an explicit ``RecordingStream`` (never rerun's global one). With
recording switched off it gets a :class:`NullRecording`, so steps log unconditionally.
The blueprint is built from the views each step of the run contributes
(:meth:`hjvision.plugin.Step.views`), beside the metric plots and the config.

The stream a step sees is a :class:`RunRecording`: it measures the time spent recording
(reported apart from the step's own time), keeps frames logged on the ``iteration``
timeline only every ``every``-th iteration (and each entity's last one) and downscales
images whose longer side exceeds ``max_image_size`` (``outputs.recording`` in the config).

rerun is imported on first use: commands that record nothing start without it.
"""

from __future__ import annotations

import copy
import math
import time
import uuid
import warnings
from pathlib import Path

import numpy as np

from hjvision.errors import ViewerWarning

APPLICATION_ID = "hjvision"

# Class ids of segmentation images (masks, segmentations): an AnnotationContext of these
# names the classes in the viewer.
SEGMENTATION_CLASSES = [(0, "outside", (0, 0, 0)), (1, "inside", (255, 64, 32))]


class NullRecording:
    """Accepts every RecordingStream call and does nothing."""

    enabled = False
    seconds = 0.0

    def __getattr__(self, name):
        return lambda *args, **kwargs: None


class RunRecording:
    """A run's RecordingStream, timed and bounded in size (see the module doc).

    Every call is passed on to the stream; the time spent in them accumulates in
    :attr:`seconds`. Frames (anything but scalars) logged on the ``iteration`` timeline
    at an iteration that is not a multiple of ``every`` are held back, the newest per
    entity: :meth:`flush_pending` (the runner calls it after each step) logs those that
    no later frame replaced, so the last state of every entity is always recorded.
    """

    enabled = True

    def __init__(self, stream, *, every: int = 1, max_image_size: int | None = None) -> None:
        self._stream = stream
        self.every = max(1, int(every))
        self.max_image_size = max_image_size
        self.seconds = 0.0
        self._iteration: int | None = None
        self._pending: dict[str, tuple[int, tuple, dict]] = {}

    def __getattr__(self, name):
        attr = getattr(self._stream, name)
        if not callable(attr):
            return attr

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return attr(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0

        return timed

    def set_time(self, timeline: str, **kwargs) -> None:
        if timeline == "iteration":
            self._iteration = kwargs.get("sequence")
        t0 = time.perf_counter()
        self._stream.set_time(timeline, **kwargs)
        self.seconds += time.perf_counter() - t0

    def reset_time(self) -> None:
        self._iteration = None
        t0 = time.perf_counter()
        self._stream.reset_time()
        self.seconds += time.perf_counter() - t0

    def log(self, path: str, *entities, static: bool = False, **kwargs) -> None:
        t0 = time.perf_counter()
        try:
            n = self._iteration
            if (not static and n is not None and self.every > 1 and n % self.every
                    and _is_frame(entities)):
                self._pending[path] = (n, entities, kwargs)
                return
            self._pending.pop(path, None)
            fitted = tuple(fit_image(e, self.max_image_size) for e in entities)
            self._stream.log(path, *fitted, static=static, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0

    def flush_pending(self) -> None:
        """Log the held-back frames that are the last of their entity."""
        if not self._pending:
            return
        t0 = time.perf_counter()
        pending, self._pending = self._pending, {}
        for path, (n, entities, kwargs) in pending.items():
            self._stream.set_time("iteration", sequence=n)
            fitted = tuple(fit_image(e, self.max_image_size) for e in entities)
            self._stream.log(path, *fitted, **kwargs)
        if self._iteration is None:
            self._stream.reset_time()
        else:
            self._stream.set_time("iteration", sequence=self._iteration)
        self.seconds += time.perf_counter() - t0


def _is_frame(entities) -> bool:
    import rerun as rr

    return not all(isinstance(e, (rr.Scalars, rr.AnnotationContext)) for e in entities)


_CHANNELS = {None: 1, "L": 1, "RGB": 3, "BGR": 3, "RGBA": 4, "BGRA": 4}
_DTYPES = {"U8": np.uint8, "U16": np.uint16, "U32": np.uint32, "U64": np.uint64,
           "I8": np.int8, "I16": np.int16, "I32": np.int32, "I64": np.int64,
           "F16": np.float16, "F32": np.float32, "F64": np.float64}


def fit_image(entity, max_size: int | None):
    """``entity`` with its pixels taken every k-th row and column (k the smallest
    integer that brings the longer side to at most ``max_size``) when it is an
    uncompressed Image, DepthImage or SegmentationImage larger than that; otherwise
    ``entity`` itself. Striding keeps class ids and depths exact (no interpolation)."""
    import rerun as rr

    if not max_size or not isinstance(entity, (rr.Image, rr.DepthImage,
                                               rr.SegmentationImage)):
        return entity
    from rerun.encodings import ChannelDatatype, ColorModel

    if entity.format is None or entity.buffer is None:
        return entity
    fmt = entity.format.as_arrow_array()[0].as_py()
    width, height = fmt["width"], fmt["height"]
    if fmt["pixel_format"] is not None or max(width, height) <= max_size:
        return entity
    model = (None if fmt["color_model"] is None
             else ColorModel(fmt["color_model"]).name)
    datatype = ChannelDatatype(fmt["channel_datatype"]).name
    if model not in _CHANNELS or datatype not in _DTYPES:
        return entity
    raw = entity.buffer.as_arrow_array()[0].values.to_numpy(zero_copy_only=False)
    pixels = raw.view(_DTYPES[datatype]).reshape(height, width, _CHANNELS[model])
    k = math.ceil(max(width, height) / max_size)
    small = np.ascontiguousarray(pixels[::k, ::k])
    fitted = copy.copy(entity)
    fitted.buffer = small.tobytes()
    fitted.format = rr.components.ImageFormat(
        width=small.shape[1], height=small.shape[0], color_model=fmt["color_model"],
        channel_datatype=fmt["channel_datatype"])
    return fitted


def open_recording(rrd_path: Path | None, *, spawn: bool = False, connect: str | None = None,
                   recording_id: str | None = None, views: list | None = None,
                   every: int = 1, max_image_size: int | None = None):
    """A :class:`RunRecording` writing ``rrd_path`` and, optionally, to a viewer.

    ``views`` are the blueprint views of the run's steps (:func:`default_blueprint`);
    ``every`` and ``max_image_size`` bound its size (:class:`RunRecording`).
    """
    if rrd_path is None and not spawn and connect is None:
        return NullRecording()
    import rerun as rr
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or str(uuid.uuid4()))
    rec.enabled = True
    sinks = []
    if rrd_path is not None:
        sinks.append(rr.FileSink(str(rrd_path)))
    if spawn:
        try:
            rec.spawn(connect=False)
        except (RuntimeError, OSError) as exc:
            _viewer_warning(f"the viewer could not be started: {_first_line(exc)}")
            connect = None
        else:
            connect = connect or "rerun+http://127.0.0.1:9876/proxy"
    if connect is not None:
        try:
            sinks.append(rr.GrpcSink(connect))
        except (RuntimeError, ValueError, TypeError) as exc:
            _viewer_warning(f"cannot stream to the viewer at {connect!r}: {_first_line(exc)}")
    if not sinks:
        return NullRecording()
    rec.set_sinks(*sinks, default_blueprint=default_blueprint(views))
    return RunRecording(rec, every=every, max_image_size=max_image_size)


def close_recording(rec) -> None:
    """Flush and close; a viewer that was never reached is a warning (the file sink has
    its data either way)."""
    if getattr(rec, "enabled", False):
        try:
            rec.flush()
        except RuntimeError as exc:
            _viewer_warning(f"the viewer was not reached: {_first_line(exc)}")
        finally:
            rec.disconnect()


# ------------------------------------------------------------------ a run's recording


def log_config(rec, resolved: dict) -> None:
    """The resolved config as a static text document at ``/config``."""
    if not rec.enabled:
        return
    import rerun as rr
    import yaml

    rec.log("/config", rr.TextDocument(yaml.safe_dump(resolved, sort_keys=False),
                                       media_type="text/plain"), static=True)


def open_run_recording(rrd: Path | None, spawn: bool, connect: str | None, steps,
                    problems: list[str], limits: dict):
    """The run's recording; a viewer that cannot be reached is a warning, never an error
    (the run still writes run.rrd)."""
    if rrd is None and not spawn and connect is None:
        return open_recording(None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ViewerWarning)
        rec = open_recording(rrd, spawn=spawn, connect=connect, views=step_views(steps),
                             every=limits["every"], max_image_size=limits["max_image_size"])
    _replay_viewer_warnings(caught, problems)
    return rec


def close_run_recording(rec, problems: list[str]) -> None:
    """:func:`close_recording`, the viewer warnings also appended to ``problems``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ViewerWarning)
        close_recording(rec)
    _replay_viewer_warnings(caught, problems)


def _replay_viewer_warnings(caught, problems: list[str]) -> None:
    # re-issued so the caller's filters see them; the viewer ones also go to the run's
    # warnings in metrics.json
    for w in caught:
        if issubclass(w.category, ViewerWarning):
            problems.append(str(w.message))
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _viewer_warning(message: str) -> None:
    warnings.warn(message + " (the run goes on; run.rrd is written when recording)",
                  ViewerWarning, stacklevel=3)


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def scene_views() -> list:
    """The input images and the ground truth: the views of a scene step."""
    import rerun.blueprint as rrb

    return [rrb.Spatial2DView(name="input images", origin="/input/images"),
            rrb.Spatial2DView(name="ground truth", origin="/ground_truth")]


def view_3d():
    """One 3D view (``rerun.blueprint.Spatial3DView``) of the lights, the estimated and
    the true mesh (any step adds it)."""
    import rerun.blueprint as rrb

    return rrb.Spatial3DView(name="3D", origin="/",
                             contents=["/estimate/mesh", "/input/lights/**",
                                       "/ground_truth/mesh"])


def step_views(steps) -> list:
    """The views the steps contribute, in step order, each (type, name, origin) once."""
    views, seen = [], set()
    for step in steps:
        for view in step.views():
            key = (type(view).__name__, view.name, str(view.origin))
            if key not in seen:
                seen.add(key)
                views.append(view)
    return views


def default_blueprint(views: list | None = None):
    """The steps' views in a grid beside the metric plots and the config
    (a ``rerun.blueprint.Blueprint``).

    Metrics (on the timeline ``iteration`` where iterative) and the config belong to
    every run; what else is shown comes from the steps that ran.
    """
    import rerun.blueprint as rrb

    side = rrb.Vertical(
        rrb.TimeSeriesView(name="metrics", origin="/metrics"),
        rrb.TextDocumentView(name="config", origin="/config"),
    )
    if not views:
        return rrb.Blueprint(rrb.Horizontal(side), collapse_panels=True)
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Grid(*views), side, column_shares=[5, 2]),
        collapse_panels=True,
    )


def normals_to_rgb(normals: np.ndarray) -> np.ndarray:
    """RGB-coded normals (uint8): (N + 1) / 2 rounded, black where undefined."""
    rgb = (np.nan_to_num(normals, nan=-1.0) + 1.0) * 127.5
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
