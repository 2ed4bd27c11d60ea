"""Shared test helpers and the CI rule "no skipped test".

With ``CI=true`` in the environment a run that skipped anything fails (exit status 1), so a
missing browser or an empty lesson registry cannot pass CI silently.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from wmr_lab.tools.ports import free_port, free_port_block, port_bindable

# CI runs a fixed set of property-based examples (a run never fails on a lucky draw that the
# previous run did not see) with no per-example deadline (shared machines are noisy). Locally
# hypothesis draws fresh examples every run, which is where new defects get found.
settings.register_profile(
    "ci", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
if os.environ.get("CI", "").strip().lower() == "true":
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parent.parent


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() == "true"


@pytest.fixture(scope="session")
def ports() -> SimpleNamespace:
    """The port helpers as a fixture (test modules cannot safely ``import conftest``: the
    browser tests' own conftest.py shadows the module name)."""
    return SimpleNamespace(free=free_port, block=free_port_block, bindable=port_bindable)


# --- the one fake scene/GUI/client ---------------------------------------------------------
class FakeHandle:
    """A scene/GUI handle stand-in: accepts attribute assignment, validates the values."""

    def __init__(self, recorder: Recorder, kind: str, name: str | None) -> None:
        object.__setattr__(self, "_recorder", recorder)
        object.__setattr__(self, "_kind", kind)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", {})

    def __setattr__(self, attr: str, value: Any) -> None:
        where = f"{self._kind}({self._name!r}).{attr}"
        if attr in ("position", "wxyz"):
            arr = np.asarray(value, dtype=float)
            assert arr.shape == ((3,) if attr == "position" else (4,)), f"{where}: {arr.shape}"
            assert np.all(np.isfinite(arr)), f"{where} not finite: {value!r}"
            if attr == "wxyz":
                assert abs(np.linalg.norm(arr) - 1.0) < 1e-6, f"{where} not a unit quaternion"
        elif attr == "points":
            arr = np.asarray(value, dtype=float)
            assert np.all(np.isfinite(arr)), f"{where} not finite"
            if self._kind in ("add_line_segments", "add_arrows"):
                assert arr.ndim == 3 and arr.shape[1:] == (2, 3), f"{where}: {arr.shape}"
            assert arr.size <= 3 * 200_000, f"{where}: unbounded size {arr.shape}"
        elif attr == "data":
            assert isinstance(value, tuple | list) and len(value) >= 2, f"{where}: {value!r}"
            arrays = [np.asarray(a, dtype=float) for a in value]
            lengths = {a.shape for a in arrays}
            assert len(lengths) == 1, f"{where}: unequal series lengths {lengths}"
            assert arrays[0].ndim == 1 and len(arrays[0]) >= 2, f"{where}: fewer than 2 points"
            assert len(arrays[0]) <= 20_000, f"{where}: unbounded plot size"
        elif attr == "visible":
            assert isinstance(value, bool | np.bool_), f"{where}: {value!r} is not a bool"
        elif attr in ("text", "content"):
            assert isinstance(value, str), f"{where}: {value!r} is not a str"
        self._recorder.assignments += 1
        self._values[attr] = value

    def __getattr__(self, attr: str) -> Any:
        values = object.__getattribute__(self, "_values")
        if attr in values:
            return values[attr]
        if attr.startswith("__"):
            raise AttributeError(attr)
        # any method (on_update, on_click, remove, ...) is a no-op returning a handle
        return self._recorder.method(f"{self._kind}.{attr}")

    def __enter__(self) -> FakeHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


class Recorder:
    """A fake ``scene``/``gui``: records every ``add_*`` call, returns :class:`FakeHandle`."""

    def __init__(self) -> None:
        self.adds: list[tuple[str, str | None]] = []
        self.assignments = 0

    def method(self, kind: str) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            name = args[0] if args and isinstance(args[0], str) else kwargs.get("name")
            if kind.split(".")[-1].startswith("add_"):
                self.adds.append((kind, name))
            if kind.endswith(("on_update", "on_click")):
                return lambda fn: fn
            handle = FakeHandle(self, kind.split(".")[-1], name)
            if "initial_value" in kwargs:  # an input shows its initial value, as viser's do
                object.__getattribute__(handle, "_values")["value"] = kwargs["initial_value"]
            return handle

        return call

    @property
    def gui(self) -> Recorder:  # as a fake client: its GUI and scene are the recorder itself
        return self

    @property
    def scene(self) -> Recorder:
        return self

    @property
    def camera(self) -> FakeHandle:
        return FakeHandle(self, "camera", None)

    @property
    def main_panel(self) -> FakeHandle:  # viser's property (dock_right(), set_width(), …)
        return FakeHandle(self, "main_panel", None)

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__"):
            raise AttributeError(attr)
        return self.method(attr)


@pytest.fixture(scope="session")
def fake_scene() -> type[Recorder]:
    """The fake scene/GUI/client class: ``rec = fake_scene()``; ``rec.adds`` lists the nodes."""
    return Recorder


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if not in_ci():
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        return
    skipped = reporter.stats.get("skipped", [])
    if skipped:
        lines = [
            f"CI=true: {len(skipped)} test(s) were skipped, and CI allows no skips:",
        ]
        for rep in skipped[:20]:
            reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
            lines.append(f"  {rep.nodeid}: {reason}")
        reporter.write_line("\n".join(lines), red=True, bold=True)
        session.exitstatus = 1
