"""The lesson contract (v2): what every file in ``lessons/`` declares, as module attributes.

A lesson is one module; the registry assembles its :class:`Lesson` from these attributes
(:func:`lesson_from_module`), so nothing is written twice:

* the **docstring** is the lesson text; its first line (``# Title``) is the title, the paragraph
  after it the summary;
* ``PARAMS``: declared once (name, UI label, SI unit, range, step, default, hint); the sliders,
  the HTTP API's schema and all validation come from it. Angles are radians; ``degrees=True``
  *displays* degrees. ``restarts=True`` marks a parameter that acts only at the start of a run
  (a start speed or pose): changing it restarts the run with the new value;
* ``prepare(params) -> model`` (optional): everything that depends on the parameters only,
  computed once per set of parameter *values* by the lab (``params.model``), never per step;
* ``STATE``: the state's names, or a :class:`StateLayout` that also names groups of entries
  (``layout.view(state).robot``), so no lesson keeps slices by hand;
* ``initial(params) -> state`` and a pure ``step(state, params, dt) -> state``; a step never
  mutates its input; inputs such as speed and steering are parameters;
* ``READOUTS`` and ``readouts(state, params) -> {name: value}``: the numbers the panel shows,
  the API returns and the tests assert (a finite float, a string, or ``None``);
* ``build(view, params) -> handles`` creates the scene once, ``draw(view, handles, state,
  params, history)`` only moves it; the scene is handed in, a lesson never imports viser;
* ``CHECKS``: claims about the physics, each ``evaluate(trajectory, rerun)`` run headless by the
  test suite and ``wmr-lab check``; ``rerun(params, seconds)`` runs the lesson again, so a
  check that compares two runs needs no runner of its own;
* ``EXERCISES``: "try this" tasks (:class:`Exercise`), each ``judge(trajectory) -> Verdict``
  judging the student's own run (its parameters and what happened); :func:`yes` / :func:`not_yet`
  build the verdicts;
* ``equation(state, params) -> str`` (optional): the lesson's key relation with the current
  numbers put in (one to four lines of plain Markdown/Unicode), shown above the main plot;
* ``ACTIONS`` (one-click buttons; :meth:`Action.preset` for parameter presets) and ``TASKS``
  (long work, such as a reproduction, that the lab runs off the callback thread);
* optional ``DT``, ``ORDER``, ``CAMERA``, ``MAIN_PLOT`` (the title of the chart that carries
  the lesson) and ``FOLLOW`` (the scene node the camera should follow); ``GROUND = False``
  hides the lab's flat floor grid for a lesson that draws ground of its own.

This module is pure Python/numpy: no viser, no fastapi.
"""

from __future__ import annotations

import inspect
import math
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from wmr_lab.physics.errors import LabError, ParamError, did_you_mean, unknown

__all__ = [  # what a lesson file takes with ``from wmr_lab.lab.lesson import *``
    "Action",
    "Check",
    "CheckResult",
    "Exercise",
    "Param",
    "ParamError",
    "Params",
    "Readout",
    "Rerun",
    "StateLayout",
    "Task",
    "Trajectory",
    "Verdict",
    "choice",
    "degrees_readout",
    "number",
    "toggle",
    "turns_readout",
    "not_yet",
    "yes",
]

ParamValue = float | str | bool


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
    restarts: bool = False  # acts only at the start of a run: a change restarts the run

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
        try:
            v = float(value)
        except OverflowError:  # an integer too large for a float (copysign would overflow too)
            v = math.inf if value > 0 else -math.inf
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
    restarts: bool = False,
) -> Param:
    """A numeric parameter (a slider). ``degrees=True``: SI radians, displayed in degrees.
    ``restarts=True``: it acts only at the start of a run, so a change restarts the run."""
    if not (min <= default <= max):
        raise ValueError(f"default {default} of '{name}' outside [{min}, {max}]")
    if degrees:
        return Param(
            name, label, "rad", min, max, step, default, hint, "float", (), "°", 180 / math.pi,
            restarts,
        )  # fmt: skip
    return Param(name, label, unit, min, max, step, default, hint, restarts=restarts)


def choice(
    name: str,
    label: str,
    choices: tuple[str, ...],
    default: str,
    hint: str = "",
    *,
    restarts: bool = False,
) -> Param:
    """A selector over fixed string choices."""
    if default not in choices:
        raise ValueError(f"default {default!r} of '{name}' not in {choices}")
    return Param(
        name, label, "", 0.0, 0.0, 0.0, default, hint, "choice", tuple(choices), restarts=restarts
    )


def toggle(name: str, label: str, default: bool = False, hint: str = "") -> Param:
    """A checkbox."""
    return Param(name, label, "", 0.0, 1.0, 1.0, bool(default), hint, "bool")


class ModelCache:
    """The lesson's ``prepare(params) -> model`` stage, computed once per set of values.

    Keyed on the parameter values (not the object), so readouts and checks that evaluate other
    parameter sets share the work; bounded (least recently used goes first); thread-safe.
    """

    def __init__(self, prepare: Callable[[Params], Any], maxsize: int = 256) -> None:
        self.prepare = prepare
        self.maxsize = maxsize
        self._models: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, params: Params) -> Any:
        key = tuple(params.items())
        with self._lock:
            if key in self._models:
                self._models.move_to_end(key)
                return self._models[key]
        model = self.prepare(params)  # outside the lock: prepare may take a while
        with self._lock:
            self._models[key] = model
            while len(self._models) > self.maxsize:
                self._models.popitem(last=False)
        return model


_UNSET: Any = object()


class Params(Mapping[str, ParamValue]):
    """An immutable set of parameter values with attribute access (``p.wheelbase``).

    Updates make a new object (:meth:`replace`): a session's params are replaced, never mutated.
    ``p.model`` is the lesson's prepared model for these values (see :class:`ModelCache`).
    """

    __slots__ = ("_values", "_cache", "_model", "__dict__")

    def __init__(self, values: Mapping[str, ParamValue], cache: ModelCache | None = None) -> None:
        values = dict(values)
        object.__setattr__(self, "_values", values)
        object.__setattr__(self, "_cache", cache)
        object.__setattr__(self, "_model", _UNSET)
        # the values as plain instance attributes too: ``p.speed`` is read a few times in every
        # physics step, and ``__getattr__`` (called only after a failed lookup) costs ~10x more
        names = self.__dict__
        for key, value in values.items():
            if not hasattr(Params, key):  # a Mapping method keeps its name (p["keys"] still works)
                names[key] = value

    @property
    def model(self) -> Any:
        """The lesson's ``prepare(self)``, computed once per set of values."""
        model = self._model
        if model is _UNSET:
            if self._cache is None:
                raise LabError("these parameters belong to no lesson with a prepare() stage")
            model = self._cache.get(self)
            object.__setattr__(self, "_model", model)
        return model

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
        return Params(new, self._cache)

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
    wrap: bool = False  # an angle shown wrapped to (−180°, 180°] (the value itself is not)

    def format(self, value: Any) -> str:
        if value is None:
            return "none"
        if isinstance(value, str):
            return value
        if isinstance(value, bool):
            return "yes" if value else "no"
        v = float(value)
        if self.wrap and math.isfinite(v):
            v = math.remainder(v, 2.0 * math.pi)  # [−π, π]
            if v <= -math.pi:
                v = math.pi
        v *= self.display_scale
        if not math.isfinite(v):
            return "not finite"
        if abs(v) < 0.5 * 10.0**-self.digits:
            v = 0.0  # no "-0.000"
        unit = self.display_unit if self.display_unit is not None else self.unit
        return f"{v:.{self.digits}f} {unit}".rstrip()


def degrees_readout(name: str, label: str, digits: int = 2, *, wrap: bool = False) -> Readout:
    """An angle in radians shown in degrees; ``wrap=True`` (a heading) shows it in
    (−180°, 180°]."""
    return Readout(name, label, "rad", digits, "°", 180 / math.pi, wrap)


def turns_readout(name: str, label: str, digits: int = 2) -> Readout:
    """An accumulated rotation in radians (a wheel's roll) shown as turns."""
    return Readout(name, label, "rad", digits, "turns", 1 / (2 * math.pi))


class StateLayout:
    """Names for the entries of a lesson's flat state array, and names for groups of them.

    ``StateLayout("x", "y", ("robot", ROBOT_NAMES), "t")``: each item is one entry's name, or a
    ``(group, names)`` pair that names a run of entries. The runner and the history keep flat
    float arrays (CSV, JSON and ``/state`` use :attr:`names`); a lesson reads and writes by name:

    * ``layout.view(state).robot`` is a read-only view of the group, ``.t`` a float;
    * ``layout.pack(x=..., robot=..., t=...)`` builds a new state (every entry given);
    * ``layout.replace(state, t=...)`` a copy with some entries changed.
    """

    def __init__(self, *items: str | tuple[str, Sequence[str]]) -> None:
        names: list[str] = []
        where: dict[str, int | slice] = {}
        for item in items:
            if isinstance(item, str):
                where[item] = len(names)
                names.append(item)
            else:
                group, members = item
                start = len(names)
                for m in members:
                    where[m] = len(names)
                    names.append(m)
                where[group] = slice(start, len(names))
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate state names in {names}")
        self.names = tuple(names)
        self.where = where

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, name: str) -> int | slice:
        try:
            return self.where[name]
        except KeyError:
            raise unknown("state entry", name, self.where) from None

    def view(self, state: np.ndarray) -> _StateView:
        return _StateView(self, state)

    def pack(self, **values: Any) -> np.ndarray:
        out = np.full(len(self.names), np.nan)
        where = self.where
        for name, value in values.items():
            try:
                out[where[name]] = value
            except KeyError:
                raise unknown("state entry", name, where) from None
        if any(map(math.isnan, out.tolist())):  # (a list: a numpy array's items are slow)
            missing = [n for n, v in zip(self.names, out.tolist(), strict=True) if math.isnan(v)]
            raise ValueError(f"state entries not given: {', '.join(missing)}")
        return out

    def replace(self, state: np.ndarray, **values: Any) -> np.ndarray:
        out = np.array(state, dtype=float)
        for name, value in values.items():
            out[self[name]] = value
        return out


class _StateView:
    """``layout.view(state)``: entries by name as floats, groups as read-only array views.

    The floats are set as plain attributes from one ``tolist()`` of the state: a lesson's step
    reads a handful of entries, and a numpy item read (or a ``__getattr__`` call, which Python
    makes only after a failed lookup) costs several times a plain attribute's."""

    __slots__ = ("_layout", "_state", "__dict__")

    def __init__(self, layout: StateLayout, state: np.ndarray) -> None:
        object.__setattr__(self, "_layout", layout)
        object.__setattr__(self, "_state", state)
        values = np.asarray(state).tolist()
        if len(values) == len(layout.names):
            self.__dict__.update(zip(layout.names, map(float, values), strict=True))

    def __getattr__(self, name: str) -> Any:  # groups (and a state of the wrong length)
        at = self._layout[name]
        if isinstance(at, slice):
            v = self._state[at].view()
            v.flags.writeable = False
            return v
        return float(np.asarray(self._state).tolist()[at])


@dataclass(frozen=True)
class Trajectory:
    """A recorded run: times, states (rows) and readouts (arrays of floats; None → NaN).

    ``param_timeline`` lists ``(t, params)`` for the parameters at the start and after every
    change, so a replay after mid-run changes draws each frame with the values of its time.
    """

    t: np.ndarray
    states: np.ndarray
    readouts: dict[str, np.ndarray]
    params: Params
    state_names: tuple[str, ...]
    param_timeline: tuple[tuple[float, Params], ...] = ()

    def state(self, name: str) -> np.ndarray:
        return self.states[:, self.state_names.index(name)]

    def since_last_change(self) -> int:
        """Index of the first sample recorded with the parameters now in force (0 if none
        changed): an exercise judges what happened since the student last set something."""
        t0 = self.param_timeline[-1][0] if self.param_timeline else 0.0
        return int(np.searchsorted(self.t, t0 - 1e-9))

    def params_at(self, t: float) -> Params:
        """The parameters in force at time ``t`` (the last change at or before it)."""
        current = self.param_timeline[0][1] if self.param_timeline else self.params
        for when, params in self.param_timeline:
            if when > t + 1e-12:
                break
            current = params
        return current


@dataclass(frozen=True)
class CheckResult:
    passed: bool
    measured: str
    expected: str


Rerun = Callable[..., Trajectory]
"""``rerun(params, seconds, dt=None, action=None) -> Trajectory``: the lesson run again from its
initial state, supplied by the lab to checks that compare two runs."""


@dataclass(frozen=True)
class Check:
    """A claim about the lesson's physics, run headless.

    ``params`` override the defaults; the run lasts ``duration`` seconds at the lesson's dt
    (or ``dt`` if given) and ``evaluate(trajectory, rerun)`` returns a :class:`CheckResult`.
    ``claim`` is the "try this" prompt the panel lists.
    """

    name: str
    claim: str
    params: Mapping[str, ParamValue]
    duration: float
    evaluate: Callable[[Trajectory, Rerun], CheckResult]
    dt: float | None = None
    action: str | None = None  # an action applied at t = 0 before running


@dataclass(frozen=True)
class Verdict:
    """An exercise's answer: ``passed`` and a message ("yes, because …" / "not yet: …")."""

    passed: bool
    message: str


def yes(because: str) -> Verdict:
    """A passing verdict: "Yes, because …"."""
    return Verdict(True, f"Yes, because {because}")


def not_yet(what: str, hint: str = "") -> Verdict:
    """A failing verdict: "Not yet: …", with a hint of what to try."""
    return Verdict(False, f"Not yet: {what}" + (f" Hint: {hint}" if hint else ""))


@dataclass(frozen=True)
class Exercise:
    """A "try this" task judged against the student's own run (parameters and trajectory)."""

    id: str
    prompt: str
    judge: Callable[[Trajectory], Verdict]
    hint: str = ""


@dataclass(frozen=True)
class Action:
    """A button: ``apply(state, params) -> (state, {param: value})`` (pure)."""

    name: str
    label: str
    apply: Callable[[np.ndarray, Params], tuple[np.ndarray, Mapping[str, ParamValue]]]
    hint: str = ""

    @classmethod
    def preset(cls, name: str, label: str, hint: str = "", **values: ParamValue) -> Action:
        """A button that sets parameters and leaves the state alone."""
        return cls(name, label, lambda state, p: (state.copy(), values), hint)


@dataclass(frozen=True)
class Task:
    """Long work behind a button (a reproduction): ``run(params, progress) -> markdown``.

    The lab runs it off the callback thread; ``progress(fraction, text)`` reports how far it is
    and the tab shows it; the markdown it returns is shown when it is done.
    """

    name: str
    label: str
    run: Callable[[Params, Callable[[float, str], None]], str]
    hint: str = ""


Camera = tuple[tuple[float, float, float], tuple[float, float, float]]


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
    camera: Camera = ((-4.0, -6.0, 6.0), (0.0, 0.0, 0.0))
    prepare: Callable[[Params], Any] | None = None
    exercises: tuple[Exercise, ...] = ()
    tasks: tuple[Task, ...] = ()
    main_plot: str | None = None
    follow: str | None = None
    equation: Callable[[np.ndarray, Params], str] | None = None
    ground: bool = True  # the lab's flat floor grid; False for a lesson that draws its own
    layout: StateLayout | None = None
    models: ModelCache | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"lesson {self.id}: duplicate parameter names")
        if self.models is None and self.prepare is not None:
            object.__setattr__(self, "models", ModelCache(self.prepare))

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        known = [p.name for p in self.params]
        raise ParamError(
            name,
            f"lesson '{self.id}' has no parameter {name!r}{did_you_mean(name, known)}; "
            f"known: {', '.join(known)}",
        )

    def make_params(self, values: Mapping[str, ParamValue]) -> Params:
        """Params of this lesson (they carry its prepared model), from already valid values."""
        return Params(values, self.models)

    def defaults(self) -> Params:
        return self.make_params({p.name: p.default for p in self.params})

    def validate(self, updates: Mapping[str, Any]) -> dict[str, ParamValue]:
        """Validate all updates (all or none): returns coerced values or raises ParamError."""
        if not isinstance(updates, Mapping):
            raise ParamError("", f"parameters must be an object {{name: value}}; got {updates!r}")
        return {name: self.param(name).validate(value) for name, value in updates.items()}

    def action(self, name: str) -> Action:
        for a in self.actions:
            if a.name == name:
                return a
        raise unknown("action", name, [a.name for a in self.actions], f"lesson '{self.id}'")

    def exercise(self, exercise_id: str) -> Exercise:
        for e in self.exercises:
            if e.id == exercise_id:
                return e
        raise unknown("exercise", exercise_id, [e.id for e in self.exercises], f"'{self.id}'")

    def task(self, name: str) -> Task:
        for t in self.tasks:
            if t.name == name:
                return t
        raise unknown("task", name, [t.name for t in self.tasks], f"lesson '{self.id}'")


def title_and_summary(doc: str) -> tuple[str, str]:
    """The docstring's first line (``# Title``) and the paragraph after it."""
    paragraphs = [p.strip() for p in inspect.cleandoc(doc).split("\n\n") if p.strip()]
    if len(paragraphs) < 2:
        raise ValueError("a lesson's docstring needs a '# Title' line and a summary paragraph")
    title = paragraphs[0].lstrip("#").strip()
    return title, " ".join(paragraphs[1].split())


def lesson_from_module(module: ModuleType, lesson_id: str) -> Lesson:
    """Assemble a :class:`Lesson` from a lesson module's attributes (see the module docstring)."""
    a = vars(module)
    where = f"{module.__name__} (lesson '{lesson_id}')"
    missing = [
        k for k in ("PARAMS", "STATE", "READOUTS", "initial", "step", "readouts") if k not in a
    ]
    if missing:
        raise ValueError(f"{where} lacks {', '.join(missing)}")
    title, summary = title_and_summary(module.__doc__ or "")
    state = a["STATE"]
    layout = state if isinstance(state, StateLayout) else StateLayout(*state)
    optional = {
        "dt": "DT", "checks": "CHECKS", "actions": "ACTIONS", "exercises": "EXERCISES",
        "tasks": "TASKS", "order": "ORDER", "camera": "CAMERA", "main_plot": "MAIN_PLOT",
        "follow": "FOLLOW", "build": "build", "draw": "draw", "prepare": "prepare",
        "equation": "equation", "ground": "GROUND",
    }  # fmt: skip
    extra = {field_: a[attr] for field_, attr in optional.items() if attr in a}
    for name in ("checks", "actions", "exercises", "tasks"):
        if name in extra:
            extra[name] = tuple(extra[name])
    return Lesson(
        id=lesson_id,
        title=title,
        summary=summary,
        text=inspect.cleandoc(module.__doc__ or ""),
        params=tuple(a["PARAMS"]),
        state_names=layout.names,
        initial=a["initial"],
        step=a["step"],
        readouts=a["readouts"],
        readout_specs=tuple(a["READOUTS"]),
        layout=layout,
        **extra,
    )
