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
