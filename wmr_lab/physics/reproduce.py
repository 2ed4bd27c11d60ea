"""Rerun the published simulations of slides 22-24 (Balakrishna & Ghosal 1995).

``wmr-lab reproduce [--json PATH]`` runs, every time (nothing cached), the Cartesian PID on
the straight line and the model-based controller on the 2 m circle for mu_peak = 0.8, 0.2
and 0.08 on the slip model of :mod:`wmr_lab.physics.platform`, prints the maximum x, y and radial
errors beside the paper's (about 0.5 m and 0.2 m for the PID line, about 1.7 m radial for the
circle), and writes every case with the assumptions used as JSON.

The straight line is the lecture's: "X_d to go up in a ramp like this and stay at the same
place" (slide 22), so x_d ramps to :data:`LINE_LENGTH` = 4 m at 0.1 m/s and then holds, and
the run lasts 60 s, past the error's largest peak about ten seconds after the stop.  It is
the same run as the live lesson's **Paper: PID, ramp 0.1 m/s** case (lessons/slip_control.py;
a test checks that both give the same maximum x error).  The under-damped PID (zeta = 0.053)
lags 0.44 m behind during the ramp; the stop starts a second transient that adds to the
first one's ringing: max x error 0.65 m.  An unbounded ramp would never stop and would
give only the first peak, 0.44 m.  The lecture gives neither the ramp's length
nor its speed: other lengths at 0.1 m/s give between 0.44 and 0.86 m.

The paper leaves open the ramp speed, the circle speed, the start state and the curve shape;
:data:`ASSUMPTIONS` states the choices made here.  Besides the paper's six cases it runs the
cross cases (model-based on the line, PID on the circle: the same-trajectory comparison),
the circle from rest (the start-state assumption), two symmetry-breaking variants of the
line, and a check of the traction limit (the circle just below and just above the speed
``sqrt(a_max R)``).

Integration: the closed loop (plant + continuously evaluated controller + PID integral) is
solved with LSODA (``wmr_lab.physics.integrate.integrate_reference``) at rtol 1e-6, atol 1e-8, with
the analytic plant Jacobian; output every 0.02 s.  The live lesson's step
(``wmr_lab.physics.control.closed_loop_step``) agrees with it to about 1 % at 1/60 s, and the
fixed-step linearly implicit Euler with a sampled controller converges to it as dt -> 0
(tests).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from wmr_lab.physics.control import (
    Circle,
    ModelBasedController,
    PIDController,
    Ramp,
    pid_damping,
    simulate,
)
from wmr_lab.physics.platform import PlatformParams, traction_limit
from wmr_lab.physics.slip import scalable

__all__ = [
    "ASSUMPTIONS",
    "MU_PEAKS",
    "PAPER",
    "paper_line_ramp",
    "paper_line",
    "run",
    "format_table",
    "format_markdown",
    "main",
]

MU_PEAKS: tuple[float, ...] = (0.8, 0.2, 0.08)

PAPER = {
    "pid_line": {"x": 0.5, "y": 0.2, "source": "slide 23: max x error ~0.5 m, max y error ~0.2 m"},
    "model_based_circle": {
        "radial": 1.7,
        "source": "slide 23: max radial error ~1.7 m (worst case, mu_peak falling to 0.08); "
        "slide 22 figure: close to the circle at 0.8, deviating at 0.2 and 0.08",
    },
}

ASSUMPTIONS = {
    "robot": "slide 22: L = 0.5 m (x3), r = 0.1 m, M_p = 50 kg, I_p = 5 kg m^2, I_i = 2 kg m^2",
    "gains": "slide 22: Kp = 15, Kv = 2 sqrt(15), Ki = 0.1 on every axis (PID); the "
    "model-based controller uses Kp, Kv",
    "normal_load": "M_p g / 3 per wheel, g = 9.81 m/s^2 (centre of mass at the centre, "
    "wheel weight not counted)",
    "curve_shape": "Burckhardt dry-asphalt shape (c1 = 1.2801, c2 = 23.99, c3 = 0.52) scaled "
    "so its peak is mu_peak (wmr_lab.physics.slip.scalable); lambda* = 0.170 for every mu_peak",
    "slip_eps": "slip-ratio regularisation eps = 0.1 rad/s (matters only near standstill)",
    "drag": "none",
    "line": "x_d ramps along +X (the mirror axis of the wheel layout) at v = 0.1 m/s to 4 m "
    "and then holds (the lecture: 'a ramp ... and stay at the same place'), y_d = 0, "
    "psi_d = 0, from rest at the origin, 60 s (error peaks at about 7.3 s during the ramp "
    "and 49.6 s, after the stop at 40 s)",
    "circle": "radius 2 m, centre (0, 2), start at the origin moving along +X, counter-"
    "clockwise, speed 1.0 m/s (one lap = 4 pi s = 12.6 s, the run length), heading held "
    "at psi_d = 0 (the platform translates)",
    "start": "line: at rest on the reference; circle: on the reference with its velocity, "
    "wheels rolling (consistent start); the circle from rest is run as a variant",
    "model_based_model": "the controller's model is the ideal-rolling model with the same "
    "parameters as the plant (M* = M + R^T I R = diag(350, 350, 155))",
    "integration": "LSODA on the continuous closed loop, rtol 1e-6, atol 1e-8, analytic "
    "plant Jacobian, output every 0.02 s",
    "lost": "a run counts as 'lost' when some wheel's slip reaches |lambda| = 1",
}

LINE_SPEED = 0.1
LINE_LENGTH = 4.0
LINE_T_END = 60.0
CIRCLE_RADIUS = 2.0
CIRCLE_SPEED = 1.0
CIRCLE_T_END = 2.0 * math.pi * CIRCLE_RADIUS / CIRCLE_SPEED
DT_OUT = 0.02
RTOL, ATOL = 1e-6, 1e-8


def paper_line_ramp(direction: float = 0.0) -> Ramp:
    """The lecture's straight line: x_d ramps at LINE_SPEED to LINE_LENGTH, then holds."""
    return Ramp(speed=LINE_SPEED, direction=direction, duration=LINE_LENGTH / LINE_SPEED)


def paper_line(mu: float = 0.8) -> dict:
    """The PID on the lecture's straight line (slide 22), one case of :func:`run`."""
    p = PlatformParams()
    return _run_case(
        f"pid_line_mu{mu}", "paper", PIDController(p), paper_line_ramp(), mu, LINE_T_END, "rest"
    )


def _run_case(name, kind, controller, trajectory, mu, t_end, start, params=None, extra=None):
    t0 = time.perf_counter()
    res = simulate(
        controller,
        trajectory,
        "slip",
        mu,
        t_end=t_end,
        dt=DT_OUT,
        params=params,
        method="LSODA",
        start=start,
        rtol=RTOL,
        atol=ATOL,
    )
    wall = time.perf_counter() - t0
    m = res.max_errors()
    lam = np.abs(res.lambdas).max(axis=1)
    lost = bool(np.any(lam >= 1.0 - 1e-12))
    big = np.nonzero(np.abs(res.radial) > 0.1)[0] if isinstance(trajectory, Circle) else []
    out = {
        "name": name,
        "kind": kind,
        "controller": controller.name,
        "trajectory": type(trajectory).__name__,
        "mu_peak": mu,
        "start": start,
        "t_end": t_end,
        "max_error_x": m["x"],
        "max_error_y": m["y"],
        "max_error_psi": m["psi"],
        "max_error_radial": m["radial"],
        "final_error_radial": float(res.radial[-1]),
        "max_abs_slip": float(lam.max()),
        "lost": lost,
        "t_radial_over_0.1m": float(res.t[big[0]]) if len(big) else None,
        "wall_time_s": wall,
    }
    if isinstance(trajectory, Ramp) and trajectory.duration is not None:
        ex = np.abs(res.errors[:, 0])
        out["max_error_x_during_ramp"] = float(ex[res.t <= trajectory.duration].max())
        out["t_max_error_x"] = float(res.t[np.argmax(ex)])
        out["ramp_stop_s"] = trajectory.duration
    if extra:
        out.update(extra)
    return out


def run(progress: Callable[[float, str], None] | None = None) -> dict:
    """Run every case (no caching) and return the JSON-ready results.

    ``progress(fraction, case_name)`` is called after each case (the live lab shows it)."""
    t_all = time.perf_counter()
    total = 7 * len(MU_PEAKS) + 2  # 5 cases and 2 traction checks per μ, 2 symmetry cases
    done: list[str] = []

    def _case(name: str, *args: Any, **kwargs: Any) -> dict:
        out = _run_case(name, *args, **kwargs)
        done.append(name)
        if progress is not None:
            progress(len(done) / total, name)
        return out

    p = PlatformParams()
    pid = PIDController(p)
    mb = ModelBasedController(p)
    line = paper_line_ramp()
    circle = Circle(radius=CIRCLE_RADIUS, speed=CIRCLE_SPEED)
    cases = []
    for mu in MU_PEAKS:
        cases.append(_case(f"pid_line_mu{mu}", "paper", pid, line, mu, LINE_T_END, "rest"))
    for mu in MU_PEAKS:
        cases.append(
            _case(f"model_based_circle_mu{mu}", "paper", mb, circle, mu, CIRCLE_T_END, "consistent")
        )
    for mu in MU_PEAKS:
        cases.append(_case(f"model_based_line_mu{mu}", "cross", mb, line, mu, LINE_T_END, "rest"))
    for mu in MU_PEAKS:
        cases.append(
            _case(f"pid_circle_mu{mu}", "cross", pid, circle, mu, CIRCLE_T_END, "consistent")
        )
    for mu in MU_PEAKS:
        cases.append(
            _case(
                f"model_based_circle_rest_mu{mu}",
                "start_rest",
                mb,
                circle,
                mu,
                CIRCLE_T_END,
                "rest",
            )
        )
    # symmetry breakers for the line's y error
    p_asym = PlatformParams(I_w=(2.0, 2.2, 2.0))
    cases.append(
        _case(
            "pid_line_Iw2_plus10pct_mu0.8",
            "symmetry",
            PIDController(p_asym),
            line,
            0.8,
            LINE_T_END,
            "rest",
            params=p_asym,
            extra={"variant": "wheel 2 inertia 2.2 kg m^2 (controller and plant)"},
        )
    )
    line_y = paper_line_ramp(direction=math.pi / 2)
    cases.append(
        _case(
            "pid_line_along_Y_mu0.08",
            "symmetry",
            pid,
            line_y,
            0.08,
            LINE_T_END,
            "rest",
            extra={
                "variant": "ramp along +Y (not a mirror axis of the layout); the "
                "cross-track error is max_error_x"
            },
        )
    )
    # traction limit
    traction = {}
    for mu in MU_PEAKS:
        lim = traction_limit(p, mu)
        vmax = math.sqrt(lim["a_max"] * CIRCLE_RADIUS)
        checks = {}
        for f in (0.95, 1.05):
            v = f * vmax
            c = Circle(radius=CIRCLE_RADIUS, speed=v)
            rec = _case(
                f"model_based_circle_{f:.2f}vmax_mu{mu}",
                "traction_check",
                mb,
                c,
                mu,
                2.0 * math.pi * CIRCLE_RADIUS / v,
                "consistent",
                extra={"speed": v},
            )
            cases.append(rec)
            checks[f"{f:.2f}_vmax"] = {
                "speed": v,
                "lost": rec["lost"],
                "max_error_radial": rec["max_error_radial"],
            }
        traction[str(mu)] = {
            **lim,
            "a_max_over_mu_g": lim["a_max"] / (mu * p.g),
            "v_max_circle": vmax,
            "circle_demand_v2_over_R": CIRCLE_SPEED**2 / CIRCLE_RADIUS,
            "predicted": "tracked" if CIRCLE_SPEED**2 / CIRCLE_RADIUS < lim["a_max"] else "lost",
            "checks": checks,
        }
    damping = pid_damping(p)
    for ax in ("x", "y", "psi"):
        damping[ax]["poles"] = [[z.real, z.imag] for z in damping[ax]["poles"]]
    by = {c["name"]: c for c in cases}
    curve = scalable(0.8)
    notes = _notes(by, traction)
    return {
        "source": "Balakrishna & Ghosal 1995, lecture slides 22-24",
        "paper": PAPER,
        "assumptions": ASSUMPTIONS,
        "parameters": {
            "L": list(p.L),
            "r": p.r,
            "M_p": p.M_p,
            "I_p": p.I_p,
            "I_w": p.I_w,
            "normal_load_N": p.loads[0],
            "eps": p.eps,
            "g": p.g,
            "M_star_diag": [float(p.M_star[k, k]) for k in range(3)],
            "line_speed": LINE_SPEED,
            "circle_speed": CIRCLE_SPEED,
            "circle_radius": CIRCLE_RADIUS,
            "lambda_star": curve.peak()[0],
        },
        "damping": damping,
        "traction_limit": traction,
        "cases": cases,
        "notes": notes,
        "total_wall_time_s": time.perf_counter() - t_all,
    }


def _notes(by: dict, traction: dict) -> list[str]:
    line = [by[f"pid_line_mu{mu}"] for mu in MU_PEAKS]
    circ = [by[f"model_based_circle_mu{mu}"] for mu in MU_PEAKS]
    n = [
        f"PID line (x_d ramps to {LINE_LENGTH:g} m at {LINE_SPEED:g} m/s, stops at "
        f"{line[0]['ramp_stop_s']:g} s and holds, as the lecture's ramp that 'stays at the same "
        f"place'): max x error {line[0]['max_error_x_during_ramp']:.3f} m during the ramp and "
        f"{line[0]['max_error_x']:.3f} m at t = {line[0]['t_max_error_x']:.1f} s, after the "
        "stop (the lecture: about half a meter).  The stop's transient adds to the start's "
        "ringing (zeta = 0.053, period 30 s), so the maximum depends on the ramp's length, "
        "which the lecture does not give; nearly independent of mu_peak (the forces stay far "
        "below traction).",
        f"PID line: max y error {max(c['max_error_y'] for c in line):.1e} m, not the paper's "
        "0.2 m: the layout is mirror-symmetric about x, so a ramp along x keeps y = psi = 0. "
        "Breaking the symmetry barely helps: +10% inertia on wheel 2 gives "
        f"{by['pid_line_Iw2_plus10pct_mu0.8']['max_error_y']:.3f} m; a ramp along Y gives a "
        f"cross-track error {by['pid_line_along_Y_mu0.08']['max_error_x']:.1e} m.  A ramp "
        "22 deg off the x axis would split the along-track error in the lecture's ratio "
        f"0.5 : 0.2 ({line[0]['max_error_x'] * math.cos(math.atan(0.4)):.2f} m x, "
        f"{line[0]['max_error_x'] * math.sin(math.atan(0.4)):.2f} m y; a guess, not the "
        "lecture's description of y_d constant).",
        "Model-based circle at 1 m/s: "
        + ", ".join(
            f"mu {c['mu_peak']}: {c['max_error_radial']:.4f} m ({'lost' if c['lost'] else 'tracked'})"
            for c in circ
        )
        + ".  The outcome is bimodal, set by the traction limit v^2/R <= a_max = 0.5 mu_peak g "
        "(v_max = "
        + ", ".join(f"{traction[str(mu)]['v_max_circle']:.2f}" for mu in MU_PEAKS)
        + " m/s): tracked to millimetres below it, lost (wheels spin, |lambda| -> 1, the "
        "radial error keeps growing) above it.  The paper's ~1.7 m is a lost run's error at "
        "some time; here the radial error passes 0.1 m at "
        f"t = {circ[2]['t_radial_over_0.1m']} s and reaches {circ[2]['max_error_radial']:.2f} m "
        "within the lap.  Below the limit the error still grows as mu_peak falls ("
        f"{1000 * circ[0]['max_error_radial']:.2f} mm at 0.8, "
        f"{1000 * circ[1]['max_error_radial']:.2f} mm at 0.2: the wheels slip more to push), "
        "but by fractions of a millimetre, not the visible deviation of the paper's figure at "
        "0.2.",
        "Same-trajectory comparison (max position error, x and radial): "
        + "; ".join(
            f"{traj} mu {mu}: model-based {'beats' if better else 'does NOT beat'} PID"
            for traj, mu, better in _comparisons(by)
        )
        + ".  Where it loses, the model-based controller demands more than the traction "
        "limit and the wheels spin, while the PID (zeta = 0.053 per axis on m_eff = 350 kg) is "
        "too sluggish to demand much acceleration, although it never follows the circle.",
        "Circle from rest: "
        + ", ".join(
            f"mu {mu}: {'lost' if c['lost'] else 'tracked'} (max |lambda| "
            f"{c['max_abs_slip']:.2f}, a_max {traction[str(mu)]['a_max']:.2f} m/s^2)"
            for mu in MU_PEAKS
            for c in [by[f"model_based_circle_rest_mu{mu}"]]
        )
        + ".  The start asks Kv v = 7.7 m/s^2 at once, more than every a_max; at mu 0.8 the "
        "wheels pass the peak slip (lambda* = 0.17) only for a moment and grip again, because "
        "the demand decays within about 1/sqrt(Kp) s and the heavy wheels take most of the "
        "torque; on the slippery surfaces the same start spins them for good, although at "
        "0.2 the circle's own v^2/R = 0.5 m/s^2 is within a_max.",
    ]
    return n


def _comparisons(by: dict) -> list[tuple[str, float, bool]]:
    """(trajectory, mu_peak, model-based has smaller max x AND radial error than PID)."""
    out = []
    for traj in ("line", "circle"):
        for mu in MU_PEAKS:
            mb, pid = by[f"model_based_{traj}_mu{mu}"], by[f"pid_{traj}_mu{mu}"]
            better = all(mb[k] < pid[k] for k in ("max_error_x", "max_error_radial"))
            out.append((traj, mu, better))
    return out


def format_table(results: dict) -> str:
    """A plain-text table of the paper's cases and the cross cases."""
    by = {c["name"]: c for c in results["cases"]}
    rows = [
        f"{'case':<34}{'mu_peak':>8}{'max|ex|':>10}{'max|ey|':>10}{'max|radial|':>13}"
        f"{'max|lam|':>10}  paper",
        "-" * 100,
    ]

    def row(c, paper):
        rows.append(
            f"{c['name']:<34}{c['mu_peak']:>8g}{c['max_error_x']:>10.4f}{c['max_error_y']:>10.2g}"
            f"{c['max_error_radial']:>13.4f}{c['max_abs_slip']:>10.3f}  {paper}"
        )

    for mu in MU_PEAKS:
        row(by[f"pid_line_mu{mu}"], "x ~0.5, y ~0.2")
    for mu in MU_PEAKS:
        row(by[f"model_based_circle_mu{mu}"], "radial ~1.7 (at 0.08)" if mu == 0.08 else "close")
    rows.append("same-trajectory cross cases and variants:")
    for kind in ("cross", "start_rest", "symmetry"):
        for c in results["cases"]:
            if c["kind"] == kind:
                row(c, "")
    rows.append("traction limit (worst direction, zero yaw moment):")
    for mu, t in results["traction_limit"].items():
        chk = t["checks"]
        rows.append(
            f"  mu_peak {mu:>5}: a_max = {t['a_max']:.3f} m/s^2 = {t['a_max_over_mu_g']:.3f} "
            f"mu g, v_max(R=2) = {t['v_max_circle']:.3f} m/s; at 0.95 v_max "
            f"{'lost' if chk['0.95_vmax']['lost'] else 'tracked'}, at 1.05 v_max "
            f"{'lost' if chk['1.05_vmax']['lost'] else 'tracked'}"
        )
    d = results["damping"]
    rows.append(
        f"PID damping on this robot: zeta = {d['x']['zeta']:.4f} (x, y; m_eff = "
        f"{d['x']['m_eff']:.0f} kg), {d['psi']['zeta']:.4f} (psi; m_eff = {d['psi']['m_eff']:.0f}"
        f" kg m^2); model-based: {d['model_based_zeta']:.3f}"
    )
    rows.append("notes:")
    rows.extend(f"  - {s}" for s in results["notes"])
    rows.append(f"total wall time {results['total_wall_time_s']:.2f} s")
    return "\n".join(rows)


def format_markdown(results: dict) -> str:
    """Markdown of :func:`run` results (the live lab's **Paper figures** task): the paper's
    cases beside the lecture's numbers, the traction limits and the modelling assumptions."""
    by = {c["name"]: c for c in results["cases"]}
    mus = MU_PEAKS
    lines = [
        "**Paper figures, rerun now** (Balakrishna & Ghosal 1995, slides 22–23; "
        f"{results.get('total_wall_time_s', 0.0):.1f} s on this machine, nothing cached). "
        f"PID line: slide 22's straight line, x_d ramps to {LINE_LENGTH:g} m at "
        f"{LINE_SPEED:g} m/s and then holds (the lecture's ramp that \"stays at the "
        "same place\"; the lab's **Paper: PID, line** case); MB circle: the model-based "
        "controller on the 2 m circle.",
        "",
        "Maximum absolute errors in m over each run, and the largest |λ| of any wheel "
        "(λ* = 0.17; 1 = spinning):",
        "",
        "| case | μ | e_x | e_y | radial | λ | lecture |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]

    def row(name: str, label: str, paper: str) -> None:
        c = by[name]
        lines.append(
            f"| {label} | {c['mu_peak']:g} | {c['max_error_x']:.3g} | {c['max_error_y']:.1g} | "
            f"{c['max_error_radial']:.3g} | {c['max_abs_slip']:.2f} | {paper} |"
        )

    for mu in mus:
        row(f"pid_line_mu{mu}", "PID line", "x ≈ 0.5, y ≈ 0.2")
    for mu in mus:
        c = by[f"model_based_circle_mu{mu}"]
        paper = "radial ≈ 1.7" if mu == min(mus) else "close"
        row(f"model_based_circle_mu{mu}", "MB circle (lost)" if c["lost"] else "MB circle", paper)
    lines += ["", "**Traction limit** a_max = 0.5 μ_peak g, v_max = √(a_max · 2 m):", ""]
    for mu, tl in results["traction_limit"].items():
        chk = tl["checks"]
        lines.append(
            f"- μ_peak {mu}: a_max = {tl['a_max']:.3f} m/s², v_max = {tl['v_max_circle']:.3f} "
            f"m/s; at 0.95 v_max {'lost' if chk['0.95_vmax']['lost'] else 'held'}, at 1.05 "
            f"v_max {'lost' if chk['1.05_vmax']['lost'] else 'held'}"
        )
    lines += ["", "**Assumptions** (what the paper leaves open):", ""]
    lines += [f"- {k.replace('_', ' ')}: {text}" for k, text in results["assumptions"].items()]
    lines += ["", "**Notes:**", ""]
    lines += [f"- {n}" for n in results.get("notes", [])]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``wmr-lab reproduce [--json PATH]``: run, print the table, optionally write JSON."""
    ap = argparse.ArgumentParser(
        prog="wmr-lab reproduce",
        description="Rerun the slip simulations of Balakrishna & Ghosal 1995 (slides 22-24).",
    )
    ap.add_argument("--json", metavar="PATH", help="write every case and the assumptions here")
    args = ap.parse_args(argv)
    results = run()
    print(format_table(results))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=2)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
