"""BaselineEstimator: the shell the trivial intent estimators share (not a system on its own).

A baseline is a pure estimate of the current measurement and a small memory
of past ones (:mod:`~intentsim.systems.prosthesis.baseline_estimators_core`);
this shell declares the estimator port contract around it, holds memory and
estimate in discrete state, and skips frames without a measurement, so each
subclass only says what its memory is and how one frame updates it.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from intentsim.systems.prosthesis import baseline_estimators_core as core
from intentsim.systems.prosthesis.scene import Scene
from intentsim.systems.shared.system_contexts import check_timing, declare_periodic_update


def declare_estimate_outputs(system: LeafSystem, num_probabilities: int, period: float,
                             offset: float, update) -> dict:
    """Declare on ``system`` the estimator contract as state outputs (uniform
    probabilities over K items, or K + 1 with "no item" last; −1, −1 before the first
    decision) and ``update`` as its periodic (``period``, ``offset``) and forced discrete
    update; returns {port name: state index}."""
    outputs = {
        "item_probabilities": system.DeclareDiscreteState(
            BasicVector(core.uniform(num_probabilities))),
        "predicted_item": system.DeclareDiscreteState(BasicVector([-1.0])),
        "time_to_arrive": system.DeclareDiscreteState(BasicVector([-1.0])),
    }
    declare_periodic_update(system, period, offset, update)
    for name, index in outputs.items():
        system.DeclareStateOutputPort(name, index)
    return outputs


def write_estimate(discrete_state, outputs: dict, estimate) -> None:
    """Write a :class:`core.Estimate` into the states :func:`declare_estimate_outputs` made."""
    for name, value in core.contract_values(estimate).items():
        discrete_state.get_mutable_vector(outputs[name]).SetFromVector(value)


class BaselineEstimator(LeafSystem):
    """Estimator contract over ``_estimate(memory, z, t) -> (memory, core.Estimate)``.

    Every ``period`` seconds, at ``offset``, a frame with a valid ``measurement``
    (``measurement_valid`` > 0.5 or unconnected, every coordinate finite)
    updates the memory and the three outputs; any other frame leaves the whole
    state as it is. Outputs are state outputs (no direct feedthrough); before
    the first decision the probabilities are uniform and ``predicted_item``
    and ``time_to_arrive`` are −1. The update is also a forced discrete update,
    so ``CalcForcedDiscreteVariableUpdate`` steps the system by one frame.
    """

    def __init__(self, scene: Scene, memory, *, period: float, offset: float,
                 no_item: bool = False):
        super().__init__()
        self._items = core.check_items(scene.item_positions)
        # K probabilities, or K + 1 for an estimator that judges "no item" (the last one)
        self._num_probabilities = len(self._items) + int(no_item)
        self._period, offset = check_timing(period, offset)
        self._measurement = self.DeclareVectorInputPort("measurement", 3)
        self._valid = self.DeclareVectorInputPort("measurement_valid", 1)
        self._initial_memory = np.asarray(memory, dtype=float)
        self._memory_index = self.DeclareDiscreteState(
            BasicVector(self._initial_memory)) if self._initial_memory.size else None
        self._outputs = declare_estimate_outputs(self, self._num_probabilities, self._period,
                                                 offset, self._update)

    @property
    def period(self) -> float:
        return self._period

    def memory(self, context) -> np.ndarray:
        """The stored memory vector in ``context`` (this system's own context; a copy)."""
        if self._memory_index is None:
            return np.zeros(0)
        return context.get_discrete_state(self._memory_index).get_value().copy()

    def reset(self, context) -> None:
        """Forget the reach in ``context`` (this system's own context): undecided again."""
        if self._memory_index is not None:
            context.SetDiscreteState(self._memory_index, self._initial_memory)
        context.SetDiscreteState(self._outputs["item_probabilities"],
                                 core.uniform(self._num_probabilities))
        context.SetDiscreteState(self._outputs["predicted_item"], [-1.0])
        context.SetDiscreteState(self._outputs["time_to_arrive"], [-1.0])

    def _estimate(self, memory: np.ndarray, z: np.ndarray, t: float):
        raise NotImplementedError

    def _update(self, context, discrete_state):
        z = self._measurement.Eval(context)
        flag = self._valid.Eval(context)[0] if self._valid.HasValue(context) else None
        if not core.is_valid_measurement(z, flag):
            return EventStatus.DidNothing()
        memory, estimate = self._estimate(self.memory(context), z, context.get_time())
        if self._memory_index is not None:
            discrete_state.get_mutable_vector(self._memory_index).SetFromVector(memory)
        write_estimate(discrete_state, self._outputs, estimate)
        return EventStatus.Succeeded()
