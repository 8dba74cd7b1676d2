"""Small helpers for LeafSystems: public methods that take either context, seeds, and the
checks of a periodic update's timing."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.framework import Diagram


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


def as_seed(seed) -> int:
    """A ``set_seed`` argument as a seed: an int as :func:`check_seed` takes it, or a pydrake
    ``RandomGenerator``, of which one draw (an int in [0, 2**32)) becomes the seed."""
    if isinstance(seed, RandomGenerator):
        seed = seed()
    return check_seed(seed)


def randomize_context(system, context, generator: RandomGenerator) -> None:
    """``system.SetRandomContext(context, generator)``, then every stochastic system in it
    reseeded (its ``set_seed``) with one draw of ``generator`` each, in subsystem order.

    pydrake's Python LeafSystems cannot take part in ``SetRandomContext`` (no
    ``SetRandomState``/``SetRandomParameters`` override reaches Python), so that call
    resets their seeds to the constructors' defaults; this draws them from the same
    generator instead. A diagram with a ``set_seed`` of its own is seeded as one system.
    """
    system.SetRandomContext(context, generator)
    _reseed(system, context, generator)


def _reseed(system, root, generator) -> None:
    if hasattr(system, "set_seed"):
        # An int, drawn here: every set_seed takes one (not all take a generator).
        system.set_seed(system.GetMyMutableContextFromRoot(root), generator())
    elif isinstance(system, Diagram):
        for subsystem in system.GetSystems():
            _reseed(subsystem, root, generator)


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


def check_integer(value, name: str, minimum: int = 0) -> int:
    """``value`` as an int, if it is an integer (not a bool) >= ``minimum`` (ValueError
    otherwise)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def declare_periodic_update(system, period: float, offset: float, update) -> None:
    """Declare ``update`` as ``system``'s periodic discrete update (``period``, first at
    ``offset``) and as its forced one, so that ``CalcForcedDiscreteVariableUpdate`` steps
    the system by one period's update (for stepping by hand in tests and replays)."""
    system.DeclarePeriodicDiscreteUpdateEvent(period, offset, update)
    system.DeclareForcedDiscreteUpdateEvent(update)
