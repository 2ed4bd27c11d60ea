"""The instructors' API: headless Python sessions and the HTTP routes on class sessions."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wmr_lab
from wmr_lab.lab import registry
from wmr_lab.serve.web import create_app

LESSON_IDS = registry.lesson_ids()


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(None)) as c:
        yield c


def _finite_readouts(values: dict) -> None:
    for k, val in values.items():
        if isinstance(val, float):
            assert math.isfinite(val), k


# --- headless Python ---------------------------------------------------------------------


@pytest.mark.parametrize("lesson_id", LESSON_IDS)
def test_headless_params_at_limits(lesson_id: str) -> None:
    lesson = registry.get(lesson_id)
    for p in lesson.params:
        if p.kind == "float":
            values = [p.min, p.max]
        elif p.kind == "choice":
            values = list(p.choices)
        else:
            values = [True, False]
        for value in values:
            run = wmr_lab.open_lesson(lesson_id, **{p.name: value})
            assert run.params[p.name] == value
            run.advance(5 * lesson.dt)
            _finite_readouts(run.readouts())
            assert np.all(np.isfinite(run.state))


@pytest.mark.parametrize("lesson_id", LESSON_IDS)
def test_headless_bad_values_name_parameter_and_range(lesson_id: str) -> None:
    lesson = registry.get(lesson_id)
    run = wmr_lab.open_lesson(lesson_id)
    before = run.params
    with pytest.raises(ValueError, match="no parameter 'nope'"):
        run.set(nope=1.0)
    for p in lesson.params:
        if p.kind != "float":
            continue
        over = p.max + max(1.0, abs(p.max))
        with pytest.raises(ValueError) as err:
            run.set(**{p.name: over})
        msg = str(err.value)
        assert p.name in msg and f"{p.min:g}" in msg and f"{p.max:g}" in msg
        for bad in (math.nan, math.inf, "fast", None):
            with pytest.raises(ValueError, match=p.name):
                run.set(**{p.name: bad})
    assert run.params == before


def test_headless_trajectory_export_round_trip() -> None:
    run = wmr_lab.open_lesson("icr", steer=0.4, speed=1.3)
    run.advance(1.0)
    traj = run.trajectory()
    assert traj.t[-1] == pytest.approx(1.0)
    data = json.loads(run.to_json())
    assert data["params"]["steer"] == 0.4
    assert data["states"]["x"][-1] == pytest.approx(traj.state("x")[-1])
    csv_text = run.to_csv().splitlines()
    assert csv_text[0].startswith("t,")
    assert len(csv_text) == len(traj.t) + 1


# --- HTTP ----------------------------------------------------------------------------------


@pytest.mark.parametrize("lesson_id", LESSON_IDS)
def test_params_get_patch_and_all_or_none(client: TestClient, lesson_id: str) -> None:
    client.post(f"/api/lessons/{lesson_id}/reset")
    lesson = registry.get(lesson_id)
    floats = [p for p in lesson.params if p.kind == "float"]
    got = client.get(f"/api/lessons/{lesson_id}/params").json()
    assert got == {p.name: p.default for p in lesson.params}
    if not floats:
        return
    a = floats[0]
    good = a.min + 0.37 * (a.max - a.min)
    r = client.patch(f"/api/lessons/{lesson_id}/params", json={a.name: good})
    assert r.status_code == 200 and r.json()[a.name] == pytest.approx(good)
    # one bad value in the batch rejects the whole batch
    batch = {a.name: a.min, "definitely_not_a_param": 1.0}
    r = client.patch(f"/api/lessons/{lesson_id}/params", json=batch)
    assert r.status_code == 422
    assert "definitely_not_a_param" in r.json()["detail"]
    assert client.get(f"/api/lessons/{lesson_id}/params").json()[a.name] == pytest.approx(good)
    r = client.patch(f"/api/lessons/{lesson_id}/params", json={a.name: a.max * 10 + 10})
    assert r.status_code == 422
    assert a.name in r.json()["detail"] and f"{a.max:g}" in r.json()["detail"]
    r = client.patch(f"/api/lessons/{lesson_id}/params", json={a.name: "abc"})
    assert r.status_code == 422
    client.post(f"/api/lessons/{lesson_id}/reset")


def test_state_play_pause_speed_advance_reset(client: TestClient) -> None:
    lid = LESSON_IDS[0]
    st0 = client.post(f"/api/lessons/{lid}/reset").json()
    assert st0["t"] == 0 and st0["playing"] is False
    r = client.post(f"/api/lessons/{lid}/advance", json={"seconds": 0.5})
    assert r.status_code == 200 and r.json()["t"] == pytest.approx(0.5)
    assert client.put(f"/api/lessons/{lid}/speed", json={"speed": 2.5}).json()["speed"] == 2.5
    for bad in (0, -1, 1e9):
        assert client.put(f"/api/lessons/{lid}/speed", json={"speed": bad}).status_code == 422
    assert client.put(f"/api/lessons/{lid}/speed", json={"speed": "x"}).status_code == 422
    assert client.post(f"/api/lessons/{lid}/advance", json={"seconds": -1}).status_code == 422
    r = client.post(f"/api/lessons/{lid}/play")
    assert r.json()["playing"] is True
    t_play = r.json()["t"]
    deadline = time.monotonic() + 5.0
    while (
        client.get(f"/api/lessons/{lid}/state").json()["t"] <= t_play
        and time.monotonic() < deadline
    ):
        time.sleep(0.02)
    assert client.get(f"/api/lessons/{lid}/state").json()["t"] > t_play  # the loop steps it
    assert client.post(f"/api/lessons/{lid}/pause").json()["playing"] is False
    readouts = client.get(f"/api/lessons/{lid}/readouts").json()
    assert set(readouts) == {r.name for r in registry.get(lid).readout_specs}
    traj = client.get(f"/api/lessons/{lid}/trajectory").json()
    assert traj["lesson"] == lid and len(traj["t"]) >= 2
    csv = client.get(f"/api/lessons/{lid}/trajectory", params={"format": "csv"})
    assert csv.headers["content-type"].startswith("text/csv")
    assert client.get(f"/api/lessons/{lid}/trajectory", params={"format": "xml"}).status_code == 422
    st1 = client.post(f"/api/lessons/{lid}/reset").json()
    assert st1["t"] == 0 and st1["speed"] == 1.0 or st1["t"] == 0


def test_actions_caption_presenter_and_unknowns(client: TestClient) -> None:
    for lid in LESSON_IDS:
        for a in registry.get(lid).actions:
            r = client.post(f"/api/lessons/{lid}/actions/{a.name}")
            assert r.status_code == 200, r.text
        client.post(f"/api/lessons/{lid}/reset")
    lid = LESSON_IDS[0]
    assert client.post(f"/api/lessons/{lid}/actions/nope").status_code == 404
    assert client.get("/api/lessons/nope/params").status_code == 404
    r = client.put(f"/api/lessons/{lid}/caption", json={"text": "look at C"})
    assert r.json()["caption"] == "look at C"
    assert client.put(f"/api/lessons/{lid}/presenter", json={"on": True}).json()["presenter"]
    assert not client.put(f"/api/lessons/{lid}/presenter", json={"on": False}).json()["presenter"]
    assert client.put(f"/api/lessons/{lid}/presenter", json={"on": "maybe"}).status_code == 422


JSONISH = st.recursive(
    st.none()
    | st.booleans()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
    | st.integers(),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=6,
)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    lesson_index=st.integers(0, max(0, len(LESSON_IDS) - 1)),
    body=st.dictionaries(st.text(max_size=10), JSONISH, max_size=3) | JSONISH,
)
def test_random_patch_bodies_never_500_and_rejections_change_nothing(
    client: TestClient, lesson_index: int, body
) -> None:
    lid = LESSON_IDS[lesson_index]
    before = client.get(f"/api/lessons/{lid}/params").json()
    raw = json.dumps(body, allow_nan=True)
    r = client.patch(
        f"/api/lessons/{lid}/params", content=raw, headers={"content-type": "application/json"}
    )
    assert r.status_code < 500, r.text
    if r.status_code >= 400:
        assert client.get(f"/api/lessons/{lid}/params").json() == before
    else:
        client.patch(f"/api/lessons/{lid}/params", json=before)


def test_break_away_continues_from_the_class_state_then_runs_alone() -> None:
    cls = wmr_lab.open_lesson("icr", steer=0.4, speed=1.3)
    cls.advance(1.0)
    own = wmr_lab.open_lesson("icr")
    own.adopt(cls)
    assert own.params == cls.params and own.t == pytest.approx(1.0)
    np.testing.assert_array_equal(own.state, cls.state)
    assert len(own.trajectory().t) == 1  # a fresh recording from the adopted state
    frozen = cls.state.copy()
    own.advance(0.5)
    np.testing.assert_array_equal(cls.state, frozen)  # the class run is untouched
    assert own.t == pytest.approx(1.5)
    with pytest.raises(ValueError, match="cannot adopt"):
        own.adopt(wmr_lab.open_lesson("omni"))


def test_restart_and_reset_over_http_mean_what_the_viewer_buttons_mean() -> None:
    from fastapi.testclient import TestClient

    from wmr_lab.serve.web import create_app

    with TestClient(create_app(None)) as c:
        base = "/api/lessons/icr"
        c.patch(f"{base}/params", json={"steer": 0.3})
        c.put(f"{base}/speed", json={"speed": 3.0})
        c.post(f"{base}/advance", json={"seconds": 1.0})
        s = c.post(f"{base}/restart").json()
        assert s["t"] == 0.0 and s["playing"] is True and s["speed"] == 3.0
        assert c.get(f"{base}/params").json()["steer"] == 0.3
        s = c.post(f"{base}/reset").json()
        assert s["t"] == 0.0 and s["playing"] is False and s["speed"] == 1.0
        assert abs(c.get(f"{base}/params").json()["steer"] - 0.3490658503988659) < 1e-12


def test_a_next_pressed_before_a_fresh_wait_does_not_skip_a_step(client: TestClient) -> None:
    """``POST /next`` while no demo waits used to stay set, and the demo's next wait returned
    at once (a skipped step). A demo's first poll of a step says ``fresh``: it forgets that
    Next; a plain wait (a script's re-poll) still sees a Next that came in between."""
    base = "/api/lessons/icr"
    assert client.post(f"{base}/next").status_code == 200
    fresh = client.post(f"{base}/next/wait", json={"timeout": 0.2, "fresh": True})
    assert fresh.status_code == 200 and fresh.json() == {"next": False}
    assert client.post(f"{base}/next").status_code == 200
    again = client.post(f"{base}/next/wait", json={"timeout": 0.2})
    assert again.json() == {"next": True}
    assert client.post(f"{base}/next/wait", json={"timeout": 0.1}).json() == {"next": False}
    bad = client.post(f"{base}/next/wait", json={"timeout": 0.1, "fresh": "maybe"})
    assert bad.status_code == 422 and "fresh" in bad.text
