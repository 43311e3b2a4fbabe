"""Photometric data sets on disk: images, light directions and intensities, mask.

Layouts:

- ``folder``: the images matching a glob pattern (sorted by name), a light file with
  one row per image, ``x y z``, ``x y z e`` or ``x y z e_r e_g e_b`` (the intensity of
  the light, gray or per channel), and optionally a mask image (non-zero inside).
- ``diligent``: the DiLiGenT object folder (``filenames.txt``,
  ``light_directions.txt``, ``light_intensities.txt``, ``mask.png``, optional
  ``Normal_gt.mat`` as ground-truth normals). Its frame is ours (x right, y up, z toward
  the camera), so directions and normals are used as they are; the conversion that
  matters is OpenCV's BGR to RGB before per-channel intensities.

Images become float in [0, 1] (16-bit files keep their precision). Each image is divided
by its light's intensity (per channel), then the whole stack by one factor
(``intensity_scale``) so that it stays in [0, 1]: the lights of the result have unit
intensity and albedo is known up to that global factor. The grid is
``Grid.pixels(shape)``: depth comes out in pixel units. Pixels that are not finite in
some image leave the mask (counted, with an InputWarning).

References
----------
.. [1] B. Shi, Z. Mo, Z. Wu, D. Duan, S.-K. Yeung, P. Tan, "A benchmark dataset and
   evaluation for non-Lambertian and uncalibrated photometric stereo", IEEE Transactions
   on Pattern Analysis and Machine Intelligence 41(2) (2019) 271-284.
   doi:10.1109/TPAMI.2018.2799222
"""

from __future__ import annotations

import dataclasses
import os
import struct
import warnings
from pathlib import Path

import numpy as np

from hjvision.errors import InputError, InputWarning
from hjvision.grid import Grid
from hjvision.plugins.scenes import imageio as _imageio
from hjvision.plugins.scenes.imageio import read_stack

DILIGENT_FILES = ("filenames.txt", "light_directions.txt", "light_intensities.txt", "mask.png")
DILIGENT_NORMALS = "Normal_gt.mat"
# Light directions whose norm is farther than this from 1 are not unit vectors.
UNIT_TOLERANCE = 1e-3
DEFAULT_MASK = "mask.png"
# Bytes per pixel a load holds at its peak, at most: the float64 stack with three
# channels (color: rgb); gray output holds a third of it. The single-image buffers of
# the reading are left out (one image against k).
LOAD_BYTES_PER_PIXEL = 24


@dataclasses.dataclass
class PhotometricData:
    """A loaded data set: ``images`` (k, H, W) or (k, H, W, 3) in [0, 1], zero off the
    mask; ``lights`` (directional, unit intensity); ``mask`` (H, W) bool; ``grid``
    (``Grid.pixels``); ``gt_normals`` (H, W, 3) or None; diagnostics
    ``intensity_scale`` (the factor that kept the stack in [0, 1]) and
    ``nonfinite_pixels`` (mask pixels dropped for a non-finite value)."""

    images: np.ndarray
    lights: object
    mask: np.ndarray
    grid: Grid
    gt_normals: np.ndarray | None
    intensity_scale: float
    nonfinite_pixels: int


def data_folder(path) -> Path:
    """The folder ``path`` (``~`` expanded); InputError when it does not exist."""
    folder = Path(path).expanduser()
    if not folder.is_dir():
        raise InputError(f"data folder not found: {folder}",
                         hint="give the folder holding the images", where="path")
    return folder


def resolve_layout(path, layout="auto") -> str:
    """``diligent`` or ``folder``; ``auto`` is diligent when filenames.txt exists."""
    if layout != "auto":
        return layout
    return "diligent" if (data_folder(path) / "filenames.txt").is_file() else "folder"


def check_pattern(images: str) -> str:
    """A glob pattern of image files inside the data folder; InputError otherwise."""
    if not isinstance(images, str) or not images.strip():
        raise InputError("the images pattern is empty", hint="e.g. images: '*.png'")
    if "\x00" in images:
        raise InputError(f"the images pattern {images!r} contains a NUL byte")
    if os.path.isabs(images) or images.startswith("~"):
        raise InputError(f"the images pattern {images!r} is absolute",
                         hint="give a pattern relative to the data folder (path), e.g. "
                              "'*.png'")
    return images


def image_files(root: Path, images: str, mask: str | None = None,
                lights: str | None = None) -> list[Path]:
    """The image files of a folder data set, sorted by name, the mask and light files
    (and mask.png) left out."""
    check_pattern(images)
    skip = {DEFAULT_MASK, *(name for name in (mask, lights) if name)}
    skip_paths = {os.path.normpath(root / name) for name in skip}
    try:
        found = sorted(p for p in root.glob(images)
                       if os.path.normpath(p) not in skip_paths and p.is_file())
    except (ValueError, NotImplementedError, OSError) as exc:
        raise InputError(f"the images pattern {images!r} cannot be used: {exc}",
                         hint="e.g. images: '*.png'") from None
    return found


def image_header_shape(path: Path) -> tuple[int, ...] | None:
    """(H, W, channels) from the header of a PNG, BMP or PNM file without decoding it;
    None for other formats or unreadable headers."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
    except OSError:
        return None
    if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
        width, height, depth, color = struct.unpack(">IIBB", head[16:26])
        channels = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}.get(color, 4)
        return (height, width, channels)
    if head[:2] == b"BM" and len(head) >= 26:
        width, height = struct.unpack("<ii", head[18:26])
        return (abs(height), abs(width), 3)
    if head[:1] == b"P" and head[1:2] in b"123456":
        fields = head.split(b"#")[0].split()
        try:
            width, height = int(fields[1]), int(fields[2])
        except (IndexError, ValueError):
            return None
        return (height, width, 3 if head[1:2] in b"36" else 1)
    return None


def estimate_load_bytes(files: list[Path]) -> int:
    """Bytes a load of ``files`` needs at its peak, from the first file's header (0 when
    the header is not one :func:`image_header_shape` reads)."""
    if not files:
        return 0
    shape = image_header_shape(files[0])
    if shape is None:
        return 0
    height, width, _ = shape
    return len(files) * height * width * LOAD_BYTES_PER_PIXEL


def has_ground_truth(path, layout="auto") -> bool:
    """Whether the data set holds ground-truth normals (DiLiGenT's Normal_gt.mat)."""
    return (resolve_layout(path, layout) == "diligent"
            and (data_folder(path) / DILIGENT_NORMALS).is_file())


def light_table(path, table, count, light_frame="opengl", nonunit="error"):
    """Unit directions (k, 3) and intensities (k, 1) or (k, 3) from a light table.

    ``light_frame`` ``opencv`` (y down, z into the scene) is converted by (x, -y, -z);
    rows that are not unit vectors are refused (``nonunit="error"``), normalized
    (``normalize``) or read with their norm as the intensity (``intensity``).
    """
    if len(table) != count:
        raise InputError(f"light file {path} has {len(table)} rows for {count} images",
                         hint="give one light row per image, in the order of the images")
    d = table[:, :3].copy()
    if light_frame == "opencv":
        d[:, 1:] *= -1
    norms = np.linalg.norm(d, axis=1)
    for i, n in enumerate(norms):
        if n == 0:
            raise InputError(f"light file {path}, row {i + 1}: zero light vector",
                             hint="each row points from the surface toward its light")
    intensity = table[:, 3:] if table.shape[1] > 3 else np.ones((count, 1))
    off = np.abs(norms - 1) > UNIT_TOLERANCE
    if off.any() and nonunit == "error":
        i = int(np.argmax(off))
        raise InputError(
            f"light file {path}, row {i + 1}: the direction {d[i].tolist()} is not a unit "
            f"vector (norm {norms[i]:.6g})",
            hint="normalize the rows, or set nonunit: normalize (directions only) or "
                 "nonunit: intensity (the norm is the light's intensity)")
    if nonunit == "intensity":
        intensity = intensity * norms[:, None]
    if np.any(intensity <= 0):
        i = int(np.argmax(np.any(intensity <= 0, axis=1)))
        raise InputError(f"light file {path}, row {i + 1}: intensity must be positive",
                         hint="intensities are the brightness of each light, > 0")
    d = d / norms[:, None]
    if np.any(d[:, 2] <= 0):
        i = int(np.argmax(d[:, 2] <= 0))
        raise InputError(f"light file {path}, row {i + 1}: z <= 0, the light is behind the "
                         f"surface", hint="z points toward the camera; check light_frame")
    return d, intensity


def read_mask(path, shape) -> np.ndarray:
    """A mask image (non-zero inside) of the given shape, as bool."""
    path = Path(path)
    if os.path.lexists(path) and not path.is_file():
        raise InputError(f"mask {path} is not a readable file (a folder, a broken link or "
                         f"a link loop)", hint="give an image file, or remove it")
    mask = _imageio.read_image(path)
    mask = (mask > 0).any(axis=-1) if mask.ndim == 3 else mask > 0
    if mask.shape != tuple(shape):
        raise InputError(f"mask {path.name} is {mask.shape}, the images are {tuple(shape)}",
                         hint="the mask must have the size of the images")
    if not mask.any():
        raise InputError(f"mask {path} is empty", hint="non-zero pixels mark the object")
    return mask


def read_normals(path, mask) -> np.ndarray:
    """DiLiGenT's ``Normal_gt`` (H, W, 3), unit, NaN off the mask and where zero."""
    import scipy.io

    path = Path(path)
    try:
        normals = np.asarray(scipy.io.loadmat(str(path))["Normal_gt"], dtype=np.float64)
    except (ValueError, NotImplementedError, KeyError) as exc:
        raise InputError(f"cannot read the variable Normal_gt from {path}: {exc}",
                         hint="save it as a MATLAB v5/v7 .mat file") from None
    if normals.shape != mask.shape + (3,):
        raise InputError(f"{path.name} holds normals of shape {normals.shape}, the images "
                         f"are {mask.shape}", hint="the normal map must match the images")
    # same frame as ours: x right, y up, z toward the camera
    norm = np.linalg.norm(normals, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = normals / norm
    normals[~mask | (norm[..., 0] == 0)] = np.nan
    return normals


def _finish(images, finite, directions, mask, normals) -> PhotometricData:
    """Mask pixels not finite in some image left out (warned), zero off the mask and the
    stack scaled into [0, 1], all in place."""
    from hjvision.plugins.lights.directional import Directional

    bad = mask & ~finite
    if bad.any():
        warnings.warn(f"{int(bad.sum())} pixels are not finite in some image; they were "
                      f"left out of the mask", InputWarning, stacklevel=3)
        mask = mask & finite
        if not mask.any():
            raise InputError("no pixel of the mask is finite in every image",
                             hint="check the image files")
    off = ~mask  # holds every non-finite pixel: they are never in the mask
    if off.any():
        where = off if images.ndim == 3 else off[..., None]
        for image in images:
            np.copyto(image, 0.0, where=where)
    # zero off the mask: the stack's maximum is the mask's whenever it exceeds 1
    peak = float(images.max())
    scale = 1.0 / peak if peak > 1.0 else 1.0
    if scale != 1.0:
        images *= scale
    return PhotometricData(images, Directional(directions=directions.tolist()), mask,
                           Grid.pixels(mask.shape), normals, scale, int(bad.sum()))


def load_images(path, images="*.png", lights="lights.txt", mask=None, *, color="gray",
                light_frame="opengl", nonunit="error") -> PhotometricData:
    """Load a ``folder`` data set: images matching ``images``, a light file, a mask.

    ``mask`` defaults to mask.png when it exists, else every pixel; ``color`` is
    ``gray`` (mean of the channels) or ``rgb``.

    References
    ----------
    .. [1] R. J. Woodham, "Photometric method for determining surface orientation from
       multiple images", Optical Engineering 19(1) (1980) 139-144.
       doi:10.1117/12.7972479

    Examples
    --------
    >>> import tempfile, cv2, numpy as np
    >>> from pathlib import Path
    >>> folder = Path(tempfile.mkdtemp())
    >>> for k in range(3):
    ...     _ = cv2.imwrite(str(folder / f"{k}.png"), np.full((4, 5), 51, np.uint8))
    >>> _ = (folder / "lights.txt").write_text("0 0 1\\n0.6 0 0.8\\n0 0.6 0.8\\n")
    >>> data = load_images(folder)
    >>> data.images.shape, float(data.images[0, 0, 0]), data.lights.count()
    ((3, 4, 5), 0.2, 3)
    >>> import shutil; shutil.rmtree(folder)
    """
    root = data_folder(path)
    if mask is not None and (not isinstance(mask, str) or not mask.strip()):
        raise InputError("the mask file name is empty",
                         hint="leave mask out (mask.png when it exists, else every pixel)")
    files = image_files(root, images, mask, lights)
    if not files:
        raise InputError(f"no images found in {root} matching {images!r}",
                         hint="set 'images' to a glob pattern")
    table = _imageio.read_table(root / lights, (3, 4, 6), "light")
    directions, intensity = light_table(root / lights, table, len(files), light_frame,
                                        nonunit)
    stack, finite = read_stack(files, intensity, color)
    if mask is None and os.path.lexists(root / DEFAULT_MASK):
        mask = DEFAULT_MASK  # a mask.png that is not a readable file is an error below
    region = (read_mask(root / mask, stack.shape[1:3]) if mask
              else np.ones(stack.shape[1:3], dtype=bool))
    return _finish(stack, finite, directions, region, None)


def load_diligent(path, *, color="gray", light_frame="opengl",
                  nonunit="error") -> PhotometricData:
    """Load a DiLiGenT object folder, with its ground-truth normals when present.

    References
    ----------
    .. [1] B. Shi, Z. Mo, Z. Wu, D. Duan, S.-K. Yeung, P. Tan, "A benchmark dataset and
       evaluation for non-Lambertian and uncalibrated photometric stereo", IEEE
       Transactions on Pattern Analysis and Machine Intelligence 41(2) (2019) 271-284.
       doi:10.1109/TPAMI.2018.2799222
    """
    root = data_folder(path)
    missing = [f for f in DILIGENT_FILES if not (root / f).is_file()]
    if missing:
        raise InputError(f"DiLiGenT folder {root} lacks {', '.join(missing)}",
                         hint="an object folder holds " + ", ".join(DILIGENT_FILES)
                              + f" and optionally {DILIGENT_NORMALS}")
    try:
        names = (root / "filenames.txt").read_text(encoding="utf-8").split()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {root / 'filenames.txt'}: {exc}") from None
    files = [root / n for n in names]
    if not files:
        raise InputError(f"{root / 'filenames.txt'} lists no image",
                         hint="one image file name per line")
    table = _imageio.read_table(root / "light_directions.txt", (3,), "light direction")
    inten = _imageio.read_table(root / "light_intensities.txt", (1, 3), "light intensity")
    if len(inten) != len(files):
        raise InputError(f"light_intensities.txt has {len(inten)} rows for "
                         f"{len(files)} images", hint="one row per image")
    directions, intensity = light_table(root / "light_directions.txt",
                                        np.column_stack([table, inten]), len(files),
                                        light_frame, nonunit)
    stack, finite = read_stack(files, intensity, color)
    mask = read_mask(root / "mask.png", stack.shape[1:3])
    normals = (read_normals(root / DILIGENT_NORMALS, mask)
               if (root / DILIGENT_NORMALS).is_file() else None)
    return _finish(stack, finite, directions, mask, normals)


def load_photometric(path, layout="auto", **options) -> PhotometricData:
    """:func:`load_diligent` or :func:`load_images` by ``layout`` (``auto``: diligent
    when filenames.txt exists); ``options`` go to the loader (the folder layout's
    ``images``, ``lights`` and ``mask`` only to it)."""
    if resolve_layout(path, layout) == "diligent":
        for name in ("images", "lights", "mask"):
            options.pop(name, None)
        return load_diligent(path, **options)
    return load_images(path, **options)
