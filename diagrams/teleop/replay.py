"""The online phase classifier replayed over a recorded symbol stream.

The classifier is event-based: its decision after each symbol depends only on
the symbols so far, and the operator does not feel it. So a run logged at the
haptic rate can be re-scored under other ``windows`` / ``min_symbols`` without
simulating again: :func:`replayed_run` gives the ``predicted_phase`` that
:class:`~intentsim.systems.teleop.phase_hmm_classifier.PhaseHmmClassifier`
would have logged (sample for sample; a test checks it against the diagram).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import TeleopRun, build_teleop_diagram
from intentsim.systems.teleop.phase_hmm_bank import PhaseHmmBank, initial_phase_state, teleop_step

#: The symbol emitted at tick t is read by the classifier at t + 1 ms and logged at
#: t + 2 ms (each stage reads the previous one's state output; loggers publish
#: before the updates of their tick).
DECISION_DELAY_TICKS = 2


def decisions(bank: PhaseHmmBank, symbols, windows, min_symbols: int) -> np.ndarray:
    """The classifier's ``predicted_phase`` after each symbol of ``symbols``, under
    ``windows`` and ``min_symbols`` as a scenario's ``!HmmBank`` has them (0: the
    shortest window, :func:`~intentsim.diagrams.teleop.scenario.decision_min_symbols`)."""
    first = ts.decision_min_symbols(windows, min_symbols)
    state = initial_phase_state(max(windows))
    out = np.empty(len(symbols), dtype=int)
    for k, symbol in enumerate(symbols):
        state, _ = teleop_step(bank, state, int(symbol), windows)
        out[k] = int(np.argmax(state.log_likelihoods)) if state.count >= first else -1
    return out


def replayed_run(run: TeleopRun, bank: PhaseHmmBank, windows, min_symbols: int) -> TeleopRun:
    """``run`` (logged at the haptic rate) with the ``predicted_phase`` the classifier
    would have logged under ``windows`` and ``min_symbols`` (as in :func:`decisions`)."""
    period = run.scenario.interface.period
    phases = decisions(bank, run.symbols, windows, min_symbols)
    effective = run.symbol_times + DECISION_DELAY_TICKS * period
    rows = np.searchsorted(effective, run.times + 0.5 * period, side="right") - 1
    predicted = np.full(run.times.shape, -1)
    predicted[rows >= 0] = phases[rows[rows >= 0]]
    return dataclasses.replace(run, signals={**run.signals, "predicted_phase": predicted})


def scenario_bank(scenario: ts.TeleopScenario) -> PhaseHmmBank:
    """The phase model bank the scenario's classifier loads."""
    classifier = build_teleop_diagram(scenario).classifier
    if classifier is None:
        raise ValueError("classifier: choosing windows needs a !HmmBank classifier")
    return classifier.bank
