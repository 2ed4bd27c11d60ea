"""scipy functions imported on first use, so that importing the physics (and so starting the
lab) does not pay for ``scipy.optimize`` (≈ 0.5 s here). Same signatures as scipy's."""

from __future__ import annotations

from typing import Any


def brentq(*args: Any, **kwargs: Any) -> Any:
    from scipy.optimize import brentq as f

    return f(*args, **kwargs)


def minimize_scalar(*args: Any, **kwargs: Any) -> Any:
    from scipy.optimize import minimize_scalar as f

    return f(*args, **kwargs)


def solve_ivp(*args: Any, **kwargs: Any) -> Any:
    from scipy.integrate import solve_ivp as f

    return f(*args, **kwargs)


def ConvexHull(*args: Any, **kwargs: Any) -> Any:  # noqa: N802 (scipy's name)
    from scipy.spatial import ConvexHull as f

    return f(*args, **kwargs)
