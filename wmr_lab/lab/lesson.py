"""The lesson contract: what every file in ``lessons/`` declares.

A lesson module defines one module-level ``LESSON = Lesson(...)``. Everything the lab shows
comes from that one declaration:

* ``params``: declared once (name, UI label, SI unit, range, step, default, hint). The sliders,
  the HTTP API's schema and all validation come from it. Angles are radians in the API; a
  parameter declared with ``degrees=True`` is *displayed* in degrees.
* ``initial(params) -> state`` and a pure ``step(state, params, dt) -> state``. The state is a
  1-D float ``numpy`` array named by ``state_names``; a step never mutates its input. Inputs
  such as speed and steering are parameters.
* ``readouts(state, params) -> {name: value}``: the numbers the panel shows, the API returns and
  the tests assert (a value is a finite float, a string, or ``None`` for "does not exist").
* ``build(view, params) -> handles`` creates the scene once; ``draw(view, handles, state, params,
  history)`` only moves it. These are the only functions that touch the scene, and the scene
  object is handed to them: a lesson module never imports viser.
* ``checks``: claims about the physics, each run headless by the test suite and ``wmr-lab check``.
* ``actions``: one-click buttons (a scripted manoeuvre, a preset) as pure functions.

This module is pure Python/numpy: no viser, no fastapi.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

ParamValue = float | str | bool


class ParamError(ValueError):
    """A parameter update was rejected; the message names the parameter, value and range."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(message)
        self.name = name


@dataclass(frozen=True)
class Param:
    """One declared parameter. ``value`` is always in SI units (radians for angles).

    ``display_scale`` converts the SI value to what the slider shows (180/π for degrees).
    ``kind`` is ``"float"`` (a slider), ``"choice"`` (a selector over ``choices``) or
    ``"bool"`` (a checkbox).
    """

    name: str
    label: str
    unit: str = ""
    min: float = 0.0
    max: float = 1.0
    step: float = 0.01
    default: ParamValue = 0.0
    hint: str = ""
    kind: str = "float"
    choices: tuple[str, ...] = ()
    display_unit: str | None = None
    display_scale: float = 1.0

    @property
    def shown_unit(self) -> str:
        return self.display_unit if self.display_unit is not None else self.unit

    def range_text(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        unit = f" {self.unit}" if self.unit else ""
        text = f"[{self.min:g}, {self.max:g}]{unit}"
        if self.display_unit:
            lo, hi = self.min * self.display_scale, self.max * self.display_scale
            text += f" (shown as [{lo:g}, {hi:g}] {self.display_unit})"
        return text

    def validate(self, value: Any) -> ParamValue:
        """Return the value coerced to the parameter's type, or raise :class:`ParamError`."""
        where = f"parameter '{self.name}' ({self.label})"
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise ParamError(self.name, f"{where} must be {self.range_text()}; got {value!r}")
            return value
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            raise ParamError(self.name, f"{where} must be true or false; got {value!r}")
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
            raise ParamError(
                self.name, f"{where} must be a number in {self.range_text()}; got {value!r}"
            )
        v = float(value)
        if not math.isfinite(v):
            raise ParamError(
                self.name,
                f"{where} must be a finite number in {self.range_text()}; got {v!r}",
            )
        tol = 1e-9 * max(1.0, abs(self.max - self.min))
        if v < self.min - tol or v > self.max + tol:
            raise ParamError(
                self.name, f"{where} = {v:g} is out of range: allowed {self.range_text()}"
            )
        return min(max(v, self.min), self.max)


def number(
    name: str,
    label: str,
    unit: str,
    min: float,
    max: float,
    step: float,
    default: float,
    hint: str = "",
    *,
    degrees: bool = False,
) -> Param:
    """A numeric parameter (a slider). ``degrees=True``: SI radians, displayed in degrees."""
    if not (min <= default <= max):
        raise ValueError(f"default {default} of '{name}' outside [{min}, {max}]")
    if degrees:
        return Param(
            name, label, "rad", min, max, step, default, hint, "float", (), "°", 180 / math.pi
        )
    return Param(name, label, unit, min, max, step, default, hint)


def choice(name: str, label: str, choices: tuple[str, ...], default: str, hint: str = "") -> Param:
    """A selector over fixed string choices."""
    if default not in choices:
        raise ValueError(f"default {default!r} of '{name}' not in {choices}")
    return Param(name, label, "", 0.0, 0.0, 0.0, default, hint, "choice", tuple(choices))


def toggle(name: str, label: str, default: bool = False, hint: str = "") -> Param:
    """A checkbox."""
    return Param(name, label, "", 0.0, 1.0, 1.0, bool(default), hint, "bool")


class Params(Mapping[str, ParamValue]):
    """An immutable set of parameter values with attribute access (``p.wheelbase``).

    Updates make a new object (:meth:`replace`): a session's params are replaced, never mutated.
    """

    __slots__ = ("_values",)

    def __init__(self, values: Mapping[str, ParamValue]) -> None:
        object.__setattr__(self, "_values", dict(values))

    def __getitem__(self, key: str) -> ParamValue:
        return self._values[key]

    def __getattr__(self, key: str) -> Any:
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(key) from None

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError("Params is immutable; use .replace(...)")

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Params({self._values!r})"

    def replace(self, **updates: ParamValue) -> Params:
        new = dict(self._values)
        new.update(updates)
        return Params(new)

    def as_dict(self) -> dict[str, ParamValue]:
        return dict(self._values)


@dataclass(frozen=True)
class Readout:
    """A named number the panel shows. ``display_scale``/``display_unit`` as for Param."""

    name: str
    label: str
    unit: str = ""
    digits: int = 3
    display_unit: str | None = None
    display_scale: float = 1.0

    def format(self, value: Any) -> str:
        if value is None:
            return "none"
        if isinstance(value, str):
            return value
        if isinstance(value, bool):
            return "yes" if value else "no"
        v = float(value) * self.display_scale
        if not math.isfinite(v):
            return "not finite"
        if abs(v) < 0.5 * 10.0**-self.digits:
            v = 0.0  # no "-0.000"
        unit = self.display_unit if self.display_unit is not None else self.unit
        return f"{v:.{self.digits}f} {unit}".rstrip()


def degrees_readout(name: str, label: str, digits: int = 2) -> Readout:
    return Readout(name, label, "rad", digits, "°", 180 / math.pi)


@dataclass(frozen=True)
class Trajectory:
    """A recorded run: times, states (rows) and readouts (arrays of floats; None → NaN)."""

    t: np.ndarray
    states: np.ndarray
    readouts: dict[str, np.ndarray]
    params: Params
    state_names: tuple[str, ...]

    def state(self, name: str) -> np.ndarray:
        return self.states[:, self.state_names.index(name)]


@dataclass(frozen=True)
class CheckResult:
    passed: bool
    measured: str
    expected: str


@dataclass(frozen=True)
class Check:
    """A claim about the lesson's physics, run headless.

    ``params`` override the defaults; the run lasts ``duration`` seconds at the lesson's dt
    (or ``dt`` if given) and ``evaluate(trajectory)`` returns a :class:`CheckResult`. ``claim`` is
    the "try this" prompt the panel lists.
    """

    name: str
    claim: str
    params: Mapping[str, ParamValue]
    duration: float
    evaluate: Callable[[Trajectory], CheckResult]
    dt: float | None = None
    action: str | None = None  # an action applied at t = 0 before running


@dataclass(frozen=True)
class Action:
    """A button: ``apply(state, params) -> (state, {param: value})`` (pure)."""

    name: str
    label: str
    apply: Callable[[np.ndarray, Params], tuple[np.ndarray, Mapping[str, ParamValue]]]
    hint: str = ""


@dataclass(frozen=True)
class Lesson:
    id: str
    title: str
    summary: str
    text: str
    params: tuple[Param, ...]
    state_names: tuple[str, ...]
    initial: Callable[[Params], np.ndarray]
    step: Callable[[np.ndarray, Params, float], np.ndarray]
    readouts: Callable[[np.ndarray, Params], dict[str, Any]]
    readout_specs: tuple[Readout, ...]
    dt: float = 0.01
    checks: tuple[Check, ...] = ()
    actions: tuple[Action, ...] = ()
    build: Callable[..., Any] | None = None
    draw: Callable[..., None] | None = None
    order: int = 100
    camera: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (-4.0, -6.0, 6.0),
        (0.0, 0.0, 0.0),
    )
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"lesson {self.id}: duplicate parameter names")

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        known = ", ".join(p.name for p in self.params)
        raise ParamError(name, f"lesson '{self.id}' has no parameter '{name}'; known: {known}")

    def defaults(self) -> Params:
        return Params({p.name: p.default for p in self.params})

    def validate(self, updates: Mapping[str, Any]) -> dict[str, ParamValue]:
        """Validate all updates (all or none): returns coerced values or raises ParamError."""
        if not isinstance(updates, Mapping):
            raise ParamError("", f"parameters must be an object {{name: value}}; got {updates!r}")
        return {name: self.param(name).validate(value) for name, value in updates.items()}

    def action(self, name: str) -> Action:
        for a in self.actions:
            if a.name == name:
                return a
        known = ", ".join(a.name for a in self.actions) or "none"
        raise ValueError(f"lesson '{self.id}' has no action '{name}'; known: {known}")
