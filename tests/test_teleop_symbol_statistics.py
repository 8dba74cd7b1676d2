"""The simulated operator and sensing give the paper's symbol statistics (section III.C:
"typical datasets for positioning result in a length of 10-12 symbols, and datasets for
transportation in 8-10"), on the training protocol's first recording."""

import numpy as np
import pytest

from intentsim.diagrams.teleop.diagram import build_teleop_diagram, simulate_teleop
from intentsim.diagrams.teleop.hmm_recording import (
    TRAINING_SEED_BASE,
    load_cli_scenario,
    recording_scenario,
    task_sequences,
)
from intentsim.systems.teleop.operator_planning import POSITIONING, TRANSPORT

PAPER_RANGE = {TRANSPORT: (8, 10), POSITIONING: (10, 12)}


@pytest.fixture(scope="module")
def tasks():
    scenario = recording_scenario(load_cli_scenario(None), TRAINING_SEED_BASE)
    return task_sequences(simulate_teleop(build_teleop_diagram(scenario)))


def test_fixed_seed_phases_are_in_the_paper_ranges(tasks):
    for phase, (lo, hi) in PAPER_RANGE.items():
        first = next(symbols for p, symbols, _, _ in tasks if p == phase)
        assert lo <= len(first) <= hi, (phase, len(first))


def test_one_minute_of_tasks_has_the_paper_medians_and_no_long_tail(tasks):
    for phase, (lo, hi) in PAPER_RANGE.items():
        lengths = np.array([len(s) for p, s, _, _ in tasks if p == phase])
        assert lengths.size >= 5
        assert lo <= np.median(lengths) <= hi, (phase, lengths)
        assert lengths.max() < 4 * np.median(lengths)
    # Transport is the shorter phase, as in the paper (the old operator had it reversed).
    t = np.median([len(s) for p, s, _, _ in tasks if p == TRANSPORT])
    p = np.median([len(s) for p, s, _, _ in tasks if p == POSITIONING])
    assert t < p
