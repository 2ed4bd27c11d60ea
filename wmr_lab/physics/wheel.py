"""Single-wheel longitudinal dynamics with slip (lecture slide 18; issue 3, item 1).

Model (slide 18, with the traction law of slide 19)::

    M x_ddot      = F_t - F_drag                 F_t = mu(lambda) N,  N = M g unless set
    J theta_ddot  = tau - tau_brake_eff - F_t r
    lambda        = (theta_dot - v/r) / max(|theta_dot|, |v/r|, eps)   (clipped to [-1, 1])

State ``(x, v, theta, theta_dot)`` [m, m/s, rad, rad/s].  M is the mass the wheel carries
(a quarter vehicle), J the wheel's spin inertia, r its radius.  ``eps`` [rad/s] regularises the
slip ratio at standstill only (see :func:`wmr_lab.physics.slip.slip_ratio_regularised`): it changes
nothing while ``max(|theta_dot|, |v/r|) >= eps``.

Drag: ``F_drag = drag * v |v|`` (quadratic, default 0).  It is *not needed* for anything here:
every result below is for ``drag = 0``, where the speed under a constant torque grows without
bound (a run is finite, so nothing blows up).  It is offered for lessons that want a bounded
top speed.  No rolling resistance (its sign(v) law would add a second discontinuity).

Brake: a torque ``tau_brake >= 0`` that always opposes the wheel's rotation,
``tau_brake_eff = tau_brake sign(theta_dot)``, and holds the wheel at ``theta_dot = 0``
(stiction) whenever the holding torque it must supply, ``|tau - F_t r|``, is at most
tau_brake.  It is dissipative, so a hard brake locks the wheel (lambda -> -1 while the wheel
skids forward) and never spins it backwards.

Steady driving and runaway (derived from these equations, see :func:`steady_state_slip`)::

    d lambda / dt = (1 - lambda) / (J theta_dot) * (tau - T(lambda)),
    T(lambda)     = mu(lambda) N r [1 + k / (1 - lambda)],   k = J / (M r^2)

for forward driving (theta_dot > v/r > 0, drag = 0).  lambda therefore moves monotonically to
a root of ``T(lambda) = tau``, and a root is stable where T rises.  Because the bracket grows
without bound as lambda -> 1, T(lambda) -> infinity there (mu(1) > 0), so for J > 0 a stable
steady slip exists for *every* torque.  Two regimes:

* k small (J << M r^2): T has a local maximum ~ mu* N r just past lambda* (the largest torque
  of the rising branch, :func:`max_steady_torque`).  Above it lambda jumps to the far branch at
  ``1 - lambda ~ k mu(1) / (tau/(N r) - mu(1))``: for k -> 0 that is lambda -> 1, the runaway.
* k large: T is monotone on [0, 1) (k > k_c; k_c = 0.32 dry asphalt, 0.38 wet asphalt,
  0.39 dry concrete, 0.11 dry cobblestone, 0.24 wet cobblestone, 0.39 snow; ice: always,
  it has no peak; scaling mu does not change k_c), so each torque has one
  stable steady slip, and for torques above ~ mu* N r (1 + k/(1 - lambda*)) it lies on the
  *falling* side of mu (lambda > lambda*).  This is a wheel whose spin inertia is comparable to
  or larger than M r^2, i.e. a wheel that is heavy *relative to the load it carries* (the
  lecture's platform wheel, J = 2 kg m^2, M = 50/3 kg, r = 0.1 m, has k = 12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr_lab.physics._scipy import brentq
from wmr_lab.physics._validate import state_vector
from wmr_lab.physics.integrate import linear_implicit_euler_step, rk4_step
from wmr_lab.physics.slip import slip_ratio_regularised_grad

__all__ = [
    "G",
    "WheelParams",
    "wheel_rhs",
    "wheel_jacobian",
    "wheel_step",
    "wheel_slip",
    "wheel_powers",
    "kinetic_energy",
    "steady_torque",
    "steady_state_slip",
    "max_steady_torque",
    "stiff_eigenvalue",
    "stiff_eigenvalue_estimate",
]

G = 9.81  # m/s^2


@dataclass(frozen=True)
class WheelParams:
    """Parameters of the single-wheel model (SI units).

    mass [kg] carried by the wheel (> 0); radius [m] (> 0); inertia [kg m^2] of the wheel
    about its axle (> 0); normal_load [N] (None -> mass * g); eps [rad/s] slip
    regularisation (> 0, default 0.1); drag [N s^2/m^2] quadratic drag coefficient (>= 0,
    default 0); g [m/s^2].
    """

    mass: float
    radius: float
    inertia: float
    normal_load: float | None = None
    eps: float = 0.1
    drag: float = 0.0
    g: float = G

    def __post_init__(self) -> None:
        for nm, lo, strict in (
            ("mass", 0.0, True),
            ("radius", 0.0, True),
            ("inertia", 0.0, True),
            ("eps", 0.0, True),
            ("drag", 0.0, False),
            ("g", 0.0, False),
        ):
            val = float(getattr(self, nm))
            if not math.isfinite(val) or (val <= lo if strict else val < lo):
                rel = ">" if strict else ">="
                raise ValueError(f"{nm} must be finite and {rel} {lo}, got {val!r}")
        if self.normal_load is not None:
            n = float(self.normal_load)
            if not math.isfinite(n) or n < 0.0:
                raise ValueError(f"normal_load must be finite and >= 0 N, got {n!r}")

    @property
    def N(self) -> float:
        """Normal load [N]: normal_load if set, else mass * g."""
        return self.mass * self.g if self.normal_load is None else float(self.normal_load)

    @property
    def k(self) -> float:
        """Inertia ratio k = J / (M r^2) (dimensionless)."""
        return self.inertia / (self.mass * self.radius**2)


def _mu_fns(curve):
    mu = getattr(curve, "mu_scalar", None) or (lambda lam: float(curve.mu(lam)))
    dmu = getattr(curve, "dmu_scalar", None) or (lambda lam: float(curve.dmu(lam)))
    return mu, dmu


def _check_state(state) -> np.ndarray:
    return state_vector(state, 4, "state must be (x, v, theta, theta_dot)")


def wheel_slip(state, params: WheelParams) -> float:
    """Regularised slip ratio of a state (what the dynamics use), slide 17."""
    return slip_ratio_regularised_grad(float(state[3]), float(state[1]), params.radius, params.eps)[
        0
    ]


def _traction(v: float, thd: float, p: WheelParams, mu) -> tuple[float, float]:
    lam = slip_ratio_regularised_grad(thd, v, p.radius, p.eps)[0]
    return lam, mu(lam) * p.N


def _rhs(y: np.ndarray, tau_net: float, p: WheelParams, mu, locked: bool) -> np.ndarray:
    v = y[1]
    thd = y[3]
    _, f = _traction(v, thd, p, mu)
    vdot = (f - p.drag * v * abs(v)) / p.mass
    thdd = 0.0 if locked else (tau_net - f * p.radius) / p.inertia
    return np.array([v, vdot, thd, thdd])


def _jac(y: np.ndarray, p: WheelParams, mu, dmu, locked: bool) -> np.ndarray:
    v = y[1]
    thd = y[3]
    lam, dl_dthd, dl_dv = slip_ratio_regularised_grad(thd, v, p.radius, p.eps)
    dm = dmu(lam) * p.N
    f_v = dm * dl_dv
    f_thd = dm * dl_dthd
    jm = np.zeros((4, 4))
    jm[0, 1] = 1.0
    jm[1, 1] = (f_v - 2.0 * p.drag * abs(v)) / p.mass
    jm[1, 3] = f_thd / p.mass
    jm[2, 3] = 1.0
    if not locked:
        jm[3, 1] = -f_v * p.radius / p.inertia
        jm[3, 3] = -f_thd * p.radius / p.inertia
    return jm


def _brake_mode(y: np.ndarray, tau: float, tau_brake: float, p: WheelParams, mu):
    """(net torque on the wheel without traction, locked?) for the brake law."""
    thd = y[3]
    if tau_brake <= 0.0:
        return tau, False
    if thd != 0.0:
        return tau - math.copysign(tau_brake, thd), False
    _, f = _traction(y[1], 0.0, p, mu)
    hold = tau - f * p.radius  # torque the brake must cancel to keep theta_dot = 0
    if abs(hold) <= tau_brake:
        return tau, True
    return tau - math.copysign(tau_brake, hold), False


def wheel_rhs(state, tau: float, params: WheelParams, curve, tau_brake: float = 0.0) -> np.ndarray:
    """Time derivative of ``(x, v, theta, theta_dot)`` (slide 18).

    ``x' = v``, ``v' = (mu(lambda) N - drag v|v|) / M``, ``theta' = theta_dot``,
    ``theta_dot' = (tau - tau_brake sign(theta_dot) - mu(lambda) N r) / J``; at
    ``theta_dot = 0`` exactly, theta_dot' = 0 if the brake can hold the wheel
    (``|tau - F r| <= tau_brake``), otherwise the brake opposes the break-away direction.
    """
    y = _check_state(state)
    if tau_brake < 0.0 or not math.isfinite(tau_brake):
        raise ValueError(f"tau_brake must be finite and >= 0, got {tau_brake!r}")
    mu, _ = _mu_fns(curve)
    tau_net, locked = _brake_mode(y, float(tau), float(tau_brake), params, mu)
    return _rhs(y, tau_net, params, mu, locked)


def wheel_jacobian(
    state, tau: float, params: WheelParams, curve, tau_brake: float = 0.0
) -> np.ndarray:
    """Analytic Jacobian d(wheel_rhs)/d(state), 4 x 4.

    With F = mu(lambda) N: ``dF/dv = N mu'(lambda) dlambda/dv``,
    ``dF/dtheta_dot = N mu'(lambda) dlambda/dtheta_dot`` (see
    :func:`wmr_lab.physics.slip.slip_ratio_regularised_grad`); rows: ``[0, 1, 0, 0]``,
    ``[0, (F_v - 2 drag |v|)/M, 0, F_thd/M]``, ``[0, 0, 0, 1]``,
    ``[0, -F_v r/J, 0, -F_thd r/J]`` (last row zero while the brake holds the wheel).
    The brake torque is piecewise constant and adds nothing.  tau does not enter (it only
    decides the brake mode).
    """
    y = _check_state(state)
    mu, dmu = _mu_fns(curve)
    _, locked = _brake_mode(y, float(tau), float(tau_brake), params, mu)
    return _jac(y, params, mu, dmu, locked)


def wheel_step(
    state,
    tau: float,
    tau_brake: float,
    params: WheelParams,
    curve,
    dt: float,
    method: str = "rosenbrock",
) -> np.ndarray:
    """One fixed step of the wheel with drive torque tau and brake torque tau_brake >= 0.

    method "rosenbrock" (linearly implicit Euler with the analytic Jacobian; the live-stepping
    choice, accurate at dt = 1/60 s) or "rk4" (needs dt below ~2.8/|stiff_eigenvalue|).
    The brake mode is decided at the start of the step and its torque held constant over it:
    spinning -> ``-tau_brake sign(theta_dot)``; at rest -> held (theta_dot' = 0) if
    ``|tau - F r| <= tau_brake``, else it opposes the break-away.  If theta_dot would change
    sign during a braked step it is set to 0 (the brake stops the wheel; it cannot reverse it),
    and if the body's v would change sign while the wheel is held, v is set to 0 (the skid
    stops the body; it cannot reverse it).
    Returns a new state array; the input is not modified.
    """
    y = _check_state(state)
    tau = float(tau)
    tau_brake = float(tau_brake)
    if not math.isfinite(tau):
        raise ValueError(f"tau must be finite, got {tau!r}")
    if tau_brake < 0.0 or not math.isfinite(tau_brake):
        raise ValueError(f"tau_brake must be finite and >= 0, got {tau_brake!r}")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    mu, dmu = _mu_fns(curve)
    tau_net, locked = _brake_mode(y, tau, tau_brake, params, mu)

    def f(s):
        return _rhs(s, tau_net, params, mu, locked)

    if method == "rosenbrock":
        y1 = linear_implicit_euler_step(f, lambda s: _jac(s, params, mu, dmu, locked), y, dt)
    elif method == "rk4":
        y1 = rk4_step(f, y, dt)
    else:
        raise ValueError(f"method must be 'rosenbrock' or 'rk4', got {method!r}")
    if locked and y1[1] * y[1] < 0.0:
        # a held wheel skids the body to a stop; sliding friction cannot reverse the motion
        # (without this the fixed step jumps across the narrow |v/r| < eps zone and chatters)
        y1[1] = 0.0
    if tau_brake > 0.0 and not locked:
        # direction the wheel turned (or broke away) at the start of the step
        s0 = y[3] if y[3] != 0.0 else (tau - tau_net)
        if y1[3] * s0 < 0.0:
            y1[3] = 0.0
    return y1


def kinetic_energy(state, params: WheelParams) -> float:
    """``1/2 M v^2 + 1/2 J theta_dot^2`` [J]."""
    return 0.5 * params.mass * state[1] ** 2 + 0.5 * params.inertia * state[3] ** 2


def wheel_powers(state, tau: float, tau_brake: float, params: WheelParams, curve) -> dict:
    """Power flows [W] at a state: ``input = tau theta_dot``,
    ``slip = F (r theta_dot - v) >= 0`` (sign F = sign lambda = sign(r theta_dot - v)),
    ``brake = tau_brake |theta_dot| >= 0``, ``drag = drag |v|^3 >= 0``.
    Energy balance: input = d(KE)/dt + slip + brake + drag."""
    mu, _ = _mu_fns(curve)
    v, thd = float(state[1]), float(state[3])
    _, f = _traction(v, thd, params, mu)
    return {
        "input": tau * thd,
        "slip": f * (params.radius * thd - v),
        "brake": tau_brake * abs(thd),
        "drag": params.drag * abs(v) ** 3,
    }


def steady_torque(lam, params: WheelParams, curve):
    """Torque that holds a constant forward-driving slip lambda in [0, 1) (drag = 0):
    ``T(lambda) = mu(lambda) N r [1 + J / ((1 - lambda) M r^2)]`` (vectorised)."""
    lam = np.asarray(lam, dtype=float)
    out = np.asarray(curve.mu(lam)) * params.N * params.radius * (1.0 + params.k / (1.0 - lam))
    return float(out) if out.ndim == 0 else out


def _dsteady_torque(lam, params: WheelParams, curve):
    lam = np.asarray(lam, dtype=float)
    k = params.k
    return (
        params.N
        * params.radius
        * (
            np.asarray(curve.dmu(lam)) * (1.0 + k / (1.0 - lam))
            + np.asarray(curve.mu(lam)) * k / (1.0 - lam) ** 2
        )
    )


_GRID = np.concatenate([np.linspace(0.0, 0.999, 4000), 1.0 - np.logspace(-3, -12, 200)])


def _primary_peak(params: WheelParams, curve) -> tuple[float, float] | None:
    """First local maximum (lam_T, T(lam_T)) of T on [0, 1), or None if T is monotone."""
    d = _dsteady_torque(_GRID, params, curve)
    neg = np.nonzero(d <= 0.0)[0]
    if neg.size == 0:
        return None
    i = int(neg[0])
    if i == 0:
        return 0.0, 0.0
    lt = brentq(
        lambda s: float(_dsteady_torque(s, params, curve)), _GRID[i - 1], _GRID[i], xtol=1e-14
    )
    return lt, float(steady_torque(lt, params, curve))


def max_steady_torque(params: WheelParams, curve) -> float:
    """Largest torque that the rising branch of steady slip can carry [N m].

    The first local maximum of ``T(lambda) = mu(lambda) N r [1 + k/(1 - lambda)]`` (it lies
    just past the curve's lambda*, since the bracket rises); ~ mu* N r when J << M r^2.
    Above it a wheel starting from rolling leaves the rising branch: lambda jumps to the far
    stable root near 1 (the runaway).  Returns ``inf`` when T is monotone on [0, 1) (large
    k = J/(M r^2)): then every torque has one stable steady slip, beyond lambda* for large
    torques.
    """
    pk = _primary_peak(params, curve)
    return math.inf if pk is None else pk[1]


def steady_state_slip(tau: float, params: WheelParams, curve) -> tuple[float, bool]:
    """Steady slip that a wheel driven from rolling by a constant torque tau settles at.

    Derivation (slide 18, drag = 0, forward driving theta_dot > v/r > 0 so the slip
    denominator is theta_dot): ``lambda = 1 - v/(r theta_dot)``.  If lambda is constant then
    ``theta_dot = v / (r (1 - lambda))`` and ``theta_ddot = v_dot / (r (1 - lambda))`` with
    ``v_dot = mu(lambda) N / M``.  Substituting into ``tau = J theta_ddot + mu N r`` gives
    ``tau = mu(lambda) N r [1 + J / ((1 - lambda) M r^2)] = T(lambda)``.  Away from a steady
    state, differentiating lambda gives ``lambda' = (1 - lambda)/(J theta_dot) (tau -
    T(lambda))``: a one-dimensional flow, so from rolling (lambda = 0) lambda rises
    monotonically to the *smallest* root of T(lambda) = tau, which is stable (T' > 0 there).

    Returns ``(lam, exists)``: the smallest root in [0, 1) and True, or ``(1.0, False)`` if
    T never reaches tau below lambda = 1 (only possible for mu(1) = 0-like curves, since
    T -> infinity as lambda -> 1 when mu(1) > 0 and J > 0).  When tau exceeds
    :func:`max_steady_torque` the root returned is the far one (lambda well past lambda*,
    -> 1 as J/(M r^2) -> 0).  Reverse driving mirrors: ``lam(-tau) = -lam(tau)``.
    Braking by a motor torque against the motion is a different branch and is not covered.
    """
    tau = float(tau)
    if not math.isfinite(tau):
        raise ValueError(f"tau must be finite, got {tau!r}")
    if tau < 0.0:
        lam, ok = steady_state_slip(-tau, params, curve)
        return -lam, ok
    if tau == 0.0:
        return 0.0, True
    t = steady_torque(_GRID, params, curve) - tau
    idx = np.nonzero(t >= 0.0)[0]
    if idx.size == 0:
        return 1.0, False
    i = int(idx[0])
    if i == 0:
        return 0.0, True
    lam = brentq(
        lambda s: float(steady_torque(s, params, curve)) - tau,
        _GRID[i - 1],
        _GRID[i],
        xtol=1e-15,
        rtol=1e-14,
    )
    return lam, True


def stiff_eigenvalue(state, params: WheelParams, curve, tau: float = 0.0) -> float:
    """Most negative real part of the eigenvalues of the wheel Jacobian [1/s].

    Near lambda = 0 (one slip regime, D = max(|theta_dot|, |v/r|, eps)) the (v, theta_dot)
    block is ``(mu'(lambda)/D) [[-N/(M r), N/M], [N/J, -N r/J]]`` (det 0), so its eigenvalues
    are 0 and ``-(N r^2/J + N/M) mu'(lambda) / (r D)``: :func:`stiff_eigenvalue_estimate`.
    Explicit RK4 is stable only for ``dt |lambda| < ~2.785``.
    """
    jm = wheel_jacobian(state, tau, params, curve)
    return float(np.min(np.linalg.eigvals(jm).real))


def stiff_eigenvalue_estimate(state, params: WheelParams, curve) -> float:
    """Closed form ``-(N r^2/J + N/M) mu'(lambda) / (r max(|theta_dot|, |v/r|, eps))``
    (exact at lambda = 0)."""
    y = _check_state(state)
    r = params.radius
    d = max(abs(y[3]), abs(y[1] / r), params.eps)
    _, dmu = _mu_fns(curve)
    lam = wheel_slip(y, params)
    n = params.N
    return -(n * r * r / params.inertia + n / params.mass) * dmu(lam) / (r * d)
