"""Errors raised by the physics core."""

from __future__ import annotations


class SingularConfigurationError(ValueError):
    """A geometry or configuration for which the requested quantity does not exist.

    Raised, for example, when the omni-wheel matrix [R] is singular
    (L1 + L2 + L3 = 0): the message names the cause.
    """
