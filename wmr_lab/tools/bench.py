"""The performance benchmark: ``python -m wmr_lab.tools.bench [--quick] [--json PATH]``.

Measures (issue 8), each figure a median with percentiles over repeated runs:

1. ``physics``: steps/s of a 20 s run at dt = 0.01 s of every model (bicycle, Ackermann car,
   omni platform kinematics, single-wheel slip dynamics, three-omni-wheel platform slip
   dynamics), the platform's live step (dt = 1/60 s) against a tight-tolerance reference, and
   the real-time factor of every registered lesson run headless through ``LessonRun.advance``.
2. ``batches``: robot-steps/s over 1, 100 and 10 000 parameter sets; the platform slip step
   (``platform_step_batch``, dt = 1/60 s) over 1, 100, 1000 and 10 000 robots, ms per frame.
3. ``peer``: the bicycle in this project and in the Robotics Toolbox for Python
   (``roboticstoolbox.mobile.Bicycle``), interleaved in one process, same model, step, horizon
   and integrator; the ratio counts only if the final states agree.  Skipped with a message when
   the toolbox is not installed (``pip install roboticstoolbox-python``).
4. ``interaction``: the real lab (``serve.py``) in a subprocess with 1, 10 and 30 synthetic
   websocket clients that speak viser's protocol: parameter change -> scene sent latency,
   frames streamed per client, server CPU.
5. ``startup``: ``python serve.py`` -> index answers and the first lesson's viewer answers.

Nothing here is a unit test: timings are printed and written as JSON, never asserted.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib
import io
import json
import math
import os
import platform as _platform
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from wmr_lab.physics import kinematics as kin
from wmr_lab.physics import omni
from wmr_lab.physics import platform as plat
from wmr_lab.physics import wheel as whl
from wmr_lab.physics.slip import burckhardt
from wmr_lab.tools.client import SyntheticClient, wait_until
from wmr_lab.tools.ports import port_bindable
from wmr_lab.tools.served import serve_lab, source_for

T = TypeVar("T")
S = TypeVar("S")
ROOT = Path(__file__).resolve().parents[2]
DT = 0.01
HORIZON = 20.0
PORT_RANGE = (8450, 8500)
SECTIONS = ("meta", "physics", "lessons", "batches", "peer", "interaction", "startup", "targets")

# the bicycle run used everywhere (rear-axle speed v, steering angle gamma, wheelbase l)
BIKE_V, BIKE_GAMMA, BIKE_L = 1.5, 0.35, 1.2


# --------------------------------------------------------------------------- statistics
def stats(samples: list[float]) -> dict[str, float]:
    """Median and percentiles (nearest-rank on the sorted samples)."""
    a = np.sort(np.asarray(samples, dtype=float))
    if a.size == 0:
        return {"n": 0}

    def pct(q: float) -> float:
        return float(np.percentile(a, q))

    return {
        "n": int(a.size),
        "median": float(np.median(a)),
        "p5": pct(5),
        "p95": pct(95),
        "p99": pct(99),
        "min": float(a[0]),
        "max": float(a[-1]),
    }


def _time(fn: Callable[[], T]) -> tuple[float, T]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _march(step: Callable[..., S], s: S, n: int, *args: Any) -> S:
    """``n`` steps ``s = step(s, *args)`` from ``s``: the loop every model run below times."""
    for _ in range(n):
        s = step(s, *args)
    return s


# --------------------------------------------------------------------------- 1. physics runs
def bicycle_lesson_run(n: int = 2000, dt: float = DT, method: str = "rk4") -> tuple:
    """The bicycle as the icr lesson steps it: ``kin.bicycle_step`` with the steering held
    (omega = 0) and the front-wheel speed v_f = v / cos(gamma) (slide 12)."""
    s = (0.0, 0.0, 0.0, BIKE_GAMMA)
    v_f = BIKE_V / math.cos(BIKE_GAMMA)
    return _march(kin.bicycle_step, s, n, v_f, 0.0, BIKE_L, dt, method)


def car_run(n: int = 2000, dt: float = DT) -> tuple:
    return _march(kin.car_step, (0.0, 0.0, 0.0), n, BIKE_V, BIKE_GAMMA, BIKE_L, dt)


OMNI_L = np.array([0.5, 0.5, 0.5])
OMNI_R = 0.1
OMNI_RATES = np.array([4.0, -2.0, 1.0])


def omni_run(n: int = 2000, dt: float = DT) -> np.ndarray:
    return _march(omni.omni_step, np.zeros(3), n, OMNI_RATES, OMNI_L, OMNI_R, dt)


WHEEL = whl.WheelParams(mass=50.0 / 3.0, radius=0.1, inertia=2.0)
CURVE = burckhardt("dry_asphalt")
WHEEL_TAU = 20.0


def wheel_run(n: int = 2000, dt: float = DT) -> np.ndarray:
    return _march(whl.wheel_step, np.zeros(4), n, WHEEL_TAU, 0.0, WHEEL, CURVE, dt)


PLATFORM = plat.PlatformParams()
PLAT_TAU = np.array([3.0, -2.0, 1.0])


def platform_run(n: int = 2000, dt: float = DT) -> np.ndarray:
    return _march(plat.platform_step, np.zeros(12), n, PLAT_TAU, PLATFORM, CURVE, dt)


FRAME_DT = 1.0 / 60.0


def platform_batch_states(n_robots: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n_robots platforms near rolling (random pose and body velocity, 2 % wheel slip) and
    their wheel torques: a classroom of robots for the batched slip step."""
    rng = np.random.default_rng(seed)
    y = np.zeros((n_robots, 12))
    y[:, 0:3] = rng.normal(size=(n_robots, 3))
    y[:, 3:6] = rng.uniform(-1.0, 1.0, (n_robots, 3))
    y[:, 9:12] = (y[:, 3:6] @ PLATFORM.R.T) * (1.0 + 0.02 * rng.normal(size=(n_robots, 3)))
    return y, rng.uniform(-3.0, 3.0, (n_robots, 3))


def platform_batch_run(n_robots: int, n_steps: int, dt: float = FRAME_DT) -> np.ndarray:
    """n_steps frames of platform_step_batch over n_robots robots."""
    y, tau = platform_batch_states(n_robots)
    return _march(plat.platform_step_batch, y, n_steps, tau, PLATFORM, CURVE, dt)


MODELS: dict[str, Callable[..., Any]] = {
    "bicycle (rk4, lesson path)": bicycle_lesson_run,
    "bicycle (euler)": lambda n=2000, dt=DT: bicycle_lesson_run(n, dt, "euler"),
    "ackermann car (exact arc)": car_run,
    "omni platform kinematics": omni_run,
    "single wheel slip (rosenbrock)": wheel_run,
    "omni platform slip (rosenbrock)": platform_run,
}


def physics(repeats: int, n_steps: int) -> dict:
    out = {}
    for name, fn in MODELS.items():
        fn(50)  # warm up
        walls = []
        for _ in range(repeats):
            w, _ = _time(partial(fn, n_steps))
            walls.append(w)
        st = stats([n_steps / w for w in walls])
        out[name] = {"steps": n_steps, "steps_per_s": st, "us_per_step": 1e6 / st["median"]}
    return out


def platform_live(repeats: int, horizon: float = 10.0) -> dict:
    """Platform slip dynamics at the frame period against a Radau (rtol 1e-10) reference."""
    from wmr_lab.physics.integrate import integrate_reference

    dt = 1.0 / 60.0
    n = round(horizon / dt)
    y0 = np.zeros(12)
    walls = []
    y = y0
    for _ in range(repeats):
        w, y = _time(lambda: platform_run(n, dt))
        walls.append(w)

    def f(s: np.ndarray) -> np.ndarray:
        return plat.platform_rhs(s, PLAT_TAU, PLATFORM, CURVE)

    def jac(s: np.ndarray) -> np.ndarray:
        return plat.platform_jacobian(s, PLAT_TAU, PLATFORM, CURVE)

    _, ref = integrate_reference(f, y0, horizon, t_eval=[horizon], jac=jac)
    ref = ref[-1]
    pos_err = float(np.hypot(y[0] - ref[0], y[1] - ref[1]))
    dist = float(np.hypot(ref[0], ref[1]))
    q_err = float(np.linalg.norm(y[3:6] - ref[3:6]) / max(np.linalg.norm(ref[3:6]), 1e-12))
    us = stats([1e6 * w / n for w in walls])
    # the scalar-loop cost of 1000 robots (the batched step is measured in batches)
    return {
        "dt": dt,
        "horizon_s": horizon,
        "us_per_robot_frame": us,
        "stable": bool(np.all(np.isfinite(y))),
        "position_error_m": pos_err,
        "distance_m": dist,
        "position_error_rel": pos_err / max(dist, 1e-12),
        "velocity_error_rel": q_err,
        "heading_error_rad": float(abs(y[2] - ref[2])),
        "robots_1000_ms_per_frame_scalar_loop": us["median"] * 1000 / 1000.0,
        "batched_api": (
            "platform_step_batch (see batches)"
            if hasattr(plat, "platform_step_batch")
            else "none (wmr_lab.physics.platform has no batched step)"
        ),
    }


def lessons_rtf(repeats: int, seconds: float) -> dict:
    from wmr_lab.lab import registry
    from wmr_lab.lab.runner import LessonRun

    out = {}
    for lesson in registry.all_lessons():
        try:
            # as the live lab runs a lesson: recording (readouts + history) at the 60 Hz frame
            # rate, physics at the lesson's dt
            LessonRun(lesson, record_dt=1 / 60).advance(min(0.2, seconds))
            rtfs = []
            for _ in range(repeats):
                run = LessonRun(lesson, record_dt=1 / 60)
                w, _ = _time(partial(run.advance, seconds))
                rtfs.append(seconds / w)
            out[lesson.id] = {"simulated_s": seconds, "dt": lesson.dt, "rtf": stats(rtfs)}
        except Exception as exc:  # a lesson being written by someone else may be broken
            out[lesson.id] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


# --------------------------------------------------------------------------- 2. batches
def bicycle_batch_run(n_robots: int, n_steps: int, seed: int = 0) -> np.ndarray:
    """RK4 bicycle over n_robots parameter sets (speed, steering, wheelbase all differ)."""
    rng = np.random.default_rng(seed)
    gam = rng.uniform(-0.5, 0.5, n_robots)
    v = rng.uniform(0.5, 2.0, n_robots)
    wb = rng.uniform(0.8, 2.0, n_robots)
    s = np.zeros((n_robots, 4))
    s[:, 3] = gam
    return _march(kin.bicycle_step_batch, s, n_steps, v / np.cos(gam), 0.0, wb, DT)


def batches(quick: bool, tiny: bool = False) -> dict:
    sizes = (1, 100, 10_000)
    out: dict[str, Any] = {"bicycle rk4 (bicycle_step_batch)": {}}
    for n in sizes:
        steps = 2 if tiny else 40 if quick else max(20, min(400, 2_000_000 // (n * 100)))
        bicycle_batch_run(n, 3)
        rs = []
        for _ in range(1 if tiny else 3 if quick else 5):
            w, _ = _time(partial(bicycle_batch_run, n, steps))
            rs.append(n * steps / w)
        out["bicycle rk4 (bicycle_step_batch)"][str(n)] = {
            "steps": steps,
            "robot_steps_per_s": stats(rs),
        }
    # platform slip dynamics, one frame (dt = 1/60 s) per step, batched over robots
    if hasattr(plat, "platform_step_batch"):
        pb: dict[str, Any] = {}
        for n in (1, 100, 1000, 10_000):
            steps = 2 if tiny else 10 if quick else max(10, min(200, 200_000 // n))
            platform_batch_run(n, 2)
            walls = []
            for _ in range(1 if tiny else 3 if quick else 5):
                w, _ = _time(partial(platform_batch_run, n, steps))
                walls.append(w)
            pb[str(n)] = {
                "steps": steps,
                "dt": FRAME_DT,
                "robot_steps_per_s": stats([n * steps / w for w in walls]),
                "ms_per_frame": stats([1e3 * w / steps for w in walls]),
            }
        out["platform slip (platform_step_batch)"] = pb
    # models without a batched step: a loop of scalar steps is what exists
    loops = {
        "ackermann car (loop of car_step)": car_run,
        "omni kinematics (loop of omni_step)": omni_run,
        "single wheel (loop of wheel_step)": wheel_run,
    }
    if not hasattr(plat, "platform_step_batch"):
        loops["platform slip (loop of platform_step)"] = platform_run
    for name, fn in loops.items():
        fn(5)
        k = 5 if tiny else 200
        rs = []
        for _ in range(1 if tiny else 3):
            w, _ = _time(partial(fn, k))
            rs.append(k / w)
        st = stats(rs)
        out[name] = {
            "note": "no batched API: N robots cost N scalar steps",
            "robot_steps_per_s_any_N": st,
            "ms_per_step_at_10000": 1e4 / st["median"] * 1e3,
        }
    return out


# --------------------------------------------------------------------------- 3. peer
def rtb_available() -> str | None:
    try:
        import roboticstoolbox  # noqa: F401
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def rtb_bicycle_run(
    v: float, gamma: float, wheelbase: float, horizon: float = HORIZON
) -> np.ndarray:
    """The toolbox's own simulation loop: ``Bicycle(L, dt).run(T, control=(v, gamma))``.

    Its ``step`` does ``x += dt * deriv(x, u)`` (rectangular = explicit Euler) with
    ``deriv = v (cos th, sin th, tan(gamma) / L)``: rear-wheel speed v, steering ANGLE gamma.
    """
    from roboticstoolbox.mobile import Bicycle

    bike = Bicycle(L=wheelbase, dt=DT, x0=[0.0, 0.0, 0.0])
    bike.run(T=horizon, control=(v, gamma), animate=False)
    return np.asarray(bike.x, dtype=float)


def project_bicycle_run(
    v: float, gamma: float, wheelbase: float, horizon: float = HORIZON
) -> np.ndarray:
    """The same run in the project: ``kin.bicycle_step(..., method="euler")`` (what the icr
    lesson calls, with its Euler option) with phi = gamma held (omega = 0) and the front-wheel
    speed v_f = v / cos(gamma), so x' = v cos psi, psi' = v tan(gamma) / l, exactly the
    toolbox's equations; explicit Euler on x, y, psi like the toolbox's rectangular rule."""
    s = (0.0, 0.0, 0.0, gamma)
    v_f = v / math.cos(gamma)
    s = _march(kin.bicycle_step, s, round(horizon / DT), v_f, 0.0, wheelbase, DT, "euler")
    return np.array(s[:3])


def sweep_params(n: int = 10) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(8)
    return [
        (float(rng.uniform(0.5, 2.0)), float(rng.uniform(-0.5, 0.5)), float(rng.uniform(0.8, 2.0)))
        for _ in range(n)
    ]


def peer(repeats: int, horizon: float = HORIZON) -> dict:
    missing = rtb_available()
    if missing is not None:
        return {
            "skipped": "Robotics Toolbox for Python not installed "
            f"({missing}); pip install roboticstoolbox-python (or the 'bench' extra)"
        }
    import roboticstoolbox

    args = (BIKE_V, BIKE_GAMMA, BIKE_L)
    rtb_bicycle_run(*args, horizon=min(1.0, horizon))
    project_bicycle_run(*args, horizon=min(1.0, horizon))
    t_rtb, t_prj, ratios = [], [], []
    x_rtb = x_prj = np.full(3, np.nan)
    for _ in range(repeats):  # interleaved: each pair runs back to back
        a, x_rtb = _time(lambda: rtb_bicycle_run(*args, horizon=horizon))
        b, x_prj = _time(lambda: project_bicycle_run(*args, horizon=horizon))
        t_rtb.append(a)
        t_prj.append(b)
        ratios.append(a / b)
    diff = float(np.max(np.abs(x_rtb - x_prj)))
    agree = diff < 1e-9
    # RK4 lesson path vs exact arc, for information (a different integrator than the toolbox's)
    x_rk4 = np.array(bicycle_lesson_run(round(horizon / DT))[:3])
    exact = np.array(kin.car_step((0.0, 0.0, 0.0), BIKE_V, BIKE_GAMMA, BIKE_L, horizon))
    # sweep: 10 parameter sets, 10 toolbox runs vs 10 project runs (float path) and one batch
    params = sweep_params(10)
    s_rtb, s_prj, s_bat, s_ratio, s_ratio_b = [], [], [], [], []
    sweep_diff = 0.0
    for _ in range(max(1, repeats // 2)):
        a, xr = _time(lambda: [rtb_bicycle_run(*p, horizon=horizon) for p in params])
        b, xp = _time(lambda: [project_bicycle_run(*p, horizon=horizon) for p in params])
        c, xb = _time(lambda: _sweep_batch(params, horizon))
        s_rtb.append(a)
        s_prj.append(b)
        s_bat.append(c)
        s_ratio.append(a / b)
        s_ratio_b.append(a / c)
        sweep_diff = max(
            sweep_diff,
            float(np.max(np.abs(np.array(xr) - np.array(xp)))),
            float(np.max(np.abs(np.array(xr) - xb))),
        )
    sweep_agree = sweep_diff < 1e-9
    return {
        "toolbox_version": getattr(roboticstoolbox, "__version__", "?"),
        "matched": "toolbox Bicycle(L, dt=0.01).run(T=20, control=(v, gamma)): state (x, y, th), "
        "rear speed v, steering angle gamma, x += dt*deriv (Euler); project: kin.bicycle_step "
        "method='euler', phi = gamma held (omega = 0), v_f = v / cos(gamma)",
        "run": {"v": BIKE_V, "gamma": BIKE_GAMMA, "wheelbase": BIKE_L, "dt": DT, "T": horizon},
        "horizon_s": horizon,
        "toolbox_ms": stats([1e3 * t for t in t_rtb]),
        "project_ms": stats([1e3 * t for t in t_prj]),
        "final_state_toolbox": x_rtb.tolist(),
        "final_state_project": x_prj.tolist(),
        "max_abs_difference": diff,
        "agree": agree,
        "ratio": stats(ratios) if agree else None,
        "project_rk4_final_state": x_rk4.tolist(),
        "exact_arc_final_state": exact.tolist(),
        "euler_error_m": float(np.hypot(*(x_prj[:2] - exact[:2]))),
        "rk4_error_m": float(np.hypot(*(x_rk4[:2] - exact[:2]))),
        "sweep10": {
            "toolbox_ms": stats([1e3 * t for t in s_rtb]),
            "project_float_ms": stats([1e3 * t for t in s_prj]),
            "project_batch_ms": stats([1e3 * t for t in s_bat]),
            "max_abs_difference": sweep_diff,
            "agree": sweep_agree,
            "ratio_float": stats(s_ratio) if sweep_agree else None,
            "ratio_batch": stats(s_ratio_b) if sweep_agree else None,
        },
    }


def _sweep_batch(params: list[tuple[float, float, float]], horizon: float) -> np.ndarray:
    p = np.array(params)
    v, gam, wb = p[:, 0], p[:, 1], p[:, 2]
    s = np.zeros((len(p), 4))
    s[:, 3] = gam
    vf = v / np.cos(gam)
    return _march(kin.bicycle_step_batch, s, round(horizon / DT), vf, 0.0, wb, DT, "euler")[:, :3]


# --------------------------------------------------------------------------- 4/5. the live lab
def free_ports(count: int, start: int = PORT_RANGE[0]) -> list[int]:
    """``count`` consecutive free loopback ports in the benchmark's range."""
    for base in range(start, PORT_RANGE[1] - count + 1):
        if all(port_bindable(p) for p in range(base, base + count)):
            return list(range(base, base + count))
    raise RuntimeError(f"no {count} consecutive free ports in {PORT_RANGE}")


def _spawn_lab(port: int) -> subprocess.Popen[bytes]:
    """``python serve.py`` on one port (index, API and the relayed viewers)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, str(ROOT / "serve.py"), "--port", str(port)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _http_ok(port: int, path: str = "/") -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5) as s:
            request = f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n"
            s.sendall(request.encode())
            s.settimeout(2.0)
            head = s.recv(64)
        return head.startswith(b"HTTP/1.1 200") or head.startswith(b"HTTP/1.0 200")
    except OSError:
        return False


def _first_viewer_path() -> str:
    from wmr_lab.lab import registry

    return f"/lessons/{registry.all_lessons()[0].id}/"


def _wait_ready(
    proc: subprocess.Popen[bytes], port: int, timeout: float = 30.0
) -> tuple[float, float]:
    t0 = time.perf_counter()
    t_index = t_viewer = None
    while time.perf_counter() - t0 < timeout:
        if proc.poll() is not None:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            raise RuntimeError(f"serve.py exited with {proc.returncode}: {err[-500:]}")
        if t_index is None and _http_ok(port):
            t_index = time.perf_counter() - t0
        if t_viewer is None and _http_ok(port, _first_viewer_path()):
            t_viewer = time.perf_counter() - t0
        if t_index is not None and t_viewer is not None:
            return t_index, t_viewer
        time.sleep(0.01)
    raise RuntimeError("serve.py did not become ready within 30 s")


def startup(repeats: int) -> dict:
    idx, view = [], []
    for _ in range(repeats):
        port = free_ports(1)[0]
        t0 = time.perf_counter()
        proc = _spawn_lab(port)
        try:
            ti, tv = _wait_ready(proc, port)
            # measured from just before Popen, so the interpreter start is included
            off = time.perf_counter() - t0 - max(ti, tv)
            idx.append(ti + off)
            view.append(tv + off)
        finally:
            _stop(proc)
    return {
        "command": "python serve.py --port P --viser-port V",
        "index_s": stats(idx),
        "first_viewer_s": stats(view),
        "ready_s": stats([max(a, b) for a, b in zip(idx, view, strict=True)]),
    }


def _proc_cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks  # utime + stime (all threads)


SLIDER, RUN_GROUP = "GuiSliderMessage", "GuiButtonGroupMessage"


def _slider(c: SyntheticClient, label: str) -> tuple[str, float, float] | None:
    """(uuid, min, max) of the slider labelled ``label`` that ``c`` received, if any."""
    m = c.gui_element(SLIDER, label)
    if m is None:
        return None
    return str(m["uuid"]), float(m["props"]["min"]), float(m["props"]["max"])


async def _wait_gui(clients: list[SyntheticClient], slider_label: str, error: str) -> None:
    """Wait until every client received the slider and the Run button group."""

    def ready() -> bool:
        return all(
            _slider(c, slider_label) is not None and c.gui_uuid(RUN_GROUP, "Run") is not None
            for c in clients
        )

    if not await wait_until(ready, 60.0, poll=0.05):
        raise RuntimeError(error)


async def _latency_rows(
    probe: SyntheticClient,
    slider_label: str,
    changes: int,
    fractions: tuple[float, ...],
    seed: int,
) -> list[tuple[float, float, float]]:
    """The probe pauses (so its next scene window is the response) and moves the slider
    ``changes`` times through ``fractions`` of its range: (sent, server stamp, received) of
    every change answered within 2 s."""
    await probe.press(RUN_GROUP, "Run", "Pause")
    await asyncio.sleep(0.5)
    slider = _slider(probe, slider_label)
    if slider is None:
        raise RuntimeError(f"no slider labelled {slider_label!r} received")
    uuid, lo, hi = slider
    rows: list[tuple[float, float, float]] = []
    rng = np.random.default_rng(seed)
    for i in range(changes):
        probe.scene_event.clear()
        k = len(probe.stamps)
        t_send = await probe.send_gui(uuid, lo + (hi - lo) * fractions[i % len(fractions)])
        try:
            await asyncio.wait_for(probe.scene_event.wait(), timeout=2.0)
        except TimeoutError:
            continue
        stamp, received = probe.stamps[k]
        rows.append((t_send, stamp, received))
        await asyncio.sleep(float(rng.uniform(0.03, 0.08)))  # not phase-locked to the 60 Hz loop
    return rows


def _bench_client(url: str, k: int = 0) -> SyntheticClient:
    """A client that decodes every window but keeps only the GUI and the scene timings; client
    ``k`` connects from its own loopback source address (the relay caps viewers per address)."""
    return SyntheticClient(url, decode=True, keep_messages=False, source=source_for(k))


async def _interaction_case(
    url: str, server_pid: int, n_clients: int, slider_label: str, window: float, changes: int
) -> dict[str, Any]:
    stop = asyncio.Event()
    clients = [_bench_client(url, k) for k in range(n_clients)]
    tasks = []
    for c in clients:  # connect one by one, as a classroom does
        tasks.append(asyncio.create_task(c.run(stop)))
        await asyncio.sleep(0.05)
    await _wait_gui(clients, slider_label, "clients did not receive their GUI within 60 s")
    await asyncio.sleep(1.0)  # settle: GUI building done
    settled = await _settle(clients)
    # streaming window: every client playing
    counts0 = [len(c.scene_windows) for c in clients]
    cpu0, w0 = _proc_cpu_s(server_pid), time.perf_counter()
    await asyncio.sleep(window)
    cpu1, w1 = _proc_cpu_s(server_pid), time.perf_counter()
    fps = [(len(c.scene_windows) - k) / (w1 - w0) for c, k in zip(clients, counts0, strict=True)]
    cpu = (cpu1 - cpu0) / (w1 - w0)
    # latency: client 0 pauses (so its next scene window is the response), the others stream
    probe = clients[0]
    rows = await _latency_rows(probe, slider_label, changes, (0.3, 0.7), seed=4)
    await probe.press(RUN_GROUP, "Run", "Play")
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    lat_server = [1e3 * (stamp - t_send) for t_send, stamp, _ in rows]
    return {
        "clients": n_clients,
        "fps_per_client": stats(fps),
        "server_cpu_cores": cpu,
        "server_cpu_per_client": cpu / n_clients,
        "change_to_scene_sent_ms": stats(lat_server),
        "change_to_scene_received_ms": stats([1e3 * (r - t_send) for t_send, _, r in rows]),
        "changes_answered": len(lat_server),
        "changes_sent": changes,
        "settled_after_s": settled,
        "window_s": w1 - w0,
    }


SETTLE_TOLERANCE = 0.05  # two 1-s windows whose median frame rates differ by less than this
SETTLE_MAX_S = 15.0


async def _settle(clients: list[SyntheticClient]) -> float:
    """Wait for the steady state: after many tabs open at once the lab draws each tab less
    often while their sessions are built, and steps back up over a few seconds (its stride
    control). Returns the seconds waited until two successive 1-s windows gave the same
    median frame rate (within SETTLE_TOLERANCE), or SETTLE_MAX_S."""
    t0 = time.perf_counter()
    previous: float | None = None
    while time.perf_counter() - t0 < SETTLE_MAX_S:
        n0, w0 = [len(c.scene_windows) for c in clients], time.perf_counter()
        await asyncio.sleep(1.0)
        w1 = time.perf_counter()
        fps = sorted(
            (len(c.scene_windows) - k) / (w1 - w0) for c, k in zip(clients, n0, strict=True)
        )
        median = fps[len(fps) // 2]
        if previous is not None and abs(median - previous) <= SETTLE_TOLERANCE * max(median, 1):
            break
        previous = median
    return time.perf_counter() - t0


async def _probe(url: str, label: str, changes: int) -> list[tuple[float, float, float]]:
    """A paused client that moves one slider ``changes`` times: (sent, stamp, received)."""
    stop = asyncio.Event()
    c = _bench_client(url)
    task = asyncio.create_task(c.run(stop))
    await _wait_gui([c], label, "the probe did not receive its GUI within 60 s")
    await asyncio.sleep(1.0)
    rows = await _latency_rows(c, label, changes, (0.7, 0.3), seed=5)
    stop.set()
    await asyncio.gather(task, return_exceptions=True)
    return rows


def probe_main(url: str, label: str, changes: int) -> None:
    """Entry point of the probe subprocess of :func:`server_side_latency` (prints JSON)."""
    print(json.dumps(asyncio.run(_probe(url, label, changes))))


def server_side_latency(changes: int, lesson_id: str | None = None) -> dict:
    """The server's own part of change -> scene sent, timed inside the lab.

    The first lesson's viser server runs in this process, with the Lab and Session code that
    ``serve.py`` runs; one paused probe client in a subprocess moves a slider. For each change:
    when viser decoded the GuiUpdateMessage (``Message.deserialize``, wrapped here for the
    measurement), and the ``timestampSec`` the server stamped on the window that carried the
    answer. Their difference is the server-side time: decode, dispatch, our callback (set the
    parameter, draw), and viser's encoding. The inbound hop (client send -> decode) is shown too.
    """

    import viser.infra._messages as vm

    from wmr_lab.lab import registry

    lessons = registry.all_lessons()
    lesson = next((x for x in lessons if x.id == lesson_id), lessons[0])
    p = next(p for p in lesson.params if p.kind == "float")
    label = f"{p.label} ({p.shown_unit})" if p.shown_unit else p.label
    decoded: list[float] = []
    original = vm.Message.__dict__["deserialize"]

    def deserialize(cls: Any, raw: bytes) -> Any:
        message = original.__func__(cls, raw)
        if type(message).__name__ == "GuiUpdateMessage":
            decoded.append(time.perf_counter())
        return message

    setattr(vm.Message, "deserialize", classmethod(deserialize))  # noqa: B010 (a method)
    served = serve_lab([lesson], free_ports(1, 8490)[0])  # as serve.py: through the relay
    try:
        url = served.ws_url(lesson.id)
        code = (
            f"from wmr_lab.tools.bench import probe_main; probe_main({url!r}, {label!r}, {changes})"
        )
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
        ).stdout
        rows = json.loads(out.strip().splitlines()[-1])
    finally:
        setattr(vm.Message, "deserialize", original)  # noqa: B010 (a method)
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints "Server stopped"
            served.stop()
    server, inbound = [], []
    for t_send, stamp, _received in rows:
        seen = [t for t in decoded if t_send <= t <= stamp]
        if seen:
            server.append(1e3 * (stamp - seen[-1]))
            inbound.append(1e3 * (seen[-1] - t_send))
    return {
        "lesson": lesson.id,
        "slider": label,
        "definition": "viser decoded the GuiUpdateMessage -> timestampSec of the answering "
        "window (encode time); lab in the benchmark process, probe client in a subprocess",
        "server_side_ms": stats(server),
        "inbound_hop_ms": stats(inbound),
        "end_to_end_sent_ms": stats([1e3 * (st - ts) for ts, st, _ in rows]),
        "changes_answered": len(server),
        "changes_sent": changes,
    }


def interaction(counts: tuple[int, ...], window: float, changes: int) -> dict:
    from wmr_lab.lab import registry

    first = registry.all_lessons()[0]
    p = next(p for p in first.params if p.kind == "float")
    label = f"{p.label} ({p.shown_unit})" if p.shown_unit else p.label
    port = free_ports(1, 8470)[0]
    proc = _spawn_lab(port)
    out: dict[str, Any] = {
        "clients_kind": "synthetic websocket clients speaking viser-v1.1.1 (camera message sent, "
        "every window zstd+msgpack decoded), in the benchmark process",
        "lesson": first.id,
        "slider": label,
        "latency_definition": "client sends GuiUpdateMessage at t0 (CLOCK_MONOTONIC, shared with "
        "the server); 'sent' = timestampSec the server stamps on the first scene window after it "
        "(encode time, same clock); the probe client is paused so that window is the response",
    }
    try:
        _wait_ready(proc, port)
        url = f"ws://127.0.0.1:{port}/lessons/{first.id}"  # through the relay, as a browser
        time.sleep(0.5)
        cpu0, w0 = _proc_cpu_s(proc.pid), time.perf_counter()
        time.sleep(1.0)
        out["idle_cpu_cores"] = (_proc_cpu_s(proc.pid) - cpu0) / (time.perf_counter() - w0)
        for n in counts:
            try:
                out[str(n)] = asyncio.run(
                    _interaction_case(url, proc.pid, n, label, window, changes)
                )
            except Exception as exc:
                out[str(n)] = {"error": f"{type(exc).__name__}: {exc}"}
            time.sleep(1.5)  # disconnects settle
    finally:
        _stop(proc)
    return out


def followers(n_clients: int, window: float, host: str = "127.0.0.2") -> dict[str, Any]:
    """``n_clients`` tabs following the class session, through the relay, as a class does: a
    network-mode ``serve.py`` on a loopback alias, students with the class link (cookie), the
    class playing in presenter mode. Each follower is relayed to the lesson's class server,
    where the class is drawn once per frame for all of them. Server CPU is the whole lab
    process (utime + stime); per relayed message it is that CPU over the windows relayed."""
    import http.client
    import urllib.request
    from urllib.parse import urlsplit

    port = free_ports(1, 8450)[0]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "serve.py"), "--host", host, "--port", str(port)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        link = token = None
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("Class link"):
                link = line.split()[-1]
            if line.startswith("Instructor token"):
                token = line.split(":", 1)[1].strip()
            if line.startswith("Ready"):
                break
        if not link or not token:
            raise RuntimeError("serve.py printed no class link or token")
        u = urlsplit(link)
        conn = http.client.HTTPConnection(u.hostname or host, u.port, timeout=10)
        conn.request("GET", u.path)
        cookie = (conn.getresponse().getheader("set-cookie") or "").split(";", 1)[0]
        from wmr_lab.lab import registry

        lesson = registry.all_lessons()[0].id
        api = f"http://{host}:{port}/api/lessons/{lesson}"
        for method, path, body in (("PUT", "/presenter", b'{"on": true}'), ("POST", "/play", b"")):
            req = urllib.request.Request(
                f"{api}{path}?token={token}",
                data=body,
                method=method,
                headers={"Content-Type": "application/json"},
            )
            urllib.request.urlopen(req, timeout=10).close()

        async def case() -> dict[str, Any]:
            url = f"ws://{host}:{port}/lessons/{lesson}"
            clients = [
                SyntheticClient(url, headers={"Cookie": cookie}, source=source_for(k + 100))
                for k in range(n_clients)
            ]
            for c in clients:
                await c.connect()
                await asyncio.sleep(0.02)
            await asyncio.sleep(3.0)
            cpu0, w0 = _proc_cpu_s(proc.pid), time.perf_counter()
            n0 = [len(c.arrivals) for c in clients]
            await asyncio.sleep(window)
            cpu1, w1 = _proc_cpu_s(proc.pid), time.perf_counter()
            fps = [(len(c.arrivals) - k) / (w1 - w0) for c, k in zip(clients, n0, strict=True)]
            gaps = [c.max_gap(w0, w1) for c in clients]
            for c in clients:
                await c.close()
            cpu = (cpu1 - cpu0) / (w1 - w0)
            windows = sum(fps)
            return {
                "clients": n_clients,
                "fps_per_client": stats(fps),
                "max_gap_s": max(gaps),
                "server_cpu_cores": cpu,
                "server_cpu_per_client": cpu / n_clients,
                "server_us_per_relayed_window": 1e6 * cpu / max(windows, 1e-9),
            }

        return asyncio.run(case())
    finally:
        _stop(proc)


# --------------------------------------------------------------------------- report
def targets(res: dict) -> list[dict]:
    rows = []

    def add(name: str, value: Any, target: str, met: bool | None) -> None:
        rows.append({"target": name, "measured": value, "goal": target, "met": met})

    pe = res.get("peer", {})
    if pe.get("ratio"):
        r = pe["ratio"]["median"]
        add("bicycle vs toolbox Bicycle.run()", f"{r:.1f}x", ">= 20x", r >= 20)
    b = res.get("batches", {}).get("bicycle rk4 (bicycle_step_batch)", {}).get("10000")
    if b:
        v = b["robot_steps_per_s"]["median"]
        add("bicycle rk4 batch 10 000", f"{v:.3g} robot-steps/s", ">= 1e7", v >= 1e7)
    sw = pe.get("sweep10", {})
    if sw.get("ratio_float"):
        r = max(sw["ratio_float"]["median"], sw["ratio_batch"]["median"])
        add("sweep of 10 vs 10 toolbox runs", f"{r:.1f}x", ">= 20x", r >= 20)
    pl = res.get("physics", {}).get("platform_live")
    if pl:
        us = pl["us_per_robot_frame"]["median"]
        err = pl["position_error_rel"]
        add("platform slip live step (dt 1/60)", f"{us:.0f} us/robot-frame", "<= 60 us", us <= 60)
        add("platform live accuracy (10 s)", f"{100 * err:.3f} % position", "<= 1 %", err <= 0.01)
    pb = res.get("batches", {}).get("platform slip (platform_step_batch)", {}).get("1000")
    if pb:
        ms = pb["ms_per_frame"]["median"]
        add("platform 1000 robots per frame", f"{ms:.2f} ms (batched)", "<= 1 ms", ms <= 1)
    elif pl:
        ms = pl["robots_1000_ms_per_frame_scalar_loop"]
        add("platform 1000 robots per frame", f"{ms:.1f} ms (scalar loop)", "<= 1 ms", ms <= 1)
    les = res.get("lessons", {})
    good = [v["rtf"]["median"] for v in les.values() if "rtf" in v]
    if good:
        worst = min(good)
        add("every lesson headless", f"min {worst:.0f}x real time", ">= 50x", worst >= 50)
    it = res.get("interaction", {})
    ss = it.get("server_side", {}).get("server_side_ms")
    if ss and ss.get("n"):
        p95 = ss["p95"]
        add("change -> scene sent p95, server-side", f"{p95:.1f} ms", "< 5 ms", p95 < 5)
    for n in ("1", "10", "30"):
        case = it.get(n)
        if isinstance(case, dict) and "change_to_scene_sent_ms" in case:
            p95 = case["change_to_scene_sent_ms"].get("p95", math.nan)
            add(f"  the same end to end, {n} clients", f"{p95:.1f} ms", "(incl. inbound hop)", None)
    c30 = it.get("30")
    if isinstance(c30, dict) and "fps_per_client" in c30:
        fps = c30["fps_per_client"]["median"]
        cpu = c30["server_cpu_cores"]
        # a tab drawn at exactly 30 Hz counts 30 * window +- 1 frames in the window
        resolution = 1.0 / c30.get("window_s", 5.0)
        add(
            "30 clients",
            f"{fps:.1f} fps/client, {cpu:.2f} cores",
            f">= 30 fps (+-{resolution:.1f}), < 1 core",
            fps >= 30 - resolution and cpu < 1,
        )
    fo = it.get("followers")
    if isinstance(fo, dict) and "fps_per_client" in fo:
        fps, cpu = fo["fps_per_client"]["median"], fo["server_cpu_cores"]
        add(
            f"{fo['clients']} followers of the class",
            f"{fps:.0f} fps/client, {cpu:.2f} cores",
            ">= 20 fps, < 1 core",
            fps >= 20 and cpu < 1,
        )
    st = res.get("startup", {}).get("ready_s")
    if st and st.get("n"):
        add("start-up to ready", f"{st['median']:.2f} s", "< 3 s", st["median"] < 3)
    return rows


def _fmt(st: dict | None, scale: float = 1.0, unit: str = "", digits: int = 3) -> str:
    if not st or not st.get("n"):
        return "-"
    return (
        f"{st['median'] * scale:.{digits}g}{unit} "
        f"[p5 {st['p5'] * scale:.{digits}g}, p95 {st['p95'] * scale:.{digits}g}] (n={st['n']})"
    )


def format_report(res: dict) -> str:
    lines = [f"WMR Lab benchmark ({res['meta']['mode']}, {res['meta']['machine']})", ""]
    lines.append("1. Physics: 20 s at dt = 0.01 s (2000 steps)")
    for name, r in res["physics"].items():
        if name == "platform_live":
            continue
        lines.append(f"  {name:<34} {_fmt(r['steps_per_s'], 1, ' steps/s')}")
    pl = res["physics"].get("platform_live")
    if pl:
        lines.append(
            f"  platform slip live, dt 1/60 s, 10 s: {_fmt(pl['us_per_robot_frame'], 1, ' us')}"
            f" per robot-frame; position error {100 * pl['position_error_rel']:.3f} % of "
            f"{pl['distance_m']:.2f} m, velocity error {100 * pl['velocity_error_rel']:.3f} %"
        )
    lines.append("  lessons headless (LessonRun.advance), real-time factor:")
    for lid, r in res["lessons"].items():
        lines.append(f"    {lid:<14} {_fmt(r.get('rtf'), 1, 'x') if 'rtf' in r else r['error']}")
    lines.append("")
    lines.append("2. Batches: robot-steps/s")
    for name, r in res["batches"].items():
        if "note" in r:
            lines.append(
                f"  {name:<40} {_fmt(r['robot_steps_per_s_any_N'])} ({r['note']}; "
                f"{r['ms_per_step_at_10000']:.0f} ms per step of 10 000)"
            )
        else:
            for n, rr in r.items():
                lines.append(f"  {name} N={n:<6} {_fmt(rr['robot_steps_per_s'])}")
    lines.append("")
    pe = res["peer"]
    lines.append("3. Peer: Robotics Toolbox for Python Bicycle.run() vs the project")
    if "skipped" in pe:
        lines.append(f"  skipped: {pe['skipped']}")
    else:
        lines.append(f"  matched: {pe['matched']}")
        lines.append(f"  toolbox {pe['toolbox_version']}: {_fmt(pe['toolbox_ms'], 1, ' ms')}")
        lines.append(f"  project:        {_fmt(pe['project_ms'], 1, ' ms')}")
        lines.append(
            f"  final states agree: {pe['agree']} (max |diff| {pe['max_abs_difference']:.2e}); "
            f"ratio {_fmt(pe['ratio'], 1, 'x')}"
        )
        sw = pe["sweep10"]
        lines.append(
            f"  sweep of 10: toolbox {_fmt(sw['toolbox_ms'], 1, ' ms')}; project float "
            f"{_fmt(sw['project_float_ms'], 1, ' ms')}; batch {_fmt(sw['project_batch_ms'], 1, ' ms')}"
        )
        lines.append(
            f"    agree: {sw['agree']}; ratio float {_fmt(sw['ratio_float'], 1, 'x')}, "
            f"batch {_fmt(sw['ratio_batch'], 1, 'x')}"
        )
    lines.append("")
    it = res["interaction"]
    lines.append(f"4. Interaction ({it.get('lesson', '?')}, {it.get('clients_kind', '')})")
    if "skipped" in it or "error" in it:
        lines.append(f"  {it.get('skipped') or it.get('error')}")
    if "idle_cpu_cores" in it:
        lines.append(f"  idle server CPU: {it['idle_cpu_cores']:.3f} cores")
    for n in ("1", "10", "30"):
        c = it.get(n)
        if not isinstance(c, dict):
            continue
        if "error" in c:
            lines.append(f"  {n:>2} clients: {c['error']}")
            continue
        lines.append(
            f"  {n:>2} clients: {_fmt(c['fps_per_client'], 1, ' fps')} per client; server "
            f"{c['server_cpu_cores']:.2f} cores ({c['server_cpu_per_client']:.3f}/client), "
            f"steady after {c.get('settled_after_s', math.nan):.0f} s"
        )
        lines.append(
            f"      change -> scene sent ms: p50 {c['change_to_scene_sent_ms'].get('median', math.nan):.2f}"
            f" p95 {c['change_to_scene_sent_ms'].get('p95', math.nan):.2f}"
            f" p99 {c['change_to_scene_sent_ms'].get('p99', math.nan):.2f}"
            f" ({c['changes_answered']}/{c['changes_sent']}); received p50 "
            f"{c['change_to_scene_received_ms'].get('median', math.nan):.2f}"
        )
    fo = it.get("followers")
    if isinstance(fo, dict):
        if "error" in fo:
            lines.append(f"  followers: {fo['error']}")
        elif "fps_per_client" in fo:
            lines.append(
                f"  {fo['clients']} tabs following the class (network mode, through the relay): "
                f"{_fmt(fo['fps_per_client'], 1, ' fps')} per client, max gap "
                f"{fo['max_gap_s']:.2f} s; server {fo['server_cpu_cores']:.2f} cores "
                f"({fo['server_cpu_per_client']:.4f}/client, "
                f"{fo['server_us_per_relayed_window']:.0f} µs per relayed window)"
            )
    ss = it.get("server_side")
    if isinstance(ss, dict):
        if "error" in ss:
            lines.append(f"  server-side: {ss['error']}")
        else:
            lines.append(
                f"  server-side, 1 client ({ss['lesson']}, lab in this process): change -> "
                f"scene sent ms p50 {ss['server_side_ms'].get('median', math.nan):.2f} "
                f"p95 {ss['server_side_ms'].get('p95', math.nan):.2f} "
                f"p99 {ss['server_side_ms'].get('p99', math.nan):.2f}; inbound hop p50 "
                f"{ss['inbound_hop_ms'].get('median', math.nan):.2f} "
                f"({ss['changes_answered']}/{ss['changes_sent']})"
            )
    lines.append("")
    st = res["startup"]
    lines.append("5. Start-up (python serve.py)")
    if "error" in st or "skipped" in st:
        lines.append(f"  {st.get('error') or st.get('skipped')}")
    else:
        lines.append(f"  index answers:        {_fmt(st['index_s'], 1, ' s')}")
        lines.append(f"  first viewer answers: {_fmt(st['first_viewer_s'], 1, ' s')}")
    lines.append("")
    lines.append("Targets")
    for row in res["targets"]:
        mark = {True: "met", False: "MISSED", None: "-"}[row["met"]]
        lines.append(f"  {row['target']:<42} {row['measured']:<34} goal {row['goal']:<18} {mark}")
    return "\n".join(lines)


def _blas_info() -> str:
    try:
        # optional and without type stubs: imported by name
        threadpool_info = importlib.import_module("threadpoolctl").threadpool_info
        return "; ".join(
            f"{i.get('internal_api')} {i.get('architecture', '')}" for i in threadpool_info()
        )
    except Exception:
        return "unknown"


def run(quick: bool = False, sections: tuple[str, ...] | None = None, tiny: bool = False) -> dict:
    """Run the benchmark; ``sections`` limits which parts run (default all).

    ``tiny`` shrinks every run to a few steps (for the smoke test; the numbers mean nothing).
    """
    want = set(SECTIONS if sections is None else sections)
    t_all = time.perf_counter()
    reps = 1 if tiny else 3 if quick else 7
    res: dict[str, Any] = {
        "meta": {
            "mode": "quick" if quick else "full",
            "machine": f"{os.cpu_count()} cores, {_platform.processor() or _platform.machine()}",
            "python": sys.version.split()[0],
            "numpy": np.__version__,
            "blas": _blas_info(),
            "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "load_average_1min_at_start": os.getloadavg()[0],
        }
    }
    n_steps = 20 if tiny else round(HORIZON / DT)
    res["physics"] = physics(reps, n_steps) if "physics" in want else {}
    if "physics" in want:
        res["physics"]["platform_live"] = platform_live(
            1 if tiny else 2 if quick else 5, 0.5 if tiny else 10.0
        )
    les_reps, les_s = (1, 0.1) if tiny else (2, 5.0) if quick else (5, 20.0)
    res["lessons"] = lessons_rtf(les_reps, les_s) if "lessons" in want else {}
    res["batches"] = batches(quick, tiny) if "batches" in want else {}
    peer_reps, peer_t = (1, 0.5) if tiny else (3 if quick else 9, HORIZON)
    res["peer"] = peer(peer_reps, peer_t) if "peer" in want else {"skipped": "not run"}
    if "interaction" in want:
        try:
            res["interaction"] = interaction(
                (1, 10) if quick else (1, 10, 30), 2.0 if quick else 5.0, 15 if quick else 60
            )
        except Exception as exc:
            res["interaction"] = {"error": f"{type(exc).__name__}: {exc}"}
        try:
            res["interaction"]["server_side"] = server_side_latency(20 if quick else 60)
        except Exception as exc:
            res["interaction"]["server_side"] = {"error": f"{type(exc).__name__}: {exc}"}
        try:
            res["interaction"]["followers"] = followers(20 if quick else 60, 2.0 if quick else 5.0)
        except Exception as exc:
            res["interaction"]["followers"] = {"error": f"{type(exc).__name__}: {exc}"}
    else:
        res["interaction"] = {"skipped": "not run"}
    if "startup" in want:
        try:
            res["startup"] = startup(1 if quick else 3)
        except Exception as exc:
            res["startup"] = {"error": f"{type(exc).__name__}: {exc}"}
    else:
        res["startup"] = {"skipped": "not run"}
    res["targets"] = targets(res)
    res["meta"]["wall_s"] = time.perf_counter() - t_all
    res["meta"]["load_average_1min_at_end"] = os.getloadavg()[0]
    return res


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="wmr-lab bench", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a ~30 s version (fewer repeats)")
    parser.add_argument("--json", default="bench.json", help="where to write the JSON results")
    parser.add_argument(
        "--only", default=None, help=f"comma-separated sections of {','.join(SECTIONS[1:7])}"
    )
    args = parser.parse_args(argv)
    sections = tuple(args.only.split(",")) if args.only else None
    res = run(args.quick, sections)
    print(format_report(res))
    print(f"\n(total {res['meta']['wall_s']:.0f} s; JSON written to {args.json})")
    Path(args.json).write_text(json.dumps(res, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
