"""What a lesson's ``build``/``draw`` get: the tab's scene and GUI, and chart helpers.

viser is imported inside :meth:`ViewContext.add_plot` only, so lessons stay importable headless.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, cast


class Plot:
    """A uPlot chart whose new data goes out only on the tab's slow frames (READOUT_HZ).

    A chart's data is the whole plotted history (5-15 KB a frame); sending it 60 times a second
    to every tab was most of the bytes on the wire, for a chart nobody reads at 60 Hz. Data set
    between slow frames is kept and sent on the next slow frame, so the last value always
    arrives (the session draws a slow frame while any chart has data waiting).
    """

    def __init__(self, handle: Any, view: ViewContext, scales: dict[str, Any] | None = None):
        self._handle = handle
        self._view = view
        self._pending: Any = None
        # y_range="data": the y range is worked out here from the finite values (uPlot's own
        # auto range with a NaN in a series draws no curve and no y axis at all)
        self._scales = scales
        self._y_range: tuple[float, float] | None = None

    @property
    def data(self) -> Any:
        return self._handle.data if self._pending is None else self._pending

    @data.setter
    def data(self, value: Any) -> None:
        if self._view.slow_frame:
            self._put(value)
            self._pending = None
        else:
            self._pending = value

    def _put(self, value: Any) -> None:
        if self._scales is not None:
            wanted = auto_y_range(value[1:], self._y_range)
            if wanted is not None and wanted != self._y_range:
                self._y_range = wanted
                self._handle.scales = {**self._scales, "y": {"auto": False, "range": wanted}}
        self._handle.data = value

    @property
    def waiting(self) -> bool:
        return self._pending is not None

    def send(self) -> None:
        if self._pending is not None:
            value, self._pending = self._pending, None
            self._put(value)

    def __getattr__(self, attr: str) -> Any:
        return getattr(self._handle, attr)


def auto_y_range(
    series: Sequence[Any], current: tuple[float, float] | None
) -> tuple[float, float] | None:
    """A y range for these series' finite values (None when there are none): the values' span
    padded by 8 %, kept while the values stay inside ``current`` and fill over a third of it
    (so a chart whose values drift does not rescale every frame)."""
    import numpy as np

    values = [np.asarray(s, dtype=float).ravel() for s in series]
    finite = np.concatenate(values) if values else np.zeros(0)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if current is not None:
        c_lo, c_hi = current
        if c_lo <= lo and hi <= c_hi and (hi - lo) >= (c_hi - c_lo) / 3:
            return current
    span = hi - lo
    pad = 0.08 * span if span > 1e-12 * max(1.0, abs(hi)) else max(0.1 * abs(hi), 1e-3)
    return (lo - pad, hi + pad)


@dataclass
class ViewContext:
    """What a lesson's ``build``/``draw`` get: the tab's scene and GUI, and plot helpers.

    ``slow_frame`` is True on frames that also update the readouts (READOUT_HZ, and at once
    after a change): charts send their data only then. Headless, every frame is slow.
    """

    scene: Any
    gui: Any
    client: Any = None
    handles: dict[str, Any] = field(default_factory=dict)
    slow_frame: bool = True
    plots: list[Plot] = field(default_factory=list)
    main_plot: str | None = None  # the lesson's MAIN_PLOT title
    main_box: Any = None  # the GUI container at the top of the panel that holds it

    MAIN_HEIGHT = 204  # px: the main plot is at least this tall (its canvas: 200 px and more)

    @property
    def plots_waiting(self) -> bool:
        return any(p.waiting for p in self.plots)

    def send_plots(self) -> None:
        for p in self.plots:
            p.send()

    def add_plot(
        self,
        title: str,
        x_label: str,
        series: Sequence[tuple[Any, ...]],
        *,
        y_label: str = "",
        height: int = 180,
        y_range: tuple[float, float] | Literal["data"] | None = None,
        x_range: tuple[float, float] | None = None,
        **uplot: Any,
    ) -> Any:
        """A uPlot line chart (x axis not time-of-day); update with ``handle.data = (x, y1, ...)``.

        ``series`` entries are ``(label, (r, g, b))`` or ``(label, (r, g, b), options)`` where
        ``options`` are more uPlot series options (``fill``, ``points``, ``dash``, ``width``…);
        further keywords (``bands``, ``legend``…) go to viser's ``add_uplot``. ``y_range``: fixed
        ``(lo, hi)``, uPlot's own auto range (None), or ``"data"``: worked out here from the
        finite values (for a chart with a NaN in a series, such as a marker shown at one x only:
        uPlot's auto range then draws nothing at all).
        """
        import numpy as np
        import viser.uplot as up

        ser = [up.Series(label=x_label)]
        for label, rgb, *more in series:
            options: dict[str, Any] = {"width": 2, **(more[0] if more else {})}
            options.update(label=label, stroke=f"rgb({rgb[0]},{rgb[1]},{rgb[2]})")
            ser.append(cast(up.Series, options))  # a TypedDict: the options are its keys
        scales: dict[str, Any] = {"x": up.Scale(time=False, auto=x_range is None)}
        if x_range is not None:
            scales["x"] = up.Scale(time=False, auto=False, range=x_range)
        if isinstance(y_range, tuple):
            scales["y"] = up.Scale(auto=False, range=y_range)
        data = tuple(np.zeros(2) for _ in range(len(series) + 1))
        axes = (up.Axis(label=x_label), up.Axis(label=y_label))
        if self.main_box is not None and title == self.main_plot:
            with self.main_box:
                handle = self.gui.add_uplot(
                    data,
                    tuple(ser),
                    title=title,
                    scales=scales,
                    axes=axes,
                    height=max(height, self.MAIN_HEIGHT),
                    **uplot,
                )
        else:
            handle = self.gui.add_uplot(
                data, tuple(ser), title=title, scales=scales, axes=axes, height=height, **uplot
            )
        plot = Plot(handle, self, scales=dict(scales) if y_range == "data" else None)
        self.plots.append(plot)
        return plot
