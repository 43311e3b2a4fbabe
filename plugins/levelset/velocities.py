"""Edge-stopping velocities c1 and c2 of level-set segmentation, and the one-sign check.

References
----------
.. [1] R. Malladi, J. A. Sethian, B. C. Vemuri, "Shape modeling with front propagation:
   a level set approach", IEEE Trans. Pattern Anal. Mach. Intell. 17 (1995) 158-175.
   doi:10.1109/34.368173
"""

from __future__ import annotations

import numpy as np

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.lazy import lazy_module

ndimage = lazy_module("scipy.ndimage")


def smooth(image: np.ndarray, sigma: float) -> np.ndarray:
    """G * I: Gaussian of standard deviation ``sigma`` pixels (0: the image itself)."""
    if sigma == 0:
        return np.asarray(image, dtype=np.float64)
    return ndimage.gaussian_filter(np.asarray(image, dtype=np.float64), sigma, mode="nearest")


def edge_strength(image: np.ndarray, grid: Grid, sigma: float) -> np.ndarray:
    """|grad(G * I)| per unit length (central differences, one-sided at the edges)."""
    gx, gy = grid.gradient(smooth(image, sigma))
    return np.hypot(gx, gy)


def velocity_c1(g: np.ndarray, mu: float) -> np.ndarray:
    """c1 = 1 / (1 + g^mu): close to 1 in flat regions, to 0 on strong edges."""
    return 1.0 / (1.0 + g**mu)


def velocity_c2(g: np.ndarray, m1: float | None = None, m2: float | None = None):
    """c2 = 1 - (g - M2) / (M1 - M2), M1 = max g and M2 = min g unless given.

    Returns (c2, M1, M2). With the defaults c2 lies in [0, 1]; given bounds that do not
    enclose the values of g make c2 change sign, which :func:`check_one_sign` refuses.
    """
    m1 = float(np.max(g)) if m1 is None else float(m1)
    m2 = float(np.min(g)) if m2 is None else float(m2)
    if not m1 > m2:
        raise InputError(f"velocity c2 needs M1 > M2, got M1 = {m1:g}, M2 = {m2:g}"
                         + (" (the smoothed image has a constant gradient: nothing to "
                            "segment)" if m1 == m2 else ""),
                         hint="give an image with edges, or M1 > M2, or use velocity c1")
    return 1.0 - (g - m2) / (m1 - m2), m1, m2


def check_one_sign(c: np.ndarray, what: str) -> None:
    """Refuse a velocity taking both signs: the front would move both ways at once."""
    if not np.all(np.isfinite(c)):
        raise InputError(f"velocity {what} is not finite everywhere",
                         hint="check the image for NaN or infinite values")
    lo, hi = float(np.min(c)), float(np.max(c))
    if lo < 0 < hi:
        raise InputError(
            f"velocity {what} changes sign (from {lo:.3g} to {hi:.3g}); the level-set "
            f"segmentation model needs a velocity of one sign (the front either expands "
            f"or shrinks)",
            hint="for c2 leave M1 and M2 unset (max and min of |grad(G*I)|) or choose "
                 "M1 >= max and M2 <= min; pick the direction with 'direction'")
    if lo == hi == 0:
        raise InputError(f"velocity {what} is zero everywhere: the front cannot move",
                         hint="check the image and the velocity parameters")
