"""Soak: synthetic websocket clients connect and disconnect in waves while others stay.

Runs :func:`wmr_lab.tools.soak.run_soak` (the same code as ``python -m wmr_lab.tools.soak``) against an
in-process lab. Default: 3 long-lived clients and 200 more in waves of 20; scale with
``WMR_SOAK_CLIENTS``. Asserted: every wave client got a session, sessions back to the
long-lived ones exactly (in the lab, in viser and as live objects), threads back within viser's
bounded worker pool, every long-lived client kept receiving frames in every wave and its
simulation kept advancing. Timing (frame gaps, frame rate) and memory are printed, not asserted:
the machine may be shared. Run alone with ``pytest -m soak``.
"""

from __future__ import annotations

import os

import pytest

from wmr_lab.tools.soak import run_soak

CLIENTS = int(os.environ.get("WMR_SOAK_CLIENTS", "200"))
WAVE = 20
LONG_LIVED = 3
VISER_POOL = 32  # viser's callback ThreadPoolExecutor(max_workers=32), grows lazily


@pytest.mark.soak
def test_soak_clients_come_and_go_without_leaks(capsys: pytest.CaptureFixture[str]) -> None:
    report = run_soak(clients=CLIENTS, wave=WAVE, long_lived=LONG_LIVED)
    with capsys.disabled():
        print("\n" + report.summary())
    assert report.failures == []
    assert report.connected_total == CLIENTS
    # no session leak: back to the long-lived ones, everywhere
    assert report.sessions_after == LONG_LIVED
    assert report.viser_clients_after == LONG_LIVED
    assert report.session_objects_after == LONG_LIVED
    # threads: only viser's bounded worker pool may have grown since the baseline
    base = dict(report.thread_names_baseline)
    after = dict(report.thread_names_after)
    pool_base = base.pop("ThreadPoolExecutor", 0)
    pool_after = after.pop("ThreadPoolExecutor", 0)
    assert after == base, (base, after)
    assert pool_after <= VISER_POOL, pool_after
    assert report.threads_after <= report.threads_baseline + (VISER_POOL - pool_base)
    # the long-lived clients never stopped: frames in every wave, simulation advancing
    assert all(n > 0 for n in report.frames_per_wave_min), report.frames_per_wave_min
    assert report.sim_advanced
