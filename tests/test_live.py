"""The live lab's frame scheduling: charts on slow frames, and the per-tab stride under load."""

from __future__ import annotations

import numpy as np

from wmr_lab.serve import live


class FakeGui:
    def __init__(self) -> None:
        self.sent: list = []

    def add_uplot(self, data, series, **kw):
        gui = self

        class Handle:
            def __setattr__(self, name, value):
                gui.sent.append((name, value))

        return Handle()


def test_chart_data_waits_for_a_slow_frame_and_the_last_value_arrives():
    gui = FakeGui()
    view = live.ViewContext(scene=None, gui=gui)
    plot = view.add_plot("t", "x", [("y", (1, 2, 3))])
    gui.sent.clear()
    view.slow_frame = False
    for k in range(3):  # fast frames: kept, not sent
        plot.data = (np.arange(3.0), np.full(3, float(k)))
    assert gui.sent == [] and view.plots_waiting
    assert float(plot.data[1][0]) == 2.0  # reads see the newest value
    view.send_plots()  # the next slow frame sends only the newest
    assert len(gui.sent) == 1 and float(gui.sent[0][1][1][0]) == 2.0
    assert not view.plots_waiting
    view.slow_frame = True
    plot.data = (np.arange(3.0), np.zeros(3))  # slow frame: sent at once
    assert len(gui.sent) == 2 and not view.plots_waiting


def test_stride_rises_under_load_and_falls_back_when_it_goes():
    lab = live.Lab(lessons=[])
    assert lab.stride == 1
    for _ in range(200):  # ticks take 95 % of the frame period
        lab._adapt_stride(0.95 / lab.stride)  # the load a tick carries falls as the stride rises
    assert lab.stride == 2, lab.stride
    for _ in range(200):  # a heavy load: every tab drawn at the floor rate
        lab._adapt_stride(3.0 / lab.stride)
    assert lab.stride == live.MAX_STRIDE
    for _ in range(400):  # the tabs leave
        lab._adapt_stride(0.05)
    assert lab.stride == 1
    # no oscillation at a steady load between the thresholds
    strides = []
    for _ in range(400):
        lab._adapt_stride(1.1 / lab.stride)
        strides.append(lab.stride)
    assert len(set(strides[200:])) == 1, set(strides[200:])


def test_only_a_runtime_error_inside_visers_transport_is_a_dropped_frame():
    """viser's message buffer, touched from the sim thread, very rarely races ("deque mutated
    during iteration"): that frame is dropped, the run goes on. Anything else pauses the run."""
    scope: dict = {}
    exec(
        compile(
            "def push():\n    raise RuntimeError('deque mutated')\n", "/x/viser/infra/b.py", "exec"
        ),
        scope,
    )
    exec(
        compile("def bad():\n    raise ValueError('bad value')\n", "/x/viser/infra/b.py", "exec"),
        scope,
    )

    def caught(fn):
        try:
            fn()
        except Exception as exc:  # the test inspects it
            return exc
        raise AssertionError("no exception")

    assert live._transport_glitch(caught(scope["push"]))
    assert not live._transport_glitch(caught(scope["bad"]))  # not a RuntimeError

    def lesson_bug():
        raise RuntimeError("a bug in the lesson")

    assert not live._transport_glitch(caught(lesson_bug))
