"""Cross-validation, the rank check and the state-count selection of the phase HMMs."""

import numpy as np
import pytest
from test_teleop_hmm_fit import M, known_sequences

from intentsim.diagrams.teleop import hmm_cv as tc


@pytest.fixture(scope="module")
def known():
    return known_sequences()


def test_transition_rank():
    assert tc.transition_rank(np.eye(3))[0] == 3
    duplicate = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.2, 0.3, 0.5]])
    rank, smallest = tc.transition_rank(duplicate)
    assert rank == 2 and smallest < 1e-12
    nearly = duplicate + np.array([[0, 0, 0], [1e-4, -1e-4, 0], [0, 0, 0]])
    assert tc.transition_rank(nearly)[0] == 2  # below the stated tolerance 1e-3


def report(acc, full):
    return {str(n): {"mean_accuracy": a, "full_rank": f}
            for n, a, f in zip((3, 4, 5), acc, full, strict=True)}


def test_select_state_count():
    assert tc.select_state_count(report([0.97, 0.98, 0.99], [True] * 3))[0] == 3
    assert tc.select_state_count(report([0.90, 0.99, 0.99], [True] * 3))[0] == 4
    # 5 states lose rank: the region is 3..4 whatever 5's accuracy.
    n, why = tc.select_state_count(report([0.90, 0.91, 1.0], [True, True, False]))
    assert n == 3  # the message says why the better 5 is not taken
    assert "of 3-4 states" in why and "5 states score 1.000 but their transition" in why
    n, why = tc.select_state_count(report([0.8, 0.9, 1.0], [False] * 3))
    assert n == 3 and "no state count" in why


def test_cross_validation_on_known_models(known):
    sequences, _, _ = known
    few = {p: s[:12] for p, s in sequences.items()}  # 3 folds of 4 per phase
    cv = tc.cross_validate(few, M, state_counts=(3,), restarts=1)
    cell = cv["3"]
    assert cell["mean_accuracy"] >= 0.95
    assert len(cell["folds"]) == 3
    fold = cell["folds"][0]
    assert np.shape(fold["validation_log_likelihoods"]["transport"]) == (4, 2)
    assert np.all(np.isfinite(fold["validation_log_likelihoods"]["positioning"]))
