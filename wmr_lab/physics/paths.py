"""Analysis of recorded planar paths, for the lessons' checks: numpy only.

A check measures what a run did from its recorded poses alone, independently of the model that
produced them: where a body-fixed point went, how fast it moved (central differences), how that
velocity splits along and across a heading, and which circle a path lies on.
"""

from __future__ import annotations

import math

import numpy as np


def body_point_path(
    x: np.ndarray, y: np.ndarray, psi: np.ndarray, bx: float, by: float
) -> np.ndarray:
    """(N, 2) world path of the body-fixed point (bx, by) of a body at poses (x, y, ψ)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.column_stack([x + c * bx - s * by, y + s * bx + c * by])


def central_velocity(path: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Velocity of a sampled path (N, ...) at its interior samples 1 … N-2, by central
    differences (x[k+1] − x[k−1]) / (t[k+1] − t[k−1]); unequal steps are allowed."""
    dt = (t[2:] - t[:-2]).reshape((-1,) + (1,) * (np.ndim(path) - 1))
    return (path[2:] - path[:-2]) / dt


def along_side(vel: np.ndarray, heading: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Components of planar velocities (N, 2) along the heading angle(s) and to its left."""
    c, s = np.cos(heading), np.sin(heading)
    return vel[..., 0] * c + vel[..., 1] * s, vel[..., 1] * c - vel[..., 0] * s


def fit_circle(xy: np.ndarray) -> tuple[float, float, float]:
    """Centre and radius (cx, cy, r) of the algebraic least-squares circle through points (N, 2):
    x² + y² + a x + b y + c = 0."""
    a = np.column_stack([xy[:, 0], xy[:, 1], np.ones(len(xy))])
    rhs = -(xy[:, 0] ** 2 + xy[:, 1] ** 2)
    (aa, bb, cc), *_ = np.linalg.lstsq(a, rhs, rcond=None)
    cx, cy = -float(aa) / 2, -float(bb) / 2
    return cx, cy, math.sqrt(cx * cx + cy * cy - float(cc))
