"""Photometric stereo: normals and albedo from images under several lights.

:func:`photometric_stereo` is the public function (``hjvision.photometric_stereo``);
every method is a :class:`~hjvision.plugin.PhotometricStereoSolver` whose ``solve``
returns a :class:`PhotometricStereoResult`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hjvision.errors import InputError
from hjvision.plugin import Light, PhotometricStereoSolver


@dataclasses.dataclass
class PhotometricStereoResult:
    """Normals and albedo of a photometric-stereo solve, with its diagnostics.

    Attributes
    ----------
    normals : (H, W, 3) ndarray
        Unit normals (x right, y up, z toward the viewer); NaN outside the mask and where
        a pixel could not be solved.
    albedo : (H, W) ndarray
        Albedo times the light intensity scale; NaN where ``normals`` is.
    diagnostics : dict
        What the method reports; ``least_squares`` gives ``pixels`` (mask pixels),
        ``unsolved_pixels``, ``shadowed_measurements``, ``nonfinite_measurements``,
        ``light_groups`` (distinct sets of usable lights, counted with up to 62 lights)
        and ``path`` (``"light_groups"`` or ``"normal_equations"``, how the shadow rule
        was applied).
    """

    normals: np.ndarray
    albedo: np.ndarray
    diagnostics: dict[str, Any] = dataclasses.field(default_factory=dict)


def light_matrix(lights) -> np.ndarray:
    """(k, 3) intensity-scaled directions of a distant Light plugin or of a (k, 3) array."""
    if isinstance(lights, Light):
        return np.asarray(lights.directions(), dtype=np.float64)
    try:
        return np.asarray(lights, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"cannot read light directions from {type(lights).__name__}",
                         hint="give a (k, 3) array of directions toward the lights, "
                              "scaled by their intensities, or a distant Light plugin"
                         ) from None


def check_lights(solver: PhotometricStereoSolver, lights) -> None:
    """Refuse lights without a constant direction per image (point lights) for a
    calibrated method: it reads one direction per image. Uncalibrated methods do not
    read the lights and take any."""
    if solver.calibrated and isinstance(lights, Light) and not lights.distant:
        raise InputError(
            f"photometric-stereo method {solver.name!r} needs distant lights (one "
            f"direction per image), but light model {lights.name!r} is not distant: its "
            f"direction and irradiance change from pixel to pixel",
            hint="give distant lights (lights: {use: directional, directions: [[x, y, z], "
                 "...]}); or method: {use: uncalibrated}, which does not read the lights "
                 "(it estimates distant ones); or, for one image under a point light, the "
                 "sfs step")


def solver_lights(solver: PhotometricStereoSolver, lights) -> np.ndarray:
    """The (k, 3) light matrix ``solver.solve`` takes: the directions for a calibrated
    method (see :func:`check_lights`); for an uncalibrated one, NaN rows when the lights
    have no constant direction (it reads only their number)."""
    check_lights(solver, lights)
    if isinstance(lights, Light) and not lights.distant:
        return np.full((lights.count(), 3), np.nan)
    return light_matrix(lights)


def photometric_stereo(images, lights, mask=None, *, method="least_squares", registry=None,
                       **params) -> PhotometricStereoResult:
    """Normals and albedo of a Lambertian surface from images under known lights.

    Parameters
    ----------
    images : (k, H, W) or (k, H, W, 3) array_like
        Intensities in [0, 1], one image per light; colour images are averaged over
        channels.
    lights : (k, 3) array_like or Light
        Directions from the surface toward each light, scaled by its intensity (x
        right, y up, z toward the viewer), or a distant Light plugin (uncalibrated
        methods take any Light: they read only the number of lights).
    mask : (H, W) array_like of bool, optional
        Pixels to solve (default: every pixel).
    method : str, dict or PhotometricStereoSolver, optional
        A registered method name (``"least_squares"``), a spec ``{"use": name, ...}``
        or a solver instance.
    registry : Registry, optional
        Where names are looked up (default: the process's registry).
    **params
        Parameters of the method, e.g. ``shadow_threshold=0.02`` for ``least_squares``.

    Returns
    -------
    PhotometricStereoResult
        ``normals`` (H, W, 3), ``albedo`` (H, W), NaN outside the mask and where
        unsolved, and the method's ``diagnostics``.

    Raises
    ------
    InputError
        Fewer images than the method needs, a light matrix of the wrong shape or of
        coplanar directions, lights that are not distant for a calibrated method, a mask
        of another size or an empty one (with a hint).

    References
    ----------
    .. [1] R. J. Woodham, "Photometric method for determining surface orientation from
       multiple images", Optical Engineering 19(1) (1980) 139-144.
       doi:10.1117/12.7972479

    Examples
    --------
    A plane tilted toward +x, seen under three lights:

    >>> import numpy as np
    >>> import hjvision
    >>> lights = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.6, 0.8]])
    >>> n = np.array([0.28, 0.0, 0.96])
    >>> images = 0.5 * (lights @ n)[:, None, None] * np.ones((3, 4, 5))
    >>> result = hjvision.photometric_stereo(images, lights)
    >>> result.normals.shape, bool(np.allclose(result.normals, n))
    ((4, 5, 3), True)
    >>> bool(np.allclose(result.albedo, 0.5)), result.diagnostics["unsolved_pixels"]
    (True, 0)
    """
    from hjvision.plugins.schemes._spec import resolve

    solver = resolve("scheme", method, PhotometricStereoSolver, params, registry)
    images = np.asarray(images)
    if mask is None:
        if images.ndim < 3:
            raise InputError(f"images must be (k, H, W) or (k, H, W, 3), got shape "
                             f"{images.shape}", hint="stack one image per light")
        mask = np.ones(images.shape[1:3], bool)
    return solver.solve(images, solver_lights(solver, lights), mask)
