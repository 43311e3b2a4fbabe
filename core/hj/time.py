"""Time integrators of method-of-lines HJ schemes, in Shu-Osher form.

Each integrator advances v_t = L(v) by one step using only forward-Euler stages
``stage(u, t, dt[, out]) = u + dt L(u)`` and convex combinations of them, so it inherits the
stability of forward Euler under the same CFL number (strong stability preserving).

References
----------
C.-W. Shu, S. Osher, Efficient implementation of essentially non-oscillatory
shock-capturing schemes, J. Comput. Phys. 77 (1988) 439-471.
S. Gottlieb, C.-W. Shu, Total variation diminishing Runge-Kutta schemes, Math. Comp.
67 (1998) 73-85.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

from hjvision.kernels import prange, specialize, use_parallel

TimeIntegratorName = Literal["euler", "tvd_rk2", "tvd_rk3"]
Stage = Callable[[np.ndarray, float, float], np.ndarray]


def _combine_loop(a, x, b, y, out):
    n, m = x.shape
    for i in prange(n):
        xi = x[i]
        yi = y[i]
        oi = out[i]
        for j in range(m):
            oi[j] = a * xi[j] + b * yi[j]


def _combine(a, x, b, y, out=None):
    """a x + b y in one pass (numpy would allocate two temporaries)."""
    if out is None:
        out = np.empty_like(x)
    specialize(_combine_loop, parallel=use_parallel(x.size))(a, x, b, y, out)
    return out


def forward_euler(stage: Stage, v: np.ndarray, t: float, dt: float, out=None, *,
                  work=None, fused=False) -> np.ndarray:
    """First order: v + dt L(v)."""
    return stage(v, t, dt, out)


def tvd_rk2(stage: Stage, v: np.ndarray, t: float, dt: float, out=None, *, work=None,
            fused=False) -> np.ndarray:
    """Second-order TVD Runge-Kutta (Heun): v/2 + (E(E(v)))/2.

    ``work``: grid-shaped buffers for the intermediate stages (none allocated then);
    ``fused``: ``stage`` accepts ``mix=(a, v0, b)`` and returns a v0 + b E(u) itself, so
    the convex combinations cost no pass of their own (the same arithmetic, in the
    same order, as the separate combination).
    """
    w1, w2 = work if work is not None else (None, None)
    v1 = stage(v, t, dt, w1)
    if fused:
        return stage(v1, t + dt, dt, out, mix=(0.5, v, 0.5))
    return _combine(0.5, v, 0.5, stage(v1, t + dt, dt, w2), out)


def tvd_rk3(stage: Stage, v: np.ndarray, t: float, dt: float, out=None, *, work=None,
            fused=False) -> np.ndarray:
    """Third-order TVD Runge-Kutta of Shu-Osher (``work``, ``fused``: see :func:`tvd_rk2`)."""
    w1, w2, w3 = work if work is not None else (None, None, None)
    v1 = stage(v, t, dt, w1)
    if fused:
        v2 = stage(v1, t + dt, dt, w2, mix=(0.75, v, 0.25))
        return stage(v2, t + 0.5 * dt, dt, out, mix=(1.0 / 3.0, v, 2.0 / 3.0))
    v2 = _combine(0.75, v, 0.25, stage(v1, t + dt, dt, w3), w2)
    return _combine(1.0 / 3.0, v, 2.0 / 3.0, stage(v2, t + 0.5 * dt, dt, w3), out)


TIME_INTEGRATORS: dict[str, Callable] = {
    "euler": forward_euler,
    "tvd_rk2": tvd_rk2,
    "tvd_rk3": tvd_rk3,
}
TIME_INTEGRATOR_ORDER = {"euler": 1, "tvd_rk2": 2, "tvd_rk3": 3}
TIME_INTEGRATOR_BUFFERS = {"euler": 0, "tvd_rk2": 2, "tvd_rk3": 3}
