"""Write crack_normals.png and crack_depth.npy, the data of the integrate_*.yaml examples.

The surface of benchmarks/integration_table.py at 128 x 128 (pixel units): a 15 px bump
with a crack along x = 0, y < 0, where the lower-left quadrant is raised by -0.6 y (0 at
the crack's tip, 38 px at the border). The normal map is a 16-bit PNG in the n = 2 c - 1
coding (x right, y up, z toward the viewer); the depth is the height in pixels.

Run from the repository root: ``.venv/bin/python examples/data/make_crack.py``.
"""

from pathlib import Path

import cv2
import numpy as np

from hjvision.grid import Grid

N = 128
HERE = Path(__file__).resolve().parent


def crack(n=N):
    X, Y = Grid.pixels((n, n)).mesh()
    s = n / 256
    f = 30 * s * np.exp(-((X - 20 * s) ** 2 + (Y + 10 * s) ** 2) / (2 * (60 * s) ** 2))
    lower = (X < 0) & (Y < 0)
    z = f + np.where(lower, -0.6 * Y, 0.0)
    p = -(X - 20 * s) / (60 * s) ** 2 * f
    q = -(Y + 10 * s) / (60 * s) ** 2 * f + np.where(lower, -0.6, 0.0)
    return z, p, q


if __name__ == "__main__":
    z, p, q = crack()
    n = np.stack([-p, -q, np.ones_like(p)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    coded = np.rint((n + 1) / 2 * 65535).astype(np.uint16)
    assert cv2.imwrite(str(HERE / "crack_normals.png"), coded[..., ::-1])  # cv2 is BGR
    np.save(HERE / "crack_depth.npy", z.astype(np.float32))
