"""Reading images and light files into hjvision's conventions (float in [0, 1], y up)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hjvision.errors import InputError

SUPPORTED = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".pnm", ".npy")


def read_image(path: Path) -> np.ndarray:
    """A gray (H, W) or RGB (H, W, 3) float64 image in [0, 1].

    Read with ``cv2.IMREAD_UNCHANGED`` so that 16-bit files keep their precision
    (scaled by 1/65535; 8-bit by 1/255; float files as they are). OpenCV's BGR order
    becomes RGB and an alpha channel is dropped.
    """
    raw, levels = read_raw(path)
    image = raw / levels if levels else raw.astype(np.float64)
    return np.ascontiguousarray(image)


def read_raw(path: Path) -> tuple[np.ndarray, float | None]:
    """The pixel values of an image file as stored, gray (H, W) or RGB (H, W, 3) (a view
    in RGB order, alpha dropped), and the number of levels that maps them to [0, 1]
    (255.0, 65535.0; None for floating-point data, used as it is).

    :func:`read_image` is ``raw / levels``; a caller that fills a preallocated stack
    divides into it without a float64 copy of each file.
    """
    import cv2

    path = Path(path)
    if path.suffix.lower() not in SUPPORTED:
        raise InputError(f"unsupported image format {path.suffix!r}: {path}",
                         hint=f"convert it to one of {', '.join(SUPPORTED)}")
    if not path.is_file():
        raise InputError(f"image file not found: {path}", hint="check the path and the name")
    if path.suffix.lower() == ".npy":
        return _read_npy_image(path)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise InputError(f"cannot read image {path}: not a valid {path.suffix} file",
                         hint="check that the file is complete and really an image")
    if raw.dtype in (np.uint8, np.uint16):
        levels = float(np.iinfo(raw.dtype).max)
    elif np.issubdtype(raw.dtype, np.floating):
        levels = None
    else:
        raise InputError(f"unsupported pixel type {raw.dtype} in {path}",
                         hint="save 8-bit, 16-bit or floating-point images")
    if raw.ndim == 3:
        if raw.shape[2] == 1:
            raw = raw[..., 0]
        else:
            raw = raw[..., 2::-1] if raw.shape[2] >= 3 else raw[..., 0]
    return raw, levels


def _read_npy_image(path: Path) -> tuple[np.ndarray, float | None]:
    """A .npy image (H, W) or (H, W, 3), already RGB, and its levels as in
    :func:`read_raw` (uint8 255, uint16 65535, floats None)."""
    try:
        raw = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read image {path}: {exc}",
                         hint="save it with numpy.save (no pickled objects)") from None
    if raw.ndim == 3 and raw.shape[2] == 1:
        raw = raw[..., 0]
    if raw.ndim not in (2, 3) or (raw.ndim == 3 and raw.shape[2] != 3):
        raise InputError(f"image {path.name} has shape {raw.shape}",
                         hint="store (H, W) or (H, W, 3) RGB")
    if raw.dtype in (np.uint8, np.uint16):
        return raw, float(np.iinfo(raw.dtype).max)
    if not np.issubdtype(raw.dtype, np.floating):
        raise InputError(f"unsupported pixel type {raw.dtype} in {path}",
                         hint="save uint8, uint16 or floating-point arrays")
    return raw, None


def read_stack(files, intensity=None, color=None) -> tuple[np.ndarray, np.ndarray]:
    """The images of ``files``, each divided by its light's ``intensity`` ((k, 1) or
    (k, 3); None: 1) as it is read, in one preallocated float64 stack: (k, H, W) for
    ``color="gray"`` (mean of the channels after the division), (k, H, W, 3) for
    ``"rgb"`` (gray files repeated), the files' own channels for None. Also the (H, W)
    mask of pixels finite in every image.

    One file at a time, so the peak is the stack plus a few single-image buffers, not a
    float64 copy of the files' channels (three times a gray stack for RGB files).
    """
    if intensity is None:
        intensity = np.ones((len(files), 1))
    mean_intensity = intensity.mean(axis=1)
    raw, levels = read_raw(files[0])
    shape = raw.shape
    channels = {"gray": (), "rgb": (3,), None: shape[2:]}[color]
    stack = np.empty((len(files),) + shape[:2] + channels)
    finite = np.ones(shape[:2], dtype=bool)
    spare = np.empty(shape[:2]) if len(shape) == 3 and color == "gray" else None
    for k, path in enumerate(files):
        if k:
            raw, levels = read_raw(path)
            if raw.shape != shape:
                raise InputError(
                    f"images of mixed sizes: {path.name} is {raw.shape}, {files[0].name} "
                    f"is {shape}", hint="all images of a data set must have one size")
        _divide_into(stack[k], raw, levels, intensity[k], mean_intensity[k], spare)
        values = np.isfinite(stack[k])
        finite &= values.all(axis=-1) if values.ndim == 3 else values
    return stack, finite


def _divide_into(out, raw, levels, intensity, mean_intensity, spare) -> None:
    """``out`` = ``raw / levels / intensity``, averaged over the channels when ``out``
    has none and ``raw`` has three, rounded as that whole-stack expression would be."""
    if raw.ndim == out.ndim:
        _scale(raw, levels, out)
        _divide(out, intensity if out.ndim == 3 else mean_intensity)
    elif out.ndim == 3:  # a gray file in an rgb stack
        _scale(raw, levels, out[..., 0])
        np.divide(out[..., :1], intensity, out=out)
    else:  # an rgb file in a gray stack: ((r + g) + b) / 3, as numpy's mean sums
        gains = np.broadcast_to(intensity, (3,))
        _scale(raw[..., 0], levels, out)
        _divide(out, gains[0])
        for c in (1, 2):
            _scale(raw[..., c], levels, spare)
            _divide(spare, gains[c])
            out += spare
        out /= 3


def _scale(raw, levels, out) -> None:
    if levels is None:
        np.copyto(out, raw)
    else:
        np.divide(raw, levels, out=out)


def _divide(out, intensity) -> None:
    if np.any(intensity != 1.0):  # x / 1 is x: skip the pass
        np.divide(out, intensity, out=out)


def to_gray(image: np.ndarray, channels_last: bool | None = None) -> np.ndarray:
    """Mean of the colour channels (every channel weighs the same, as in PS benchmarks).

    ``channels_last`` says whether the last axis holds the channels; by default a
    3-dimensional array is one colour image.
    """
    if channels_last is None:
        channels_last = image.ndim == 3
    return image.mean(axis=-1) if channels_last else image


def read_table(path: Path, columns: tuple[int, ...], what: str) -> np.ndarray:
    """A whitespace-separated float table (or a (k, columns) ``.npy`` array) with one of
    the allowed column counts."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} file not found: {path}", hint="check the path and the name")
    try:
        if path.suffix.lower() == ".npy":
            table = np.asarray(np.load(path, allow_pickle=False), dtype=np.float64)
            table = table.reshape(1, -1) if table.ndim == 1 else table
            if table.ndim != 2:
                raise ValueError(f"shape {table.shape}, expected (k, columns)")
        else:
            table = np.loadtxt(path, dtype=np.float64, ndmin=2, comments="#")
    except (ValueError, OSError) as exc:
        raise InputError(f"cannot parse {what} file {path}: {exc}",
                         hint="one row of numbers per image, separated by spaces") from None
    if table.size == 0:
        raise InputError(f"{what} file {path} is empty", hint="one row per image")
    if table.shape[1] not in columns:
        allowed = " or ".join(str(c) for c in columns)
        raise InputError(f"{what} file {path} has {table.shape[1]} columns, expected {allowed}",
                         hint="one row per image: x y z [intensity | r g b]")
    bad = ~np.isfinite(table).all(axis=1)
    if bad.any():
        raise InputError(f"{what} file {path}: row {int(np.argmax(bad)) + 1} is not finite",
                         hint="every value must be a finite number")
    return table
