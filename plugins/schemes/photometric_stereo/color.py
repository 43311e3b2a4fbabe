"""Photometric stereo on colour images: one normal, an albedo per channel.

A Lambertian surface seen in channel c under light l_k gives I_kc = rho_c max(0, n . l_k):
the normal is the same in every channel, only the albedo differs. The mean over the
channels is itself a Lambertian image of albedo mean(rho_c), so any photometric-stereo
method solves it for the normal; then, per pixel and channel, the albedo is the least
squares fit rho_c = sum_k I_kc s_k / sum_k s_k^2 over the lights that light the pixel
(s_k = n . l_k > 0, I_kc finite). On Lambertian data both are exact.
"""

from __future__ import annotations

import numpy as np

from hjvision.errors import InputError


def color_photometric_stereo(images, lights, mask=None, *, method="least_squares",
                             registry=None, **params):
    """Normals and per-channel albedo from (k, H, W, 3) colour images.

    Parameters
    ----------
    images : (k, H, W, 3) array_like
        Intensities in [0, 1], one RGB image per light.
    lights : (k, 3) array_like or Light
        Directions toward the lights scaled by their intensities (the same in every
        channel), as for :func:`hjvision.photometric_stereo`.
    mask : (H, W) array_like of bool, optional
        Pixels to solve (default: every pixel).
    method, registry, **params
        The photometric-stereo method that finds the normal from the channel mean, as
        for :func:`hjvision.photometric_stereo`.

    Returns
    -------
    PhotometricStereoResult
        ``normals`` (H, W, 3) of the method on the channel mean, ``albedo`` (H, W, 3),
        one per channel, NaN where the normal is; the method's ``diagnostics`` plus
        ``channels`` (3).

    Raises
    ------
    InputError
        Images that are not (k, H, W, 3), and whatever the method refuses.

    References
    ----------
    .. [1] R. J. Woodham, "Photometric method for determining surface orientation from
       multiple images", Optical Engineering 19(1) (1980) 139-144.
       doi:10.1117/12.7972479

    Examples
    --------
    >>> import numpy as np
    >>> lights = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.6, 0.8]])
    >>> n = np.array([0.28, 0.0, 0.96])
    >>> rho = np.array([0.9, 0.5, 0.2])
    >>> images = (lights @ n)[:, None, None, None] * rho * np.ones((3, 4, 5, 3))
    >>> result = color_photometric_stereo(images, lights)
    >>> bool(np.allclose(result.normals, n)), bool(np.allclose(result.albedo, rho))
    (True, True)
    """
    from hjvision.plugins.schemes.photometric_stereo import light_matrix, photometric_stereo

    images = np.asarray(images, dtype=np.float64)
    if images.ndim != 4 or images.shape[-1] != 3:
        raise InputError(f"colour images must be (k, H, W, 3), got shape {images.shape}",
                         hint="gray images go to hjvision.photometric_stereo")
    result = photometric_stereo(images.mean(axis=-1), lights, mask, method=method,
                                registry=registry, **params)
    # uncalibrated methods explain the images with the lights they estimate
    matrix = (result.diagnostics["lights"] if "lights" in result.diagnostics
              else light_matrix(lights))
    result.albedo = channel_albedo(images, matrix, result.normals)
    result.diagnostics["channels"] = 3
    return result


def channel_albedo(images: np.ndarray, lights: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(H, W, 3) least-squares albedo per channel given the normals (NaN where the
    normal is, or where no light reaches the pixel)."""
    shading = np.einsum("kd,hwd->khw", lights, np.nan_to_num(normals, nan=0.0))
    finite = np.isfinite(images).all(axis=-1)
    lit = (shading > 0.0) & finite
    s = np.where(lit, shading, 0.0)
    numerator = np.einsum("khw,khwc->hwc", s, np.where(lit[..., None], images, 0.0))
    denominator = np.einsum("khw,khw->hw", s, s)
    with np.errstate(invalid="ignore", divide="ignore"):
        albedo = numerator / denominator[..., None]
    unknown = ~np.isfinite(normals).all(axis=-1) | (denominator <= 0.0)
    albedo[unknown] = np.nan
    return albedo
