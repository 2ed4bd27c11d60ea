"""Soak test of the live lab: many synthetic websocket clients against one in-process Lab.

    python -m wmr_lab.tools.soak [--clients 200] [--wave 20] [--long-lived 3] [--lesson ID]
                           [--json PATH]

Starts a :class:`wmr_lab.serve.live.Lab` for one lesson on a free loopback port, connects
``long_lived`` synthetic clients that stay for the whole run, then connects and disconnects
``clients`` more in waves of ``wave`` (half of each wave closes cleanly, half drops its TCP
connection the way a killed tab does). It prints the measured figures: clients connected,
resident memory and thread count at baseline and after the disconnects settled, sessions
leaked, and for the long-lived clients the largest gap between two frames and the frame rate.

A synthetic client (:class:`wmr_lab.tools.client.SyntheticClient`) speaks viser 1.1.1's
protocol: it sends the camera message a browser sends and records the frames it gets.

Timing figures are measurements to report, not pass/fail limits (the machine may be shared).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import gc
import importlib
import json
import os
import sys
import threading
import time
import warnings
from dataclasses import asdict, dataclass
from typing import Any

from wmr_lab.tools.client import SyntheticClient, run_coroutine, wait_until
from wmr_lab.tools.served import serve_lab, source_for

# --------------------------------------------------------------------------- measurements


def rss_bytes() -> int:
    """Resident memory of this process now (``/proc/self/status`` VmRSS; psutil elsewhere)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:  # optional and without type stubs: imported by name
        psutil = importlib.import_module("psutil")
        return int(psutil.Process().memory_info().rss)
    except ImportError:  # pragma: no cover - neither /proc nor psutil
        return 0


def thread_names() -> dict[str, int]:
    """Live threads counted by name with trailing numbers stripped (pools show as one name)."""
    return dict(collections.Counter(t.name.rstrip("0123456789_-") for t in threading.enumerate()))


def live_sessions(lab: Any = None) -> int:
    """Session objects of ``lab`` (any lab if None) still alive in the process, after a full
    collection (other labs in the same process, e.g. a test suite's, are not counted).

    Counted through ``Session.alive`` (a WeakSet), not ``gc.get_objects()``: walking every
    object from this thread while viser's thread builds a tuple from a generator can hand out
    that half-built tuple, and CPython then fails the build with "SystemError: bad argument
    to internal function", killing that client's connection (seen once in a soak run).
    """
    from wmr_lab.serve.live import Session

    gc.collect()
    return sum(1 for o in list(Session.alive) if lab is None or o.lab is lab)


@dataclass
class SoakReport:
    lesson: str
    long_lived: int
    clients: int
    wave: int
    waves: int
    connected_total: int  # sessions the lab opened for the wave clients (should be = clients)
    seconds: float
    rss_start_mb: float
    rss_baseline_mb: float
    rss_peak_mb: float
    rss_after_mb: float
    threads_start: int
    threads_baseline: int
    threads_peak: int
    threads_after: int
    thread_names_baseline: dict[str, int]
    thread_names_after: dict[str, int]  # live threads by name (numbers stripped)
    rss_per_wave_mb: list[float]  # RSS after each wave's disconnects settled
    threads_per_wave: list[int]
    sessions_after: int  # lab.sessions once the waves have gone (should be long_lived)
    session_objects_after: int  # Session objects alive (should be long_lived)
    viser_clients_after: int  # clients viser still lists (should be long_lived)
    max_gap_s: list[float]  # per long-lived client, during the waves
    frames_per_s: list[float]  # per long-lived client, during the waves
    frames_per_wave_min: list[int]  # per long-lived client: fewest frames it got in one wave
    sim_advanced: bool  # every long-lived session's simulated time advanced during the waves
    sim_frame_ms_mean: float  # the sim loop's time per frame (all sessions)
    sim_frame_ms_max: float
    closed_connection_warnings: int  # viser warnings: a frame drawn for a tab that just left
    failures: list[str]

    def summary(self) -> str:
        mg = ", ".join(f"{g:.3f}" for g in self.max_gap_s)
        fps = ", ".join(f"{f:.1f}" for f in self.frames_per_s)
        return "\n".join(
            [
                f"lesson {self.lesson}: {self.long_lived} long-lived clients, {self.clients} more "
                f"in {self.waves} waves of {self.wave} ({self.connected_total} sessions opened), "
                f"{self.seconds:.1f} s",
                f"memory (RSS): start {self.rss_start_mb:.1f} MB, baseline "
                f"{self.rss_baseline_mb:.1f} MB, peak {self.rss_peak_mb:.1f} MB, after "
                f"{self.rss_after_mb:.1f} MB ({self.rss_after_mb - self.rss_baseline_mb:+.1f} MB)",
                f"threads: start {self.threads_start}, baseline {self.threads_baseline}, peak "
                f"{self.threads_peak}, after {self.threads_after} {self.thread_names_after}",
                "per wave: RSS ["
                + ", ".join(f"{m:.1f}" for m in self.rss_per_wave_mb)
                + "] MB, threads "
                + str(self.threads_per_wave),
                f"sessions after: lab {self.sessions_after}, Session objects "
                f"{self.session_objects_after}, viser clients {self.viser_clients_after} "
                f"(leaked: {self.sessions_after - self.long_lived})",
                f"long-lived clients: max gap between frames [{mg}] s; frames/s [{fps}]; "
                f"fewest frames in one wave {self.frames_per_wave_min}; "
                f"simulation advanced: {self.sim_advanced}",
                f"sim loop: {self.sim_frame_ms_mean:.2f} ms/frame mean, "
                f"{self.sim_frame_ms_max:.2f} ms max; 'closed connection' warnings from viser: "
                f"{self.closed_connection_warnings}",
                "failures: " + ("; ".join(self.failures) if self.failures else "none"),
            ]
        )


async def _soak(
    clients: int,
    wave: int,
    long_lived: int,
    lesson_id: str | None,
    hold: float,
    caught: list[warnings.WarningMessage],
) -> SoakReport:
    from wmr_lab.lab import registry

    lesson = registry.get(lesson_id) if lesson_id else registry.all_lessons()[0]
    failures: list[str] = []
    gc.collect()
    rss_start, threads_start = rss_bytes(), threading.active_count()
    served = serve_lab((lesson,))  # as serve.py serves it: the tabs go through the relay
    lab = served.lab
    server = lab.servers[lesson.id]
    url = served.ws_url(lesson.id)
    made = 0

    def tab() -> SyntheticClient:  # spread over loopback source addresses (the relay's cap)
        nonlocal made
        made += 1
        return SyntheticClient(url, source=source_for(made))

    peak_rss, peak_threads = rss_start, threads_start
    t_begin = time.perf_counter()

    def n_sessions() -> int:
        return len(lab.sessions)

    def sessions() -> list[Any]:
        with lab._sessions_lock:
            return list(lab.sessions.values())

    def sample() -> None:
        nonlocal peak_rss, peak_threads
        peak_rss = max(peak_rss, rss_bytes())
        peak_threads = max(peak_threads, threading.active_count())

    keep: list[SyntheticClient] = []
    try:
        for _ in range(long_lived):
            c = tab()
            await c.connect()
            keep.append(c)
        if not await wait_until(lambda: n_sessions() == long_lived, 60.0):
            failures.append(f"only {n_sessions()} of {long_lived} long-lived sessions opened")
        for s in sessions():
            s.run.play()

        async def one_wave(n: int) -> int:
            batch = [tab() for _ in range(n)]
            await asyncio.gather(*(c.connect() for c in batch))
            target = long_lived + n
            ok = await wait_until(lambda: n_sessions() >= target, 60.0)
            opened = n_sessions() - long_lived
            if not ok:
                failures.append(f"a wave opened {opened} of {n} sessions")
            sample()
            await asyncio.sleep(hold)
            sample()
            await asyncio.gather(*(c.close(abrupt=(i % 2 == 1)) for i, c in enumerate(batch)))
            if not await wait_until(lambda: n_sessions() == long_lived, 30.0):
                failures.append(f"{n_sessions() - long_lived} sessions left after a wave")
            return opened

        # warm-up wave: pools, caches and allocator arenas grow on first use
        await one_wave(min(wave, max(clients, 1)))
        await asyncio.sleep(0.5)
        gc.collect()
        rss_base, threads_base = rss_bytes(), threading.active_count()
        names_base = thread_names()
        t0 = time.perf_counter()
        sim_t0 = [s.run.t for s in sessions()]
        connected = 0
        per_wave: list[list[int]] = [[] for _ in keep]
        rss_waves: list[float] = []
        threads_waves: list[int] = []
        remaining = clients
        n_waves = 0
        while remaining > 0:
            n = min(wave, remaining)
            w0 = time.perf_counter()
            connected += await one_wave(n)
            w1 = time.perf_counter()
            for i, c in enumerate(keep):
                per_wave[i].append(c.frames_between(w0, w1))
            rss_waves.append(rss_bytes() / 2**20)
            threads_waves.append(threading.active_count())
            remaining -= n
            n_waves += 1
        t1 = time.perf_counter()
        sim_t1 = [s.run.t for s in sessions()]
        await asyncio.sleep(1.0)  # let disconnect callbacks and buffers settle
        gc.collect()
        rss_after, threads_after = rss_bytes(), threading.active_count()
        names_after = thread_names()
        sessions_after = n_sessions()
        objects_after = live_sessions(lab)
        viser_after = len(server.get_clients())
        frame_ms = [1e3 * f for f in lab.frame_times] or [0.0]
        for i, c in enumerate(keep):
            if c.closed_by_server:
                failures.append(f"long-lived client {i} was disconnected")
            if min(per_wave[i] or [0]) == 0:
                failures.append(f"long-lived client {i} got no frame during a wave")
        advanced = len(sim_t1) == len(sim_t0) and all(
            b > a for a, b in zip(sim_t0, sim_t1, strict=True)
        )
        return SoakReport(
            lesson=lesson.id,
            long_lived=long_lived,
            clients=clients,
            wave=wave,
            waves=n_waves,
            connected_total=connected,
            seconds=time.perf_counter() - t_begin,
            rss_start_mb=rss_start / 2**20,
            rss_baseline_mb=rss_base / 2**20,
            rss_peak_mb=max(peak_rss, rss_after) / 2**20,
            rss_after_mb=rss_after / 2**20,
            threads_start=threads_start,
            threads_baseline=threads_base,
            threads_peak=max(peak_threads, threads_after),
            threads_after=threads_after,
            thread_names_baseline=names_base,
            thread_names_after=names_after,
            rss_per_wave_mb=rss_waves,
            threads_per_wave=threads_waves,
            sessions_after=sessions_after,
            session_objects_after=objects_after,
            viser_clients_after=viser_after,
            max_gap_s=[c.max_gap(t0, t1) for c in keep],
            frames_per_s=[c.frames_between(t0, t1) / max(t1 - t0, 1e-9) for c in keep],
            frames_per_wave_min=[min(w or [0]) for w in per_wave],
            sim_advanced=advanced,
            sim_frame_ms_mean=sum(frame_ms) / len(frame_ms),
            sim_frame_ms_max=max(frame_ms),
            closed_connection_warnings=sum(
                1 for w in caught if "closed connection" in str(w.message)
            ),
            failures=failures,
        )
    finally:
        for c in keep:
            await c.close()
        served.stop()


def run_soak(
    clients: int = 200,
    wave: int = 20,
    long_lived: int = 3,
    lesson: str | None = None,
    hold: float = 0.3,
) -> SoakReport:
    """Run the soak (blocking) and return its measured figures."""
    if clients < 0 or wave < 1 or long_lived < 1:
        raise ValueError("clients must be >= 0, wave >= 1 and long_lived >= 1")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        return run_coroutine(_soak(clients, wave, long_lived, lesson, hold, caught))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m wmr_lab.tools.soak", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--clients", type=int, default=int(os.environ.get("WMR_SOAK_CLIENTS", 200)))
    ap.add_argument("--wave", type=int, default=20)
    ap.add_argument("--long-lived", type=int, default=3)
    ap.add_argument("--lesson", default=None, help="lesson id (default: the first lesson)")
    ap.add_argument("--hold", type=float, default=0.3, help="seconds each wave stays connected")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    report = run_soak(args.clients, args.wave, args.long_lived, args.lesson, args.hold)
    print(report.summary())
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(asdict(report), f, indent=2)
    return 0 if not report.failures else 1


if __name__ == "__main__":
    sys.exit(main())
