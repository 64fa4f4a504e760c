"""The world around the body: a ground and static objects (points, boxes, spheres).

An edit keeps joints above the ground and out of objects (inequalities) and
holds distances between joints and objects (equalities); the paper's "distance
constraints between several points of the skeleton or environmental objects"
(Le Naour et al. 2013, sec. 5). Each shape answers two questions about
points: where is my nearest surface point, and how far inside me is this
point. :mod:`motionlap.toolkit.keeping` turns the answers into position rows of the
solver.

Units are the clip's (after ``--scale``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Point:
    """A point in the world: ``point`` (3,) float."""

    name: str
    point: np.ndarray

    def to_json(self) -> dict:
        return {"name": self.name, "point": [float(x) for x in self.point]}

    def nearest_surface(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest surface points (m, 3) and unit outward normals there (m, 3) of points X."""
        d = X - self.point
        return np.broadcast_to(self.point, X.shape).copy(), _unit(d)

    def depth(self, X: np.ndarray) -> np.ndarray:
        """How far inside each point is: (m,) float, negative outside (a point has no inside)."""
        return -np.linalg.norm(X - self.point, axis=1)


@dataclass(frozen=True)
class Sphere:
    """A ball: ``center`` (3,) float, ``radius`` >= 0."""

    name: str
    center: np.ndarray
    radius: float

    def to_json(self) -> dict:
        return {"name": self.name, "sphere": {"center": [float(x) for x in self.center],
                                              "radius": float(self.radius)}}

    def nearest_surface(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = _unit(X - self.center)
        return self.center + self.radius * n, n

    def depth(self, X: np.ndarray) -> np.ndarray:
        return self.radius - np.linalg.norm(X - self.center, axis=1)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: ``low`` (3,) and ``high`` (3,) corners, ``low <= high``."""

    name: str
    low: np.ndarray
    high: np.ndarray

    def to_json(self) -> dict:
        return {"name": self.name, "box": {"min": [float(x) for x in self.low],
                                           "max": [float(x) for x in self.high]}}

    def nearest_surface(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.clip(X, self.low, self.high)
        outside = np.any(q != X, axis=1)
        normal = _unit(X - q)
        inside = np.flatnonzero(~outside)
        if len(inside):
            # inside: out through the nearest face
            Xi = X[inside]
            gaps = np.concatenate([Xi - self.low, self.high - Xi], axis=1)   # (m, 6)
            face = gaps.argmin(axis=1)
            axis, sign = face % 3, np.where(face < 3, -1.0, 1.0)
            qi = Xi.copy()
            qi[np.arange(len(Xi)), axis] = np.where(face < 3, self.low[axis], self.high[axis])
            ni = np.zeros_like(Xi)
            ni[np.arange(len(Xi)), axis] = sign
            q[inside], normal[inside] = qi, ni
        return q, normal

    def depth(self, X: np.ndarray) -> np.ndarray:
        q = np.clip(X, self.low, self.high)
        out = np.linalg.norm(X - q, axis=1)
        inner = np.minimum(X - self.low, self.high - X).min(axis=1)
        return np.where(out > 0, -out, inner)


@dataclass(frozen=True)
class Ground:
    """The half-space above ``height`` along the unit vector ``up``."""

    height: float
    up: np.ndarray

    def nearest_surface(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = X @ self.up
        return X + (self.height - h)[:, None] * self.up, np.broadcast_to(self.up, X.shape).copy()

    def depth(self, X: np.ndarray) -> np.ndarray:
        return self.height - X @ self.up


Shape = Point | Sphere | Box | Ground


def _unit(d: np.ndarray) -> np.ndarray:
    """Rows of ``d`` made unit; a zero row becomes +Y (any direction is as near)."""
    n = np.linalg.norm(d, axis=1, keepdims=True)
    out = np.where(n > 0, d / np.where(n > 0, n, 1.0), 0.0)
    out[n[:, 0] == 0, 1] = 1.0
    return out


def outside_targets(shape: Shape, X: np.ndarray, margin: float | np.ndarray = 0.0
                    ) -> np.ndarray:
    """Where points X (m, 3) go to lie ``margin`` outside ``shape``: its nearest offset surface."""
    q, n = shape.nearest_surface(X)
    return q + np.asarray(margin, dtype=np.float64).reshape(-1, 1) * n


def at_distance_targets(shape: Shape, X: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Where points X (m, 3) go to be ``length`` (m,) from the shape's nearest surface point."""
    q, n = shape.nearest_surface(X)
    outside = shape.depth(X) <= 0
    d = X - q
    direction = np.where(outside[:, None] & (np.linalg.norm(d, axis=1) > 0)[:, None],
                         _unit(d), n)
    return q + length[:, None] * direction


def distance_to(shape: Shape, X: np.ndarray) -> np.ndarray:
    """Distance of points X (m, 3) to the shape's nearest surface point: (m,) float."""
    q, _ = shape.nearest_surface(X)
    return np.linalg.norm(X - q, axis=1)
