"""PhaseHmmClassifier: online transport / positioning recognition from haptic symbols."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import DiscreteStateIndex, EventStatus, LeafSystem

from intentsim.systems.shared.hmm_forward import softmax_log_likelihoods
from intentsim.systems.shared.system_contexts import (
    check_integer,
    check_timing,
    declare_periodic_update,
)
from intentsim.systems.teleop.phase_hmm_bank import (
    DEFAULT_WINDOWS,
    PhaseHmmBank,
    PhaseState,
    check_windows,
    teleop_step,
)

#: Default polling period: the 1 kHz haptic clock.
DEFAULT_PERIOD = 1e-3

# One instance each instead of one per call (Drake copies the returned status).
_SUCCEEDED, _DID_NOTHING = EventStatus.Succeeded(), EventStatus.DidNothing()


class PhaseOutputs(NamedTuple):
    """The discrete-state groups behind a phase classifier's outputs, one output port each:
    what :class:`PhaseHmmClassifier` and
    :class:`~intentsim.systems.teleop.gaussian_phase_classifier.GaussianPhaseClassifier`
    share, so the assistance and the loggers wire to either alike."""

    log_likelihoods: int
    probabilities: int
    phase: int
    window: int

    @classmethod
    def declare(cls, system: LeafSystem) -> PhaseOutputs:
        """Declare the groups (before the first decision: log-likelihoods 0, uniform
        probabilities, undecided −1, no window 0) and their state output ports
        ``phase_probabilities``, ``predicted_phase``, ``log_likelihoods`` and
        ``deciding_window``. Plain ints: the handlers index with them at 1 kHz."""
        outputs = cls(int(system.DeclareDiscreteState(2)),
                      int(system.DeclareDiscreteState(softmax_log_likelihoods(np.zeros(2)))),
                      int(system.DeclareDiscreteState([-1.0])),
                      int(system.DeclareDiscreteState([0.0])))
        for name, index in (("phase_probabilities", outputs.probabilities),
                            ("predicted_phase", outputs.phase),
                            ("log_likelihoods", outputs.log_likelihoods),
                            ("deciding_window", outputs.window)):
            system.DeclareStateOutputPort(name, DiscreteStateIndex(index))
        return outputs

    def write(self, discrete_state, log_likelihoods, phase: float, window: float) -> None:
        """One decision: the deciding window's log-likelihoods, their softmax, the phase
        (−1: undecided) and the window's length."""
        discrete_state.set_value(self.log_likelihoods, log_likelihoods)
        discrete_state.set_value(self.probabilities, softmax_log_likelihoods(log_likelihoods))
        discrete_state.set_value(self.phase, [phase])
        discrete_state.set_value(self.window, [window])


class PhaseHmmClassifier(LeafSystem):
    """Recognises the task phase (Stefanov et al., section III.C) from the symbol stream
    by the phase model with the larger likelihood over the most decisive window.

    .. pydrake_system::

        name: PhaseHmmClassifier
        input_ports:
        - symbol
        - symbol_count
        output_ports:
        - phase_probabilities
        - predicted_phase
        - log_likelihoods
        - deciding_window

    The bank has 2 classes, 0 = transport, 1 = positioning. Every ``period``
    seconds (default 1 ms) the system polls ``symbol_count``; when it differs
    from the last value seen, the current ``symbol`` (an integer 0..M−1 held as
    a float) is processed once. If the count advanced by more than one between
    polls, the intermediate symbols were never seen; they are counted
    (:meth:`missed_symbols`) and only the present one is used. The last
    ``max(windows)`` symbols are kept; each new symbol forms windows of the
    last ``w`` symbols for every ``w`` in ``windows`` (default 8, 10, 12; the
    whole history while it is shorter), both models score each window (one
    backward sweep per model scores them all,
    :func:`~intentsim.systems.shared.hmm_forward.suffix_log_likelihoods`), and
    the window whose two log-likelihoods differ most decides
    (:func:`~intentsim.systems.teleop.phase_hmm_bank.decide_by_windows`).

    Outputs: that window's ``log_likelihoods`` (2), their softmax
    ``phase_probabilities``, ``predicted_phase`` (argmax, or −1 while fewer
    than ``min_symbols`` symbols, default ``min(windows)``, have arrived), and
    ``deciding_window`` (its length; 0 before the first symbol). A symbol that
    is not an integer in [0, M), or a count that decreases, stops the
    simulation with a ValueError naming the value and the time. Unseen (valid)
    symbols are harmless: the bank's scoring models are smoothed.

    The 1 kHz poll is cheap when no symbol arrived (it reads ``symbol_count``
    and one state value and returns DidNothing); the outputs are computed once
    per symbol and held in state, so every output is a state output port (no
    direct feedthrough). The update also runs as a forced discrete update, so
    ``CalcForcedDiscreteVariableUpdate`` steps the classifier by one poll.
    """

    def __init__(self, bank: PhaseHmmBank, *, period: float = DEFAULT_PERIOD,
                 offset: float = 0.0, windows=DEFAULT_WINDOWS, min_symbols: int | None = None):
        """
        Args:
            bank: the two phase models.
            period: polling period in seconds (default 1 ms).
            offset: time of the first poll (s), in [0, period).
            windows: window lengths (default (8, 10, 12)).
            min_symbols: symbols before the first decision (default ``min(windows)``).
        """
        super().__init__()
        if not isinstance(bank, PhaseHmmBank):
            raise TypeError(f"bank must be a PhaseHmmBank, got {type(bank).__name__}")
        period, offset = check_timing(period, offset)
        windows = check_windows(windows)
        self._min_symbols = check_integer(
            min(windows) if min_symbols is None else min_symbols, "min_symbols", 1)
        self._bank = bank
        self._period = period
        self._windows = windows
        self._symbol = self.DeclareVectorInputPort("symbol", 1)
        self._symbol_count = self.DeclareVectorInputPort("symbol_count", 1)
        # Plain ints: the handlers index with them at 1 kHz.
        self._history_index = int(self.DeclareDiscreteState(max(windows)))
        # The outputs, computed once per symbol.
        self._outputs = PhaseOutputs.declare(self)
        # [symbols processed, last symbol_count seen, symbols missed]
        self._count_index = int(self.DeclareDiscreteState(3))
        declare_periodic_update(self, self._period, offset, self._update)

    # ------------------------------------------------------------ accessors

    @property
    def bank(self) -> PhaseHmmBank:
        return self._bank

    @property
    def period(self) -> float:
        return self._period

    @property
    def windows(self) -> tuple[int, ...]:
        return self._windows

    def observation_count(self, context) -> int:
        """Symbols processed so far."""
        return int(context.get_discrete_state(self._count_index).value()[0])

    def missed_symbols(self, context) -> int:
        """Symbol events that came and went between two polls."""
        return int(context.get_discrete_state(self._count_index).value()[2])

    # ------------------------------------------------------------ update

    def _update(self, context, discrete_state):
        # Runs at 1 kHz and most polls find no new symbol: poll with two scalar reads.
        # discrete_state arrives holding the current state (Drake's LeafSystem dispatch).
        seen = self._symbol_count.Eval(context)[0]
        if seen == discrete_state.value(self._count_index)[1]:
            return _DID_NOTHING
        return self._process_symbol(context, discrete_state, float(seen))

    def _process_symbol(self, context, discrete_state, seen: float):
        count, last_seen, missed = discrete_state.value(self._count_index).tolist()
        t = context.get_time()
        if not (math.isfinite(seen) and seen == round(seen) and seen > last_seen):
            raise ValueError(
                f"PhaseHmmClassifier: symbol_count must be an integer that only increases; got "
                f"{seen!r} after {last_seen!r} at t = {t:.6f} s"
            )
        symbol = float(self._symbol.Eval(context)[0])
        state = PhaseState(
            log_likelihoods=discrete_state.value(self._outputs.log_likelihoods).copy(),
            count=int(count),
            history=discrete_state.value(self._history_index).copy(),
        )
        try:
            new, window = teleop_step(self._bank, state, symbol, self._windows)
        except ValueError as e:
            message = f"PhaseHmmClassifier: bad symbol {symbol!r} at t = {t:.6f} s: {e}"
            raise ValueError(message) from None
        ll = new.log_likelihoods
        if new.count >= self._min_symbols:
            phase = float(np.argmax(ll))  # ties: the lower index
        else:
            phase = -1.0
        discrete_state.set_value(self._history_index, new.history)
        self._outputs.write(discrete_state, ll, phase, float(window))
        discrete_state.set_value(
            self._count_index, [float(new.count), seen, missed + (seen - last_seen - 1)]
        )
        return _SUCCEEDED
