"""Tests for wmr_lab.physics.slip: slip ratio (slide 17) and adhesion curves (slide 19)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_lab.physics.slip import (
    SURFACES,
    Burckhardt,
    Pacejka,
    burckhardt,
    curve_for,
    scalable,
    slip_ratio,
    slip_ratio_regularised,
    slip_ratio_regularised_grad,
)

R = 0.25  # wheel radius used in the table; omega* = v / R = 4 v

# (theta_dot, v, expected lambda), worked by hand from the slide-17 definition
SLIP_TABLE = [
    (8.0, 2.0, 0.0),  # pure rolling forward: r theta_dot = v
    (10.0, 2.0, 0.2),  # driving forward: (10 - 8) / 10
    (6.0, 2.0, -0.25),  # braking forward: (6 - 8) / 8
    (5.0, 0.0, 1.0),  # spinning in place
    (0.0, 2.0, -1.0),  # locked wheel skidding forward
    (-8.0, -2.0, 0.0),  # pure rolling in reverse
    (-10.0, -2.0, -0.2),  # driving in reverse: mirrored sign
    (-6.0, -2.0, 0.25),  # braking in reverse
    (-5.0, 0.0, -1.0),  # spinning in place backwards
    (0.0, -2.0, 1.0),  # locked, skidding backwards
    (4.0, -2.0, 1.0),  # opposite signs: raw (4 + 8)/8 = 1.5, clipped
    (-4.0, 2.0, -1.0),  # opposite signs: raw -1.5, clipped
    (12.0, -0.5, 1.0),  # opposite signs: raw (12 + 2)/12, clipped
    (0.0, 0.0, 0.0),  # standstill
]


@pytest.mark.parametrize(("theta_dot", "v", "expected"), SLIP_TABLE)
def test_slip_table(theta_dot, v, expected):
    lam = slip_ratio(theta_dot, v, R)
    assert isinstance(lam, float)
    assert lam == pytest.approx(expected, abs=1e-15)


def test_vectorised_equals_scalar():
    td = np.array([row[0] for row in SLIP_TABLE])
    v = np.array([row[1] for row in SLIP_TABLE])
    vec = slip_ratio(td, v, R)
    assert vec.shape == td.shape
    scal = np.array([slip_ratio(a, b, R) for a, b in zip(td, v, strict=True)])
    np.testing.assert_array_equal(vec, scal)
    # broadcasting: a column of wheel rates against a row of speeds
    grid = slip_ratio(td[:, None], v[None, :], R)
    assert grid.shape == (td.size, v.size)
    assert grid[3, 5] == slip_ratio(td[3], v[5], R)


@pytest.mark.parametrize(
    ("args", "word"),
    [
        ((1.0, 1.0, 0.0), "r"),
        ((1.0, 1.0, -0.1), "r"),
        ((1.0, 1.0, math.nan), "r"),
        ((math.nan, 1.0, 0.1), "theta_dot"),
        ((1.0, math.nan, 0.1), "v"),
        ((np.array([1.0, math.inf]), 1.0, 0.1), "theta_dot"),
    ],
)
def test_bad_arguments(args, word):
    with pytest.raises(ValueError, match=word):
        slip_ratio(*args)


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
radius = st.floats(min_value=1e-3, max_value=5.0)


@settings(max_examples=200, deadline=None)
@given(finite, finite, radius)
def test_slip_sign_and_range(theta_dot, v, r):
    lam = slip_ratio(theta_dot, v, r)
    assert math.isfinite(lam)
    assert -1.0 <= lam <= 1.0
    # sign convention: sign(lambda) = sign(r theta_dot - v), independently of the formula
    s = r * theta_dot - v
    if abs(s) > 1e-9 * max(abs(r * theta_dot), abs(v), 1e-300):
        assert np.sign(lam) == np.sign(s)


@settings(max_examples=200, deadline=None)
@given(finite, finite, radius, st.floats(min_value=1e-3, max_value=1.0))
def test_regularisation_only_near_standstill(theta_dot, v, r, eps):
    lam_reg = slip_ratio_regularised(theta_dot, v, r, eps)
    assert -1.0 <= lam_reg <= 1.0 and math.isfinite(lam_reg)
    if max(abs(theta_dot), abs(v / r)) >= eps:
        assert lam_reg == slip_ratio(theta_dot, v, r)
    else:
        # below eps the ratio is linear in the speed mismatch: (theta_dot - v/r)/eps
        assert lam_reg == pytest.approx((theta_dot - v / r) / eps, rel=1e-12, abs=1e-15)


def test_regularised_eps_zero_is_plain():
    assert slip_ratio_regularised(0.0, 0.0, 0.1, 0.0) == 0.0
    assert slip_ratio_regularised(3.0, 0.2, 0.1, 0.0) == slip_ratio(3.0, 0.2, 0.1)
    with pytest.raises(ValueError, match="eps"):
        slip_ratio_regularised(1.0, 1.0, 0.1, -1.0)


@pytest.mark.parametrize(
    ("theta_dot", "v"),
    [(20.0, 1.7), (15.0, 1.9), (-20.0, -1.7), (-15.0, -1.9), (0.04, 0.001), (0.3, 0.05)],
)
def test_slip_gradient_against_finite_differences(theta_dot, v):
    r, eps, h = 0.1, 0.1, 1e-7
    lam, d_td, d_v = slip_ratio_regularised_grad(theta_dot, v, r, eps)
    assert lam == pytest.approx(slip_ratio_regularised(theta_dot, v, r, eps), abs=1e-15)
    fd_td = (
        slip_ratio_regularised(theta_dot + h, v, r, eps)
        - slip_ratio_regularised(theta_dot - h, v, r, eps)
    ) / (2 * h)
    fd_v = (
        slip_ratio_regularised(theta_dot, v + h, r, eps)
        - slip_ratio_regularised(theta_dot, v - h, r, eps)
    ) / (2 * h)
    assert d_td == pytest.approx(fd_td, rel=1e-6, abs=1e-8)
    assert d_v == pytest.approx(fd_v, rel=1e-6, abs=1e-8)


# ---------------------------------------------------------------- curves

ALL_CURVES = [burckhardt(s) for s in SURFACES] + [
    Pacejka(),
    Pacejka(12.0, 2.3, 0.82, 1.0, "pacejka_wet"),
    scalable(0.8),
    scalable(0.2),
    scalable(0.08),
    scalable(0.3, "snow"),
]
IDS = [c.name for c in ALL_CURVES]
DENSE = np.linspace(0.0, 1.0, 1_000_001)


@pytest.mark.parametrize("curve", ALL_CURVES, ids=IDS)
def test_peak_against_dense_grid(curve):
    lam_star, mu_star = curve.peak()
    mu = curve.mu(DENSE)
    i = int(np.argmax(mu))
    assert mu_star >= mu[i] - 1e-12
    assert mu_star == pytest.approx(mu[i], rel=1e-9)
    assert curve.mu_peak == mu_star
    if curve.has_peak:
        assert lam_star == pytest.approx(DENSE[i], abs=2e-5)
        assert mu[-1] < mu_star - 1e-6  # a genuine interior maximum
    else:
        # no interior peak: mu never decreases on [0, 1] (ice saturates at c1)
        assert lam_star == 1.0
        assert np.all(np.diff(mu) >= 0.0)


@pytest.mark.parametrize("curve", ALL_CURVES, ids=IDS)
def test_odd_symmetry_and_derivative(curve):
    lam = np.linspace(-1.0, 1.0, 2001)
    np.testing.assert_allclose(curve.mu(-lam), -curve.mu(lam), rtol=0, atol=1e-15)
    np.testing.assert_allclose(curve.dmu(-lam), curve.dmu(lam), rtol=1e-14, atol=1e-14)
    assert curve.mu(0.0) == 0.0
    # analytic derivative against central differences away from the kink-free origin
    x = np.concatenate([np.linspace(-0.99, -0.01, 99), np.linspace(0.01, 0.99, 99)])
    h = 1e-6
    fd = (curve.mu(x + h) - curve.mu(x - h)) / (2 * h)
    np.testing.assert_allclose(curve.dmu(x), fd, rtol=1e-6, atol=1e-6)
    # scalar in -> float out
    assert isinstance(curve.mu(0.1), float) and isinstance(curve.dmu(0.1), float)


@pytest.mark.parametrize("curve", ALL_CURVES, ids=IDS)
def test_stable_region(curve):
    lam_star, _ = curve.peak()
    lam = np.linspace(-1.0, 1.0, 4001)
    stable = curve.stable(lam)
    assert stable.dtype == bool
    # stable exactly where |mu| still increases with |lambda|: compare neighbouring values
    inner = np.abs(lam) < lam_star - 1e-3
    outer = np.abs(lam) > lam_star + 1e-3
    assert np.all(stable[inner])
    assert not np.any(stable[outer])
    step = 1e-4
    a = np.abs(lam[inner | outer])
    diff = np.abs(curve.mu(a + step)) - np.abs(curve.mu(a))
    resolved = np.abs(diff) > 1e-13  # ice saturates: its rise is below rounding there
    np.testing.assert_array_equal((diff > 0)[resolved], curve.stable(lam[inner | outer])[resolved])


def test_ice_has_no_peak():
    ice = burckhardt("ice")
    assert not ice.has_peak
    assert ice.peak() == (1.0, ice.mu(1.0))
    assert ice.mu(1.0) == pytest.approx(0.05 * (1 - math.exp(-306.39)))
    assert np.all(ice.stable(np.linspace(-1, 1, 101)))
    # a Burckhardt curve whose peak would lie beyond lambda = 1 has no interior peak either
    flat = Burckhardt(1.0, 2.0, 0.1)
    assert math.log(1.0 * 2.0 / 0.1) / 2.0 > 1.0
    assert not flat.has_peak and flat.peak() == (1.0, flat.mu(1.0))


def test_burckhardt_peak_closed_form_dry_asphalt():
    # lambda* = ln(c1 c2 / c3)/c2, worked by hand for (1.2801, 23.99, 0.52)
    c = burckhardt("dry_asphalt")
    ls = math.log(1.2801 * 23.99 / 0.52) / 23.99
    assert c.peak()[0] == pytest.approx(ls, rel=1e-14)
    assert ls == pytest.approx(0.1700, abs=1e-4)
    assert c.mu_peak == pytest.approx(1.2801 * (1 - math.exp(-23.99 * ls)) - 0.52 * ls)
    assert c.mu_peak == pytest.approx(1.1700, abs=1e-4)


def test_pacejka_peak_is_D():
    for p in (Pacejka(), Pacejka(12.0, 2.3, 0.82, 1.0), Pacejka(5.0, 2.0, 0.3, 1.0)):
        lam_star, mu_star = p.peak()
        assert p.has_peak
        assert mu_star == p.D
        assert p.mu(lam_star) == pytest.approx(p.D, rel=1e-12)
        assert abs(p.dmu(lam_star)) < 1e-6
    no_peak = Pacejka(10.0, 0.9, 1.0, 0.5)  # C <= 1: monotone
    assert not no_peak.has_peak and no_peak.peak() == (1.0, no_peak.mu(1.0))


def test_unknown_surface_lists_known_ones():
    with pytest.raises(ValueError) as info:
        burckhardt("lava")
    msg = str(info.value)
    assert "lava" in msg and "surface" in msg
    for s in SURFACES:
        assert s in msg
    assert set(SURFACES) == {
        "dry_asphalt",
        "wet_asphalt",
        "dry_concrete",
        "cobblestone_dry",
        "cobblestone_wet",
        "snow",
        "ice",
    }


@pytest.mark.parametrize("mp", [0.8, 0.2, 0.08, 1e-4, 2.5])
def test_scalable_peak_equals_mu_peak(mp):
    c = scalable(mp)
    base = burckhardt("dry_asphalt")
    assert c.mu_peak == pytest.approx(mp, rel=1e-13)
    assert c.peak()[0] == pytest.approx(base.peak()[0], rel=1e-13)
    # same shape: mu scales uniformly
    lam = np.linspace(-1, 1, 11)
    np.testing.assert_allclose(c.mu(lam), base.mu(lam) * mp / base.mu_peak, rtol=1e-12)
    assert curve_for(mp).mu_peak == pytest.approx(mp)


@pytest.mark.parametrize("bad", [0.0, -0.2, math.nan, math.inf])
def test_scalable_rejects_bad_mu_peak(bad):
    with pytest.raises(ValueError, match="mu_peak"):
        scalable(bad)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"c1": -1.0, "c2": 1.0, "c3": 0.0},
        {"c1": 1.0, "c2": 0.0, "c3": 0.0},
        {"c1": 1.0, "c2": 1.0, "c3": -0.1},
        {"c1": 0.1, "c2": 1.0, "c3": 0.2},
        {"c1": math.nan, "c2": 1.0, "c3": 0.1},
    ],
)
def test_burckhardt_rejects_bad_coefficients(kwargs):
    with pytest.raises(ValueError):
        Burckhardt(**kwargs)


def test_curve_for_name():
    assert curve_for("snow") == burckhardt("snow")
    with pytest.raises(ValueError, match="known surfaces"):
        curve_for("sand")


@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from(ALL_CURVES),
    st.floats(min_value=-1.0, max_value=1.0),
)
def test_curves_finite_and_bounded(curve, lam):
    mu = curve.mu(lam)
    d = curve.dmu(lam)
    assert math.isfinite(mu) and math.isfinite(d)
    # invariant: the peak bounds |mu| on [-1, 1]; sign(mu) = sign(lambda) (traction opposes slip)
    assert abs(mu) <= curve.mu_peak + 1e-12
    if lam != 0.0:
        assert np.sign(mu) == np.sign(lam)


@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=1e-6, max_value=10.0), st.sampled_from(SURFACES))
def test_scalable_property(mp, shape):
    c = scalable(mp, shape)
    assert c.mu_peak == pytest.approx(mp, rel=1e-12)
    assert np.all(np.isfinite(c.mu(np.linspace(-1, 1, 21))))
