"""OracleEstimator: the ground truth in the estimator port contract (a reference, not a method)."""

from __future__ import annotations

from pydrake.systems.framework import EventStatus, LeafSystem

from intentsim.systems.prosthesis import baseline_estimators_core as core
from intentsim.systems.prosthesis.baseline_estimator import (
    declare_estimate_outputs,
    write_estimate,
)
from intentsim.systems.shared.system_contexts import check_timing


class OracleEstimator(LeafSystem):
    """Outputs the true intended item (probability 1) and the true time to arrive,
    so that a consumer of an estimate (the grasp controller) can be scored against
    the best any estimator could tell it.

    It reads the source's ground truth instead of a measurement: the builder wires
    a system with ``intended_item`` / ``true_time_to_arrive`` inputs to the
    source's ``intended_item`` / ``time_to_arrive`` ports.

    .. pydrake_system::

        name: OracleEstimator
        input_ports:
        - intended_item
        - true_time_to_arrive
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive

    Every ``period`` seconds at ``offset`` (where the estimators update) the state
    takes :func:`~intentsim.systems.prosthesis.baseline_estimators_core.oracle_estimate`
    of the inputs; outputs are state outputs, as an estimator's. It decides from its
    first frame: :attr:`warmup_frames` is 0.
    """

    def __init__(self, num_items: int, *, period: float = 1.0 / 30.0, offset: float = 0.002):
        super().__init__()
        if int(num_items) != num_items or num_items < 2:
            raise ValueError(f"num_items must be an integer >= 2, got {num_items!r}")
        self._k = int(num_items)
        period, offset = check_timing(period, offset)
        self._item = self.DeclareVectorInputPort("intended_item", 1)
        self._tta = self.DeclareVectorInputPort("true_time_to_arrive", 1)
        self._outputs = declare_estimate_outputs(self, self._k, period, offset, self._update)

    @property
    def warmup_frames(self) -> int:
        return 0

    def _update(self, context, discrete_state):
        estimate = core.oracle_estimate(self._k, self._item.Eval(context)[0],
                                        self._tta.Eval(context)[0])
        write_estimate(discrete_state, self._outputs, estimate)
        return EventStatus.Succeeded()
