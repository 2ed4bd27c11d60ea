"""wmr_lab.physics.paths: the path-analysis helpers of the lessons' checks, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_lab.physics import paths


def test_body_point_path_rotates_the_offset_with_the_heading():
    psi = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])
    x, y = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.0, -1.0, 5.0, 2.0])
    got = paths.body_point_path(x, y, psi, 2.0, 0.5)
    expected = [[3.0, 0.5], [1.5, 1.0], [1.0, 4.5], [4.5, 0.0]]
    assert got.shape == (4, 2)
    assert got == pytest.approx(np.array(expected), abs=1e-12)


def test_central_velocity_is_exact_for_a_quadratic_on_unequal_steps():
    t = np.array([0.0, 0.1, 0.25, 0.3, 0.7, 1.0])
    path = np.column_stack([3.0 * t + 1.0, t**2])  # x' = 3; a central difference of t² on
    vel = paths.central_velocity(path, t)  # unequal steps gives t[k+1] + t[k-1]
    assert vel.shape == (4, 2)
    assert vel[:, 0] == pytest.approx(np.full(4, 3.0), abs=1e-12)
    assert vel[:, 1] == pytest.approx(t[2:] + t[:-2], abs=1e-12)
    # a 1-D series gives a 1-D result
    assert paths.central_velocity(5.0 * t, t) == pytest.approx(np.full(4, 5.0), abs=1e-12)


def test_along_side_splits_along_the_heading_and_to_its_left():
    heading = np.array([0.0, math.pi / 2, math.pi / 4])
    vel = np.array([[2.0, 1.0], [2.0, 1.0], [1.0, 1.0]])
    along, side = paths.along_side(vel, heading)
    assert along == pytest.approx([2.0, 1.0, math.sqrt(2.0)], abs=1e-12)
    assert side == pytest.approx([1.0, -2.0, 0.0], abs=1e-12)
    # one heading for every row, and the split keeps the speed
    along, side = paths.along_side(vel, 0.3)
    assert np.hypot(along, side) == pytest.approx(np.hypot(vel[:, 0], vel[:, 1]), abs=1e-12)


def test_fit_circle_recovers_centre_and_radius_from_an_arc():
    a = np.linspace(0.2, 1.4, 25)  # an arc, not the full circle
    xy = np.column_stack([-1.5 + 2.5 * np.cos(a), 0.75 + 2.5 * np.sin(a)])
    cx, cy, r = paths.fit_circle(xy)
    assert (cx, cy, r) == pytest.approx((-1.5, 0.75, 2.5), abs=1e-9)
    assert all(isinstance(q, float) for q in (cx, cy, r))
