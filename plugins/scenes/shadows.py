"""Cast shadows on height fields: ray marching from each surface point toward its light.

A point is in a cast shadow when the segment toward its light meets the surface first
(an attached shadow, a normal facing away from the light, is the reflectance model's
business). The march samples the height field bilinearly with half-cell steps.
"""

from __future__ import annotations

import numpy as np

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.kernels import jit, prange


@jit(parallel=True)
def _march(height, x0, y0, dx, dy, origins, directions, t_max, z_max, bias):
    rows, cols = height.shape
    n = origins.shape[0]
    shadow = np.zeros(n, dtype=np.bool_)
    h = min(dx, dy)
    for r in prange(n):
        ox, oy, oz = origins[r, 0], origins[r, 1], origins[r, 2]
        lx, ly, lz = directions[r, 0], directions[r, 1], directions[r, 2]
        horizontal = np.sqrt(lx * lx + ly * ly)
        if horizontal < 1e-12:
            continue  # straight up: a height field cannot overhang its own point
        step = 0.5 * h / horizontal
        t = 2.0 * step
        while t < t_max[r]:
            z = oz + t * lz
            if z > z_max:
                break
            # fractional (row, col) of the ray point; rows run down, y up
            fc = (ox + t * lx - x0) / dx
            fr = (y0 - (oy + t * ly)) / dy
            if fc < 0.0 or fr < 0.0 or fc > cols - 1 or fr > rows - 1:
                break
            j = min(int(fc), cols - 2)
            i = min(int(fr), rows - 2)
            a, b = fc - j, fr - i
            top = (1 - a) * height[i, j] + a * height[i, j + 1]
            bottom = (1 - a) * height[i + 1, j] + a * height[i + 1, j + 1]
            if (1 - b) * top + b * bottom > z + bias:
                shadow[r] = True
                break
            t += step
    return shadow


def cast_shadows(height, grid, points, directions, t_max=None):
    """Which rays from ``points`` (n, 3) along unit ``directions`` (n, 3) hit the height
    field ``height`` (on ``grid``, NaN outside the surface) before ``t_max`` (n,).

    Ray marching with half-cell steps and bilinear interpolation; it starts two steps
    away from the point and ignores crossings smaller than 1% of a cell, so that a
    convex surface does not shadow itself.
    """
    field = np.where(np.isfinite(height), height, -1e30)
    n = len(points)
    t_max = np.full(n, np.inf) if t_max is None else np.asarray(t_max, dtype=np.float64)
    z_max = float(np.nanmax(height))
    bias = 0.01 * min(grid.dx, grid.dy)
    return _march(np.ascontiguousarray(field, dtype=np.float64), float(grid.x0),
                  float(grid.y0), float(grid.dx), float(grid.dy),
                  np.ascontiguousarray(points, dtype=np.float64),
                  np.ascontiguousarray(directions, dtype=np.float64), t_max, z_max, bias)


def scene_shadows(fn, shape, lights, points, offset=(0.0, 0.0, 0.0)):
    """(k, n) bool: which surface ``points`` (n, 3) lie in the cast shadow of each light.

    ``points`` are on the height field ``fn`` in its object frame (placed in the world
    at ``offset``); the field is marched on the regular grid ``Grid.from_bounds(shape)``
    of the unit square, whatever the camera, since perspective pixels sample it
    unevenly. Rays stop at the light: ``lights.distances`` (infinite for distant lights).

    Examples
    --------
    >>> import numpy as np
    >>> from hjvision.plugins.lights.directional import Directional
    >>> from hjvision.plugins.scenes.surfaces import step
    >>> lights = Directional(directions=[[-1.0, 0.0, 1.0]])
    >>> points = np.array([[0.1, 0.0, 0.1], [0.3, 0.0, 0.1]])  # on the lower plane
    >>> scene_shadows(step, (101, 101), lights, points).tolist()
    [[True, False]]
    """
    grid = Grid.from_bounds(shape)
    height = fn(*grid.mesh())[0]
    points = np.asarray(points, dtype=np.float64)
    world = points + np.asarray(offset, dtype=np.float64)
    dirs, _ = lights.incident(world)
    try:
        reach = lights.distances(world)
    except NotImplementedError:
        raise InputError(f"cast shadows toward light {lights.name!r} need its distances",
                         hint="implement Light.distances (or positions), or use "
                              "directional or point lights") from None
    shadowed = np.zeros((lights.count(), len(points)), dtype=bool)
    for k in range(lights.count()):
        t_max = None if np.all(np.isinf(reach[k])) else reach[k]
        shadowed[k] = cast_shadows(height, grid, points, dirs[k], t_max)
    return shadowed
