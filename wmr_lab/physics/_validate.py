"""Argument checks and small numeric helpers shared by the physics modules.

One argument order everywhere: ``finite(name, value)``. The messages name the argument, the
value and what was expected; they are ``ValueError``s (the physics' callers catch those).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def finite(name: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    """``value`` as a finite float; ``positive``: > 0, ``nonneg``: ≥ 0."""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonneg and v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def finite_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a float array with no NaN or inf."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return arr


def state_vector(state: ArrayLike, n: int, expected: str) -> NDArray[np.float64]:
    """``state`` as a float vector of ``n`` finite entries; ``expected`` opens the message
    for a wrong shape (what the entries are)."""
    y = np.asarray(state, dtype=float)
    if y.shape != (n,):
        raise ValueError(f"{expected}, got shape {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError(f"state must be finite, got {y!r}")
    return y


def finite_or_none(value: Any) -> Any:
    """A non-finite float becomes ``None`` (JSON has no NaN); anything else is returned as is."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def sinc(u: float) -> float:
    """sin(u)/u, exact to double precision also for |u| → 0 (series below 1e-4)."""
    if abs(u) < 1e-4:
        u2 = u * u
        return 1.0 - u2 / 6.0 + u2 * u2 / 120.0
    return math.sin(u) / u
