"""Every demo runs headless; every lesson has one; demos run over HTTP on the class session."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

from wmr_lab.cli import main
from wmr_lab.lab import demo as demos
from wmr_lab.lab import registry
from wmr_lab.serve.web import create_app

DEMOS = demos.registered()


def test_every_lesson_has_a_demo() -> None:
    covered = {m.LESSON for m in DEMOS.values()}
    missing = set(registry.lesson_ids()) - covered
    assert not missing, f"lessons without a demo in lessons/demos/: {sorted(missing)}"


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_demo_runs_headless(name: str) -> None:
    run, demo = demos.run_headless(DEMOS[name])
    assert run.t > 0, "a demo should play some simulated time"
    assert any(line.startswith("caption:") for line in demo.log)
    assert run.error is None
    for key, value in run.readouts().items():
        assert value is None or isinstance(value, str) or value == value, key


def test_cli_demo_headless(capsys) -> None:
    name = sorted(DEMOS)[0]
    assert main(["demo", name, "--headless"]) == 0
    assert "demo finished" in capsys.readouterr().out
    assert main(["demo", "no/such/file.py", "--headless"]) == 2


def test_http_demo_start_step_stop() -> None:
    name = "icr-tour"
    with TestClient(create_app(None)) as client:
        listed = {d["name"] for d in client.get("/api/demos").json()}
        assert name in listed
        assert client.post("/api/demos/../../etc/passwd/start").status_code == 404
        assert client.post("/api/demos/nope/start").status_code == 404
        client.put("/api/lessons/icr/speed", json={"speed": 20.0})
        r = client.post(f"/api/demos/{name}/start")
        assert r.status_code == 200 and r.json()["state"] == "running"
        assert client.post(f"/api/demos/{name}/start").status_code == 409
        deadline = time.monotonic() + 10
        while "wait_next" not in client.get(f"/api/demos/{name}").json()["log"]:
            assert time.monotonic() < deadline, "demo never reached its first wait_next"
            time.sleep(0.05)
        state = client.get("/api/lessons/icr/state").json()
        assert state["presenter"] is True and "ICR" in state["caption"]
        assert client.get("/api/lessons/icr/params").json()["vehicle"] == "bicycle"
        client.post(f"/api/demos/{name}/step")
        deadline = time.monotonic() + 10
        while client.get(f"/api/demos/{name}").json()["log"].count("wait_next") < 2:
            assert time.monotonic() < deadline, "demo did not continue after step"
            time.sleep(0.05)
        steer = client.get("/api/lessons/icr/params").json()["steer"]
        assert steer == pytest.approx(0.7853981633974483)  # the ramp reached 45°
        assert client.post(f"/api/demos/{name}/stop").json()["state"] == "stopped"
