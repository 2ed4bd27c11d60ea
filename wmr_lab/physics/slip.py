"""Wheel slip ratio and adhesion-slip curves mu(lambda) (lecture slides 17 and 19).

Slip ratio (slide 17)::

    lambda = (theta_dot - omega*) / max(|theta_dot|, |omega*|),   omega* = v / r

clipped to [-1, 1]; lambda(0, 0) = 0.  The sign convention is
``sign(lambda) = sign(r * theta_dot - v)``: the contact point of the wheel moves backwards
relative to the ground when lambda > 0, so a traction force ``F = mu(lambda) * N`` with an
*odd* mu pushes the wheel centre the right way in all four quadrants.  Driving forward:
0 pure rolling, 1 spinning in place, -1 locked and skidding; in reverse the signs mirror.

Adhesion-slip curves (slide 19; the lecture's figure is from Dugoff et al. 1970):

* :class:`Burckhardt` -- ``mu = c1 (1 - exp(-c2 lambda)) - c3 lambda`` (lambda >= 0), with the
  road-surface table of Burckhardt (1993), *Fahrwerktechnik: Radschlupf-Regelsysteme*, as
  reproduced in U. Kiencke and L. Nielsen, *Automotive Control Systems*, Springer 2000/2005
  (section on tyre-road friction), see :func:`burckhardt`.
* :class:`Pacejka` -- the "magic formula" ``mu = D sin(C atan(B l - E (B l - atan(B l))))``.
* :func:`scalable` -- a Burckhardt shape scaled so that its peak is a chosen ``mu_peak``
  (the lecture's 0.8 / 0.2 / 0.08 of slide 22).

Every curve is odd in lambda, has an analytic derivative ``dmu`` (for Jacobians), a peak
``peak() -> (lam_star, mu_star)`` on the positive side, ``has_peak``, ``mu_peak`` and
``stable(lam)`` (True where |mu| still increases with |lambda|: d mu / d lambda > 0 on the
positive side, mirrored on the negative side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np

from wmr_lab.physics._scipy import brentq

__all__ = [
    "SURFACES",
    "BURCKHARDT_TABLE",
    "AdhesionCurve",
    "Burckhardt",
    "Pacejka",
    "burckhardt",
    "curve_for",
    "scalable",
    "slip_ratio",
    "slip_ratio_regularised",
    "slip_ratio_regularised_grad",
    "slip_ratio_regularised_grad_array",
]


def _check_radius(r: float) -> float:
    r = float(r)
    if not math.isfinite(r) or r <= 0.0:
        raise ValueError(f"r (wheel radius) must be a finite number > 0 m, got {r!r}")
    return r


def _as_array(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return a


def _out(a: np.ndarray, scalar: bool):
    return float(a) if scalar else a


def _slip_float(td: float, vv: float, r: float, eps: float) -> float:
    """The same formula in plain float math (lessons call it per wheel per step)."""
    if not (math.isfinite(td) and math.isfinite(vv)):
        name = "theta_dot" if not math.isfinite(td) else "v"
        raise ValueError(
            f"{name} must be finite (no NaN or inf), got {td if name == 'theta_dot' else vv!r}"
        )
    w = vv / r
    den = max(abs(td), abs(w), eps)
    if den <= 0.0:
        return 0.0
    lam = td / den - w / den
    return -1.0 if lam < -1.0 else (1.0 if lam > 1.0 else lam)


def _slip(theta_dot, v, r: float, eps: float):
    r = _check_radius(r)
    if type(theta_dot) is float and type(v) is float:
        return _slip_float(theta_dot, v, r, eps)
    td = _as_array("theta_dot", theta_dot)
    vv = _as_array("v", v)
    scalar = td.ndim == 0 and vv.ndim == 0
    w = vv / r
    den = np.maximum(np.abs(td), np.abs(w))
    if eps > 0.0:
        den = np.maximum(den, eps)
    safe = np.where(den > 0.0, den, 1.0)
    # td/den - w/den (not (td - w)/den) so that huge opposite-sign inputs cannot overflow
    lam = np.where(den > 0.0, td / safe - w / safe, 0.0)
    return _out(np.clip(lam, -1.0, 1.0), scalar)


def slip_ratio(theta_dot, v, r: float):
    """Slip ratio of a wheel (slide 17), numpy-vectorised.

    ``lambda = (theta_dot - omega*) / max(|theta_dot|, |omega*|)``, ``omega* = v / r``,
    clipped to [-1, 1] (with opposite signs of theta_dot and omega* the raw ratio reaches +-2),
    and ``lambda(0, 0) = 0``.  No regularisation here (see :func:`slip_ratio_regularised`).

    Parameters: theta_dot -- wheel angular velocity [rad/s]; v -- wheel-centre velocity along
    the wheel's heading [m/s]; r -- wheel radius [m] (> 0).
    Returns a float for scalar inputs, otherwise an array (broadcast).
    Sign: ``sign(lambda) = sign(r theta_dot - v)``.
    Raises ValueError for r <= 0 or non-finite inputs.
    """
    return _slip(theta_dot, v, r, 0.0)


def slip_ratio_regularised(theta_dot, v, r: float, eps: float):
    """Regularised slip ratio used by the dynamics.

    ``lambda = (theta_dot - v/r) / max(|theta_dot|, |v/r|, eps)``, clipped to [-1, 1], with
    eps [rad/s] > 0.  It equals :func:`slip_ratio` exactly whenever
    ``max(|theta_dot|, |v/r|) >= eps``, so eps changes nothing away from standstill; it only
    makes lambda (and the traction force) go continuously to zero at standstill instead of
    jumping, which keeps the ODE Lipschitz.  eps = 0 gives :func:`slip_ratio`.
    """
    eps = float(eps)
    if not math.isfinite(eps) or eps < 0.0:
        raise ValueError(f"eps (slip regularisation, rad/s) must be finite and >= 0, got {eps!r}")
    return _slip(theta_dot, v, r, eps)


def slip_ratio_regularised_grad(
    theta_dot: float, v: float, r: float, eps: float
) -> tuple[float, float, float]:
    """Scalar regularised slip ratio and its partial derivatives.

    Returns ``(lam, dlam/dtheta_dot, dlam/dv)``.  With ``D = max(|theta_dot|, |v/r|, eps)``
    and ``lam = (theta_dot - v/r) / D``:
    ``dlam/dtheta_dot = (1 - lam dD/dtheta_dot) / D``,
    ``dlam/dv = (-1 - lam dD/domega*) / (r D)``, where dD/d(.) is sign(.) for the argument
    that attains the max and 0 otherwise.  Where the ratio is clipped at +-1 both derivatives
    are 0.  Plain floats, no checks (hot path of the Jacobians); eps must be > 0.
    """
    w = v / r
    atd = abs(theta_dot)
    aw = abs(w)
    if atd >= aw and atd >= eps:
        d = atd
        dd_td, dd_w = math.copysign(1.0, theta_dot), 0.0
    elif aw >= eps:
        d = aw
        dd_td, dd_w = 0.0, math.copysign(1.0, w)
    else:
        d = eps
        dd_td = dd_w = 0.0
    lam = (theta_dot - w) / d
    # clipped only when the raw ratio is beyond +-1 (opposite signs); exactly +-1 (spinning in
    # place, or locked) keeps the one-sided derivative of the unclipped branch
    if lam > 1.0:
        return 1.0, 0.0, 0.0
    if lam < -1.0:
        return -1.0, 0.0, 0.0
    return lam, (1.0 - lam * dd_td) / d, (-1.0 - lam * dd_w) / (r * d)


def slip_ratio_regularised_grad_array(theta_dot, v, r: float, eps: float):
    """Vectorised :func:`slip_ratio_regularised_grad`: the same value and partials elementwise.

    ``lam = (theta_dot - v/r) / D``, ``D = max(|theta_dot|, |v/r|, eps)`` with the same
    tie-breaking (theta_dot wins a tie, eps is used only when both are below it),
    ``dlam/dtheta_dot = (1 - lam dD/dtheta_dot) / D``, ``dlam/dv = (-1 - lam dD/domega*) / (r D)``;
    both partials are 0 where the raw ratio is beyond +-1 and clipped (exactly +-1 keeps the
    one-sided derivative), as in the scalar function (slide 17).  theta_dot [rad/s] and v
    [m/s] broadcast; returns three float arrays of the broadcast shape.  Like the scalar
    function the arrays are not checked (hot path); r and eps must be finite and > 0
    (ValueError otherwise).
    """
    r = _check_radius(r)
    eps = float(eps)
    if not math.isfinite(eps) or eps <= 0.0:
        raise ValueError(f"eps (slip regularisation, rad/s) must be finite and > 0, got {eps!r}")
    td = np.asarray(theta_dot, dtype=float)
    w = np.asarray(v, dtype=float) / r
    atd = np.abs(td)
    aw = np.abs(w)
    # max(|theta_dot|, |w|, eps) is the branch value of the scalar function; the masks pick
    # which argument's sign enters dD (theta_dot on a tie, neither when eps is the max)
    d = np.maximum(np.maximum(atd, aw), eps)
    s_td = np.copysign((atd >= aw) & (atd >= eps), td)
    s_w = np.copysign((aw > atd) & (aw >= eps), w)
    raw = (td - w) / d
    g_td = (1.0 - raw * s_td) / d
    g_v = (-1.0 - raw * s_w) / (r * d)
    # clipped beyond +-1: value +-1, partials 0 (NaN stays NaN, as in the scalar function)
    keep = np.abs(raw) <= 1.0
    keep |= np.isnan(raw)
    return np.minimum(np.maximum(raw, -1.0), 1.0), g_td * keep, g_v * keep


@runtime_checkable
class AdhesionCurve(Protocol):
    """Protocol of every adhesion-slip curve (all methods vectorised, odd in lambda)."""

    name: str

    def mu(self, lam): ...

    def dmu(self, lam): ...

    def peak(self) -> tuple[float, float]: ...

    @property
    def has_peak(self) -> bool: ...

    @property
    def mu_peak(self) -> float: ...

    def stable(self, lam): ...


class _CurveMixin:
    @property
    def _peak_info(self) -> tuple[tuple[float, float], bool]:
        """((lam_star, mu_star), has_peak): each curve computes it (a cached property)."""
        raise NotImplementedError

    def peak(self) -> tuple[float, float]:
        """(lam_star, mu_star) on the positive side; (1.0, mu(1.0)) if there is no interior peak."""
        return self._peak

    @property
    def has_peak(self) -> bool:
        """True when mu has an interior maximum on (0, 1]."""
        return self._peak_info[1]

    @property
    def mu_peak(self) -> float:
        """The peak adhesion coefficient, ``peak()[1]``."""
        return self._peak[1]

    @cached_property
    def _peak(self) -> tuple[float, float]:
        return self._peak_info[0]

    def stable(self, lam):
        """Boolean mask: True where |mu| increases with |lambda| (``dmu/dlambda > 0``;
        dmu is even, so this mirrors the positive side onto the negative side)."""
        d = np.asarray(self.dmu(lam)) > 0.0
        return d if d.ndim else bool(d)


@dataclass(frozen=True)
class Burckhardt(_CurveMixin):
    """Burckhardt adhesion curve (slide 19 shape; Burckhardt 1993).

    ``mu(lambda) = c1 (1 - exp(-c2 lambda)) - c3 lambda`` for lambda >= 0 and
    ``mu(-lambda) = -mu(lambda)``.  ``dmu/dlambda = c1 c2 exp(-c2 |lambda|) - c3`` (even).
    Peak: ``lambda* = ln(c1 c2 / c3) / c2`` when c3 > 0 and lambda* <= 1, with
    ``mu* = c1 - c3 / c2 - c3 lambda*``; otherwise (e.g. ice, c3 = 0) there is no interior
    peak and ``peak()`` returns ``(1.0, mu(1.0))``.
    Requires c1 > 0, c2 > 0, c3 >= 0 and c1 c2 > c3 (mu rises from lambda = 0).
    """

    c1: float
    c2: float
    c3: float
    name: str = "burckhardt"

    def __post_init__(self) -> None:
        for nm in ("c1", "c2", "c3"):
            val = getattr(self, nm)
            if not math.isfinite(val):
                raise ValueError(f"{nm} must be finite, got {val!r}")
        if self.c1 <= 0 or self.c2 <= 0 or self.c3 < 0:
            raise ValueError(
                f"Burckhardt needs c1 > 0, c2 > 0, c3 >= 0, got c1={self.c1}, c2={self.c2}, "
                f"c3={self.c3}"
            )
        if self.c1 * self.c2 <= self.c3:
            raise ValueError("Burckhardt needs c1*c2 > c3 (initial slope dmu/dlambda(0) > 0)")

    def mu(self, lam):
        """Adhesion coefficient (vectorised, odd)."""
        a = np.asarray(lam, dtype=float)
        m = np.abs(a)
        # -expm1(-x) = 1 - exp(-x) without cancellation, so sign(mu) = sign(lambda) for tiny lambda
        out = np.sign(a) * (-self.c1 * np.expm1(-self.c2 * m) - self.c3 * m)
        return float(out) if out.ndim == 0 else out

    def dmu(self, lam):
        """Analytic d mu / d lambda (vectorised, even)."""
        a = np.asarray(lam, dtype=float)
        out = self.c1 * self.c2 * np.exp(-self.c2 * np.abs(a)) - self.c3
        return float(out) if out.ndim == 0 else out

    def mu_scalar(self, lam: float) -> float:
        """Fast scalar mu (no numpy), same values as :meth:`mu`."""
        m = abs(lam)
        return math.copysign(-self.c1 * math.expm1(-self.c2 * m) - self.c3 * m, lam)

    def dmu_scalar(self, lam: float) -> float:
        """Fast scalar dmu (no numpy)."""
        return self.c1 * self.c2 * math.exp(-self.c2 * abs(lam)) - self.c3

    @cached_property
    def _peak_info(self) -> tuple[tuple[float, float], bool]:
        if self.c3 > 0.0:
            ls = math.log(self.c1 * self.c2 / self.c3) / self.c2
            if 0.0 < ls <= 1.0:
                return (ls, self.c1 - self.c3 / self.c2 - self.c3 * ls), True
        return (1.0, self.mu_scalar(1.0)), False


@dataclass(frozen=True)
class Pacejka(_CurveMixin):
    """Pacejka "magic formula" for the longitudinal adhesion coefficient.

    ``mu = D sin(C atan(B l - E (B l - atan(B l))))`` (odd in l = lambda).  With
    ``x = B l`` and ``phi = x - E (x - atan x)``:
    ``dmu/dl = D C cos(C atan phi) / (1 + phi^2) * B ((1 - E) + E / (1 + x^2))``.
    The peak is where ``C atan(phi) = pi/2`` (needs C > 1), i.e. ``phi = tan(pi / (2C))``,
    solved for x with brentq; if it lies beyond lambda = 1 (or C <= 1) there is no interior
    peak and ``peak()`` returns ``(1.0, mu(1.0))``.

    The defaults B = 10, C = 1.9, D = 1, E = 0.97 are the commonly quoted "dry tarmac" set
    (e.g. the MathWorks Simscape "Tire-Road Interaction (Magic Formula)" table:
    dry 10/1.9/1/0.97, wet 12/2.3/0.82/1, snow 5/2/0.3/1, ice 4/2/0.1/1).
    Requires B, C, D > 0 and E <= 1 (phi monotone in x).
    """

    B: float = 10.0
    C: float = 1.9
    D: float = 1.0
    E: float = 0.97
    name: str = "pacejka_dry"

    def __post_init__(self) -> None:
        for nm in ("B", "C", "D", "E"):
            val = getattr(self, nm)
            if not math.isfinite(val):
                raise ValueError(f"{nm} must be finite, got {val!r}")
        if self.B <= 0 or self.C <= 0 or self.D <= 0:
            raise ValueError(f"Pacejka needs B, C, D > 0, got B={self.B}, C={self.C}, D={self.D}")
        if self.E > 1.0:
            raise ValueError(f"Pacejka needs E <= 1 (monotone phi), got E={self.E}")

    def _phi(self, x):
        return x - self.E * (x - np.arctan(x))

    def mu(self, lam):
        """Adhesion coefficient (vectorised, odd)."""
        x = self.B * np.asarray(lam, dtype=float)
        out = self.D * np.sin(self.C * np.arctan(self._phi(x)))
        return float(out) if out.ndim == 0 else out

    def dmu(self, lam):
        """Analytic d mu / d lambda (vectorised, even)."""
        x = self.B * np.asarray(lam, dtype=float)
        phi = self._phi(x)
        dphi = self.B * ((1.0 - self.E) + self.E / (1.0 + x * x))
        out = self.D * self.C * np.cos(self.C * np.arctan(phi)) / (1.0 + phi * phi) * dphi
        return float(out) if out.ndim == 0 else out

    def mu_scalar(self, lam: float) -> float:
        return float(self.mu(lam))

    def dmu_scalar(self, lam: float) -> float:
        return float(self.dmu(lam))

    @cached_property
    def _peak_info(self) -> tuple[tuple[float, float], bool]:
        if self.C > 1.0:
            target = math.tan(math.pi / (2.0 * self.C))
            x1 = self.B  # lambda = 1
            if float(self._phi(x1)) >= target:
                x = brentq(lambda s: float(self._phi(s)) - target, 0.0, x1, xtol=1e-15, rtol=1e-15)
                return (x / self.B, self.D), True
        return (1.0, float(self.mu(1.0))), False


# Burckhardt (1993) table as given by Kiencke & Nielsen, Automotive Control Systems.
BURCKHARDT_TABLE: dict[str, tuple[float, float, float]] = {
    "dry_asphalt": (1.2801, 23.99, 0.52),
    "wet_asphalt": (0.857, 33.822, 0.347),
    "dry_concrete": (1.1973, 25.168, 0.5373),
    "cobblestone_dry": (1.3713, 6.4565, 0.6691),
    "cobblestone_wet": (0.4004, 33.708, 0.1204),
    "snow": (0.1946, 94.129, 0.0646),
    "ice": (0.05, 306.39, 0.0),
}
SURFACES: tuple[str, ...] = tuple(BURCKHARDT_TABLE)


def burckhardt(surface: str) -> Burckhardt:
    """Burckhardt curve for a named road surface (slide 19).

    Coefficients (c1, c2, c3) from Burckhardt (1993), as tabulated in Kiencke & Nielsen,
    *Automotive Control Systems*: dry_asphalt (1.2801, 23.99, 0.52), wet_asphalt
    (0.857, 33.822, 0.347), dry_concrete (1.1973, 25.168, 0.5373), cobblestone_dry
    (1.3713, 6.4565, 0.6691), cobblestone_wet (0.4004, 33.708, 0.1204), snow
    (0.1946, 94.129, 0.0646), ice (0.05, 306.39, 0) -- ice has no interior peak.
    Raises ValueError listing the known surfaces for an unknown name.
    """
    try:
        c1, c2, c3 = BURCKHARDT_TABLE[surface]
    except (KeyError, TypeError):
        raise ValueError(
            f"surface: unknown road surface {surface!r}; known surfaces: {', '.join(SURFACES)}"
        ) from None
    return Burckhardt(c1, c2, c3, name=surface)


def scalable(mu_peak: float, shape: str = "dry_asphalt") -> Burckhardt:
    """Adhesion curve with a prescribed peak value (the lecture's family, slide 22).

    The Burckhardt curve of surface ``shape`` with c1 and c3 multiplied by
    ``k = mu_peak / mu*_shape``: mu scales by k everywhere, lambda* (= ln(c1 c2/c3)/c2) is
    unchanged and the peak value is exactly ``mu_peak``.  For a shape without an interior
    peak (ice) the value at lambda = 1 is set to mu_peak.
    mu_peak must be finite and > 0 (tiny values such as 1e-4 are fine).
    """
    mp = float(mu_peak)
    if not math.isfinite(mp) or mp <= 0.0:
        raise ValueError(f"mu_peak must be a finite number > 0, got {mu_peak!r}")
    base = burckhardt(shape)
    k = mp / base.mu_peak
    return Burckhardt(base.c1 * k, base.c2, base.c3 * k, name=f"{shape} scaled to mu_peak={mp:g}")


def curve_for(name_or_mu_peak: str | float) -> Burckhardt:
    """``burckhardt(name)`` for a surface name, ``scalable(mu_peak)`` for a number."""
    if isinstance(name_or_mu_peak, str):
        return burckhardt(name_or_mu_peak)
    return scalable(name_or_mu_peak)
