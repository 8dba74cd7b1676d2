"""The classifier replayed over a recorded symbol stream equals the diagram's own."""

import copy
import dataclasses

import numpy as np
import pytest

from intentsim.diagrams.teleop import replay as teleop_replay
from intentsim.diagrams.teleop import window_selection as teleop_window_selection
from intentsim.diagrams.teleop.diagram import build_teleop_diagram, simulate_teleop
from intentsim.diagrams.teleop.hmm_recording import load_cli_scenario


def _run(windows, min_symbols=0, duration=10.0, seed=5):
    s = copy.deepcopy(load_cli_scenario(None))
    s.seed, s.duration, s.log_period = seed, duration, s.interface.period
    s.classifier = dataclasses.replace(s.classifier, windows=list(windows),
                                       min_symbols=min_symbols)
    return s, simulate_teleop(build_teleop_diagram(s))


@pytest.fixture(scope="module")
def recorded():
    """A run under the shipped windows and its bank."""
    scenario, run = _run((2, 3, 4))
    return run, teleop_replay.scenario_bank(scenario)


@pytest.mark.parametrize("windows, min_symbols", [((8, 10, 12), 0), ((3, 5), 1)])
def test_replay_equals_the_diagram_sample_for_sample(windows, min_symbols):
    scenario, run = _run(windows, min_symbols)
    assert run.symbols.size > 20  # enough symbols to exercise every window
    bank = teleop_replay.scenario_bank(scenario)
    # min_symbols as the scenario has it (0: the shortest window), as the diagram reads it.
    replay = teleop_replay.replayed_run(run, bank, windows, min_symbols)
    np.testing.assert_array_equal(replay["predicted_phase"], run["predicted_phase"])


def test_replay_under_other_windows_changes_the_decisions_only(recorded):
    run, bank = recorded
    np.testing.assert_array_equal(
        teleop_replay.replayed_run(run, bank, (2, 3, 4), 2)["predicted_phase"],
        run["predicted_phase"])
    replay = teleop_replay.replayed_run(run, bank, (8, 10, 12), 8)
    _, paper = _run((8, 10, 12))
    np.testing.assert_array_equal(replay["predicted_phase"], paper["predicted_phase"])
    np.testing.assert_array_equal(replay["true_phase"], run["true_phase"])


def test_no_symbols_means_undecided_throughout(recorded):
    run, bank = recorded
    empty = dataclasses.replace(run, symbol_times=np.zeros(0), symbols=np.zeros(0, int))
    replay = teleop_replay.replayed_run(empty, bank, (2, 3, 4), 2)
    assert np.all(replay["predicted_phase"] == -1)


def test_decisions_wait_for_min_symbols(recorded):
    run, bank = recorded
    phases = teleop_replay.decisions(bank, run.symbols[:5], (2, 3, 4), 3)
    assert list(phases[:2]) == [-1, -1] and set(phases[2:]) <= {0, 1}
    # 0, as in a scenario: the shortest window (2 symbols), as the diagram's classifier.
    phases = teleop_replay.decisions(bank, run.symbols[:5], (2, 3, 4), 0)
    assert phases[0] == -1 and set(phases[1:]) <= {0, 1}
    np.testing.assert_array_equal(phases,
                                  teleop_replay.decisions(bank, run.symbols[:5], (2, 3, 4), 2))
    with pytest.raises(ValueError, match="min_symbols"):
        teleop_replay.decisions(bank, run.symbols[:5], (2, 3, 4), -1)


def test_candidates_by_hand():
    got = teleop_window_selection.candidate_windows(longest=4)
    shapes = {(2,), (3,), (4,), (2, 3), (3, 4), (2, 3, 4), (2, 4)}
    assert sorted(got) == sorted((w, m) for w in shapes for m in range(1, w[0] + 1))


def test_selection_picks_the_better_candidate(recorded):
    run, bank = recorded
    candidates = [((8, 10, 12), 8), ((2, 3, 4), 2)]
    windows, min_symbols, table = teleop_window_selection.select_windows([run], bank,
                                                                          candidates)
    rates = {tuple(r["windows"]): r["recognition_rate"] for r in table}
    assert rates[windows] == max(rates.values())
    assert table[0]["windows"] == list(windows) and table[0]["min_symbols"] == min_symbols
