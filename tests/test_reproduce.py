"""Tests for the reproduction of slides 22-24 (wmr_lab.physics.reproduce)."""

from __future__ import annotations

import json

import pytest

from wmr_lab.physics import reproduce
from wmr_lab.physics.reproduce import ASSUMPTIONS, MU_PEAKS, main

PROGRESS: list[tuple[float, str]] = []  # what run() reported while the fixture ran it


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    path = tmp_path_factory.mktemp("rep") / "reproduce.json"
    original = reproduce.run
    reproduce.run = lambda progress=None: original(lambda f, name: PROGRESS.append((f, name)))
    try:
        assert main(["--json", str(path)]) == 0
    finally:
        reproduce.run = original
    return json.loads(path.read_text(encoding="utf-8"))


def test_run_reports_progress_after_each_case(results):
    """The live lab's Paper figures task shows this progress: one report per case, in order."""
    names = [c["name"] for c in results["cases"]]
    assert [name for _, name in PROGRESS] == names
    fractions = [f for f, _ in PROGRESS]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and fractions[0] > 0.0


def _by(results):
    return {c["name"]: c for c in results["cases"]}


def test_json_has_every_case_and_the_assumptions(results):
    by = _by(results)
    for mu in MU_PEAKS:
        for name in (
            f"pid_line_mu{mu}",
            f"model_based_circle_mu{mu}",
            f"model_based_line_mu{mu}",
            f"pid_circle_mu{mu}",
            f"model_based_circle_rest_mu{mu}",
        ):
            c = by[name]
            for key in ("max_error_x", "max_error_y", "max_error_radial", "mu_peak", "start"):
                assert key in c
            assert c["mu_peak"] == mu
    for key in ("line", "circle", "start", "curve_shape", "normal_load", "integration"):
        assert key in results["assumptions"] and results["assumptions"][key] == ASSUMPTIONS[key]
    assert results["paper"]["pid_line"]["x"] == 0.5
    assert results["paper"]["model_based_circle"]["radial"] == 1.7
    assert set(results["traction_limit"]) == {str(mu) for mu in MU_PEAKS}


def test_model_based_beats_pid_on_the_same_trajectory(results):
    by = _by(results)
    for mu in MU_PEAKS:
        assert (
            by[f"model_based_line_mu{mu}"]["max_error_x"]
            < 0.1 * by[f"pid_line_mu{mu}"]["max_error_x"]
        )
    # on the circle wherever the demand v^2/R is inside the traction limit
    for mu in MU_PEAKS:
        if results["traction_limit"][str(mu)]["predicted"] == "tracked":
            mb, pid = by[f"model_based_circle_mu{mu}"], by[f"pid_circle_mu{mu}"]
            assert mb["max_error_radial"] < 0.01 * pid["max_error_radial"]
            assert mb["max_error_x"] < 0.01 * pid["max_error_x"]


def test_tracking_degrades_as_mu_peak_falls(results):
    by = _by(results)
    for family, key in (
        ("pid_line", "max_error_x"),
        ("model_based_line", "max_error_x"),
        ("model_based_circle", "max_error_radial"),
        ("pid_circle", "max_error_radial"),
    ):
        errs = [by[f"{family}_mu{mu}"][key] for mu in MU_PEAKS]  # mu falling
        assert errs[0] <= errs[1] <= errs[2], (family, errs)
    circle = [by[f"model_based_circle_mu{mu}"] for mu in MU_PEAKS]
    assert not circle[0]["lost"] and circle[2]["lost"]
    assert circle[2]["max_error_radial"] > 1.0  # the circle is lost at 0.08, as in the paper


def test_traction_limit_and_its_checks(results):
    for mu in MU_PEAKS:
        t = results["traction_limit"][str(mu)]
        assert t["a_max_over_mu_g"] == pytest.approx(0.5, rel=1e-9)
        assert t["checks"]["0.95_vmax"]["lost"] is False
        assert t["checks"]["1.05_vmax"]["lost"] is True


def test_line_y_error_is_zero_by_mirror_symmetry(results):
    by = _by(results)
    for mu in MU_PEAKS:
        assert by[f"pid_line_mu{mu}"]["max_error_y"] < 1e-9
    assert by["pid_line_Iw2_plus10pct_mu0.8"]["max_error_y"] > 1e-3  # broken symmetry


def test_damping_reported(results):
    assert results["damping"]["x"]["zeta"] == pytest.approx(0.0535, abs=1e-4)
    assert results["damping"]["model_based_zeta"] == pytest.approx(1.0)


def test_table_printed(results, capsys):
    # the fixture already ran main(); run the formatter on the stored results
    from wmr_lab.physics.reproduce import format_table

    text = format_table(results)
    assert "pid_line_mu0.8" in text and "traction limit" in text and "paper" in text


def test_pid_line_ramps_then_holds_as_the_lecture_says(results):
    """The lecture's ramp "stays at the same place": x_d = 0.1 t up to 4 m, then held. Linear
    theory (the PID barely slips): e = g(t) - g(t - 40 s), g the third-order ramp response."""
    import numpy as np

    from wmr_lab.physics.control import pid_ramp_error_linear

    assert "holds" in ASSUMPTIONS["line"] and "stay at the same place" in ASSUMPTIONS["line"]
    c = _by(results)["pid_line_mu0.8"]
    assert c["ramp_stop_s"] == pytest.approx(40.0) and c["t_end"] >= 55.0
    t = np.linspace(0.0, 60.0, 60001)
    g = pid_ramp_error_linear(t, 0.1, 350.0)
    e = g - np.where(t >= 40.0, pid_ramp_error_linear(np.maximum(t - 40.0, 0.0), 0.1, 350.0), 0)
    assert c["max_error_x_during_ramp"] == pytest.approx(np.abs(g[t <= 40.0]).max(), rel=5e-3)
    assert c["max_error_x"] == pytest.approx(np.abs(e).max(), rel=5e-3)  # 0.652 m
    assert c["t_max_error_x"] == pytest.approx(t[np.argmax(np.abs(e))], abs=0.1)  # after the stop
    assert f"{c['max_error_x']:.3f} m" in results["notes"][0]


def test_circle_from_rest_note_is_what_the_runs_show(results):
    """The start asks Kv v = 7.7 m/s^2, above every a_max; at 0.8 the slip passes the peak only
    for a moment (the circle is tracked), on the slippery surfaces the wheels spin for good."""
    by = _by(results)
    kv_v = 2 * 15**0.5 * reproduce.CIRCLE_SPEED
    for mu in MU_PEAKS:
        assert kv_v > results["traction_limit"][str(mu)]["a_max"]
    fast = by["model_based_circle_rest_mu0.8"]
    assert not fast["lost"] and 0.17 < fast["max_abs_slip"] < 1.0
    assert fast["max_error_radial"] < 0.05
    assert (
        by["model_based_circle_rest_mu0.2"]["lost"] and by["model_based_circle_rest_mu0.08"]["lost"]
    )
    note = results["notes"][-1]
    assert "mu 0.8: tracked" in note and "mu 0.2: lost" in note and "more than every a_max" in note


def test_markdown_table(results):
    """The live lab's Paper figures task shows this table."""
    from wmr_lab.physics.reproduce import format_markdown

    md = format_markdown(results)
    rows = [ln for ln in md.splitlines() if ln.startswith(("| PID line", "| MB circle"))]
    assert len(rows) == 6
    line = _by(results)["pid_line_mu0.8"]
    assert "x ≈ 0.5, y ≈ 0.2" in rows[0] and f"| {line['max_error_x']:.3g} |" in rows[0]
    assert "(lost)" in rows[5] and "radial ≈ 1.7" in rows[5] and "(lost)" not in rows[3]
    assert f"- circle: {ASSUMPTIONS['circle']}" in md and "nothing cached" in md
    assert "stays at the same place" in md and "at 0.95 v_max held, at 1.05 v_max lost" in md
