"""The small LeafSystem helpers of systems/shared/system_contexts.py."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus, LeafSystem

from intentsim.systems.shared.system_contexts import check_integer, declare_periodic_update


def test_check_integer():
    assert check_integer(3, "n") == 3 and type(check_integer(np.int64(3), "n")) is int
    assert check_integer(0, "n") == 0 and check_integer(5, "n", minimum=5) == 5
    for bad in (-1, 2.0, True, "3", None):
        with pytest.raises(ValueError, match=r"n must be an integer >= 0"):
            check_integer(bad, "n")
    with pytest.raises(ValueError, match=r"min_symbols must be an integer >= 1, got 0"):
        check_integer(0, "min_symbols", 1)


class Counter(LeafSystem):
    def __init__(self, period, offset):
        super().__init__()
        self.index = self.DeclareDiscreteState(1)
        declare_periodic_update(self, period, offset, self._update)

    def _update(self, context, state):
        state.get_mutable_vector(self.index).SetAtIndex(
            0, context.get_discrete_state(self.index).GetAtIndex(0) + 1)
        return EventStatus.Succeeded()


def test_declare_periodic_update_is_periodic_and_forced():
    system = Counter(0.1, 0.05)
    simulator = Simulator(system)
    simulator.AdvanceTo(0.42)  # updates at 0.05, 0.15, 0.25, 0.35
    assert simulator.get_context().get_discrete_state(system.index).GetAtIndex(0) == 4
    context = system.CreateDefaultContext()
    state = system.AllocateDiscreteVariables()
    system.CalcForcedDiscreteVariableUpdate(context, state)  # the same handler, by hand
    assert state.get_vector(system.index).GetAtIndex(0) == 1
