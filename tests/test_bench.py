"""Smoke test of the benchmark (wmr_lab.tools.bench) at tiny sizes: no timing is asserted."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import msgspec.msgpack
import numpy as np
import zstandard

from wmr_lab.physics import kinematics as kin
from wmr_lab.tools import bench, client


def _euler_reference(v: float, gamma: float, wheelbase: float, n: int, dt: float) -> np.ndarray:
    """Explicit Euler of x' = v cos th, y' = v sin th, th' = v tan(gamma) / L (the toolbox's
    Bicycle equations, written out here independently of both codes)."""
    x = y = th = 0.0
    w = v * math.tan(gamma) / wheelbase
    for _ in range(n):
        x, y, th = x + dt * v * math.cos(th), y + dt * v * math.sin(th), th + dt * w
    return np.array([x, y, th])


def test_project_bicycle_run_is_the_toolbox_euler_scheme() -> None:
    for v, gamma, wb in [(1.5, 0.35, 1.2), (0.7, -0.42, 1.9)]:
        out = bench.project_bicycle_run(v, gamma, wb, horizon=0.5)
        np.testing.assert_allclose(out, _euler_reference(v, gamma, wb, 50, 0.01), atol=1e-12)


def test_sweep_batch_agrees_with_float_runs() -> None:
    params = bench.sweep_params(4)
    batch = bench._sweep_batch(params, 0.3)
    floats = np.array([bench.project_bicycle_run(*p, horizon=0.3) for p in params])
    np.testing.assert_allclose(batch, floats, atol=1e-13)


def test_bicycle_lesson_run_rk4_is_close_to_the_exact_arc() -> None:
    # RK4 of the bicycle with phi held vs the exact circular arc (car_step): O(dt^4)
    s = bench.bicycle_lesson_run(100, 0.01)
    exact = kin.car_step((0.0, 0.0, 0.0), bench.BIKE_V, bench.BIKE_GAMMA, bench.BIKE_L, 1.0)
    np.testing.assert_allclose(s[:3], exact, atol=1e-9)


def test_camera_message_has_viser_fields() -> None:
    from viser import _messages

    fields = {f.name for f in dataclasses.fields(_messages.ViewerCameraMessage)}
    msg = client.camera_message()
    assert msg["type"] == "ViewerCameraMessage"
    assert fields <= set(msg) and set(msg) - {"type"} <= fields


def test_decode_window_reads_viser_frames() -> None:
    inner = msgspec.msgpack.encode(
        {
            "messages": [
                {"type": "SetPositionMessage", "name": "/robot", "position": [1.0, 2.0, 0.0]},
                {"type": "GuiUpdateMessage", "uuid": "u1", "updates": {"value": 3}},
            ],
            "timestampSec": 12.5,
            "binaryBufferLengths": [],
        }
    )
    comp = zstandard.ZstdCompressor(level=1).compress(inner)
    frame = len(inner).to_bytes(8, "little") + len(comp).to_bytes(8, "little") + comp
    win = client.decode_window(frame)
    assert win["timestampSec"] == 12.5
    kinds = [client.is_scene(m) for m in win["messages"]]
    assert kinds == [True, False]


def test_client_indexes_gui_and_times_scene_windows() -> None:
    c = client.SyntheticClient("ws://127.0.0.1:1/", decode=True, keep_messages=False)
    slider = {"type": "GuiSliderMessage", "props": {"label": "v", "min": 0.0, "max": 2.0}}
    c._on_window({"messages": [{**slider, "uuid": "s1"}, {**slider, "uuid": "s2"}]}, 1.0)
    assert c.gui_uuid("GuiSliderMessage", "v") == "s1"  # the first one, as a browser builds it
    assert c.gui_uuid("GuiButtonGroupMessage", "v") is None
    assert c.stamps == [] and c.messages == [] and not c.scene_event.is_set()
    scene = {"type": "SetPositionMessage", "name": "/robot", "position": [1.0, 2.0, 0.0]}
    c._on_window({"messages": [scene], "timestampSec": 3.0}, 4.0)
    assert c.stamps == [(3.0, 4.0)] and c.scene_windows == [4.0] and c.scene_event.is_set()


def test_stats_percentiles() -> None:
    st = bench.stats([float(i) for i in range(1, 101)])
    assert st["n"] == 100 and st["median"] == 50.5 and st["min"] == 1.0 and st["max"] == 100.0
    assert 94.0 < st["p95"] < 96.5 and st["p5"] < st["median"] < st["p99"]


def test_tiny_run_has_every_section_and_agrees(tmp_path: Path) -> None:
    res = bench.run(tiny=True, sections=("physics", "lessons", "batches", "peer"))
    assert set(bench.SECTIONS) <= set(res)
    for name in bench.MODELS:
        st = res["physics"][name]["steps_per_s"]
        assert st["n"] == 1 and st["median"] > 0
    live = res["physics"]["platform_live"]
    assert live["stable"] and math.isfinite(live["position_error_rel"])
    assert res["lessons"] and all("rtf" in v for v in res["lessons"].values())
    bb = res["batches"]["bicycle rk4 (bicycle_step_batch)"]
    assert set(bb) == {"1", "100", "10000"}
    pe = res["peer"]
    if bench.rtb_available() is None:
        assert pe["agree"] and pe["max_abs_difference"] < 1e-9
        assert pe["sweep10"]["agree"]
        np.testing.assert_allclose(
            pe["final_state_toolbox"], pe["final_state_project"], rtol=0, atol=1e-9
        )
    else:  # without the optional toolbox the section says why it did not run
        assert "roboticstoolbox-python" in pe["skipped"]
    assert res["interaction"] == {"skipped": "not run"}
    text = bench.format_report(res)
    assert "Targets" in text and "1. Physics" in text
    path = tmp_path / "b.json"
    path.write_text(json.dumps(res, default=float))
    assert set(json.loads(path.read_text())) == set(res)


def test_server_side_latency_pairs_every_change_with_its_window() -> None:
    res = bench.server_side_latency(6)
    assert res["changes_answered"] == 6, res
    ss, hop, e2e = res["server_side_ms"], res["inbound_hop_ms"], res["end_to_end_sent_ms"]
    assert ss["n"] == hop["n"] == e2e["n"] == 6
    # the two parts add up to the end-to-end time of the same changes, and both are positive
    assert 0 < ss["min"] and 0 < hop["min"]
    assert abs((ss["median"] + hop["median"]) - e2e["median"]) < 0.5 * e2e["median"]
    assert ss["max"] < 2000  # an answer came within the probe's 2 s timeout
