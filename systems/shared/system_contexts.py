"""Small helpers for LeafSystems: public methods that take either context, seeds, and the
checks of a periodic update's timing."""

from __future__ import annotations

import math

import numpy as np


def own_context(system, context):
    """``system``'s own context: ``context`` itself, or its subcontext when it is the root
    context of a diagram holding ``system``."""
    try:
        system.ValidateContext(context)
        return context
    except (RuntimeError, ValueError):
        return system.GetMyMutableContextFromRoot(context)


def check_seed(seed) -> int:
    """``seed`` as an int in [0, 2**53) (exactly representable in a float state)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    if not 0 <= int(seed) < 2**53:
        raise ValueError(f"seed must be in [0, 2**53), got {seed}")
    return int(seed)


def check_positive(value, name: str) -> float:
    """``value`` as a float, if it is a finite number > 0 (ValueError otherwise)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def check_timing(period, offset) -> tuple[float, float]:
    """A periodic update's ``period`` (finite > 0, s) and ``offset`` (in [0, period))."""
    period = check_positive(period, "period")
    number = isinstance(offset, (int, float, np.integer, np.floating))
    if isinstance(offset, bool) or not number or not 0 <= offset < period:
        raise ValueError(f"offset must be in [0, period) = [0, {period}), got {offset!r}")
    return period, float(offset)
