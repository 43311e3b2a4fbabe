"""Initial fronts as unions of shapes, with exact signed distances.

Signed distances here are positive inside, zero on the boundary, negative outside. The
rhombus and box distances are those of I. Quilez, "2D distance functions"
(iquilezles.org), the disc's is the plain one.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hjvision.errors import InputError
from hjvision.grid import Grid


class _Shape(BaseModel):
    model_config = ConfigDict(extra="forbid", defer_build=True)

    center: tuple[float, float] = Field((0.0, 0.0), description="Centre (x, y), physical.")
    angle: float = Field(0.0, description="Rotation in degrees, counter-clockwise.")

    def _local(self, X, Y):
        """Coordinates in the shape's own frame (centred, unrotated)."""
        theta = np.deg2rad(self.angle)
        dx, dy = X - self.center[0], Y - self.center[1]
        cos, sin = np.cos(theta), np.sin(theta)
        return cos * dx + sin * dy, -sin * dx + cos * dy

    def signed_distance(self, X, Y) -> np.ndarray:
        raise NotImplementedError


class Disc(_Shape):
    """A disc (a circle as a front)."""

    type: Literal["disc", "circle"] = Field(description="'disc' or 'circle' (same shape).")
    radius: float = Field(gt=0, description="Radius, physical units.")

    def signed_distance(self, X, Y):
        px, py = self._local(X, Y)
        return self.radius - np.hypot(px, py)


class Rectangle(_Shape):
    """An axis-aligned (or rotated) rectangle; a square has equal half sizes."""

    type: Literal["rectangle", "square"] = Field(description="'rectangle' or 'square'.")
    half_size: tuple[float, float] = Field(
        description="Half width and half height (a, b), physical units; both > 0.")

    def signed_distance(self, X, Y):
        a, b = self.half_size
        if a <= 0 or b <= 0:
            raise InputError(f"{self.type} half_size must be positive, got {self.half_size}")
        px, py = self._local(X, Y)
        qx, qy = np.abs(px) - a, np.abs(py) - b
        outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
        inside = np.minimum(np.maximum(qx, qy), 0.0)
        return -(outside + inside)


class Rhombus(_Shape):
    """The rhombus |x|/a + |y|/b <= 1 (half diagonals a, b)."""

    type: Literal["rhombus"] = Field(description="'rhombus'.")
    half_diagonals: tuple[float, float] = Field(
        description="Half diagonals (a along x, b along y), physical units; both > 0.")

    def signed_distance(self, X, Y):
        a, b = self.half_diagonals
        if a <= 0 or b <= 0:
            raise InputError(f"rhombus half_diagonals must be positive, got {a, b}")
        px, py = self._local(X, Y)
        px, py = np.abs(px), np.abs(py)
        # Closest point on the edge from (a, 0) to (0, b), parametrised by h in [-1, 1].
        h = np.clip(((a - 2 * px) * a - (b - 2 * py) * b) / (a * a + b * b), -1.0, 1.0)
        d = np.hypot(px - 0.5 * a * (1 - h), py - 0.5 * b * (1 + h))
        return -d * np.sign(px * b + py * a - a * b)


Shape = Annotated[Disc | Rectangle | Rhombus, Field(discriminator="type")]


def union_signed_distance(shapes, X, Y) -> np.ndarray:
    """max_k of the shapes' signed distances.

    Exact outside the union and inside any part that overlaps no other shape; inside an
    overlap it is a lower bound of the distance to the boundary (still a valid
    representation function: positive inside, zero on the boundary).
    """
    if not shapes:
        raise InputError("no shape given", hint="give at least one shape")
    return np.max([s.signed_distance(X, Y) for s in shapes], axis=0)



def default_front(grid: Grid, direction: str) -> list[Disc | Rectangle]:
    """The front a segmentation starts from when none is given.

    Expanding: a circle of a tenth of the shorter side at the centre of the image.
    Shrinking: a rectangle three cells inside the image border.
    """
    X, Y = grid.mesh()
    cx, cy = float(X.mean()), float(Y.mean())
    wx = (grid.shape[1] - 1) * grid.dx / 2
    wy = (grid.shape[0] - 1) * grid.dy / 2
    if direction == "expand":
        r = 0.1 * 2 * min(wx, wy)
        return [Disc(type="circle", center=(cx, cy), radius=r)]
    return [Rectangle(type="rectangle", center=(cx, cy),
                      half_size=(wx - 3 * grid.dx, wy - 3 * grid.dy))]
