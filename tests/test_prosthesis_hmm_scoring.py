"""Tests of scoring an item bank on reaches: online predictions and the per-basis error."""

import numpy as np
import pytest
from test_prosthesis_hmm_fit import (
    FAST,
    default_scene,
    small_bank,
    synthetic_data,
    synthetic_reaches,
)

from intentsim.diagrams.prosthesis import hmm_scoring as sc
from intentsim.diagrams.prosthesis.hmm_fit import train_bank


@pytest.fixture(scope="module")
def scene():
    return default_scene()


@pytest.fixture(scope="module")
def data(scene):
    return synthetic_data(scene)


@pytest.fixture(scope="module")
def bank(data):
    return small_bank(data)


def test_held_out_reaches_are_classified(data, scene):
    t, z, labels = synthetic_reaches(scene, per_item=3, seed=9)
    trained = train_bank(data.t, data.z, data.labels, scene, 3, 2, 1, seed=0, options=FAST)
    error = sc.classification_error(trained, z, labels, warmup=10)
    assert set(error) == {"100", "75", "50"}
    assert error["50"] < 0.2 and error["100"] < 0.4
    assert error["50"] <= error["100"] + 0.05  # later frames carry more information


def test_online_predictions_hold_through_dropped_frames(bank, scene):
    t, z, labels = synthetic_reaches(scene, per_item=1, dropout=0.0, seed=3)
    reach = z[2].copy()
    reach[0] = np.nan
    reach[10:13] = np.nan
    pred = sc.online_predictions(bank, reach)
    assert pred[0] == -1 and pred.shape == (len(reach),)
    assert np.all(pred[10:13] == pred[9])
    assert np.all((pred[1:] >= 0) & (pred[1:] < 4))


def test_classification_error_is_the_mean_per_reach_error(bank, scene):
    _, z, labels = synthetic_reaches(scene, per_item=1, seed=4)
    warmup = 5
    expected = []
    for reach, label in zip(z, labels, strict=True):
        pred = sc.online_predictions(bank, reach)
        start = max(int(np.floor(0.5 * len(pred) + 1e-9)), warmup)
        expected.append(np.mean(pred[start:] != label))
    assert sc.classification_error(bank, z, labels, warmup=warmup)["50"] == pytest.approx(
        np.mean(expected))
    # The default warm-up is the particle filter's T+Q.
    assert sc.DEFAULT_WARMUP == 25
    assert sc.classification_error(bank, z, labels) == sc.classification_error(
        bank, z, labels, warmup=25)


def test_short_reaches_are_left_out_of_the_error(bank, scene):
    _, z, labels = synthetic_reaches(scene, per_item=1, seed=6)
    full = sc.classification_error(bank, z, labels, warmup=5)
    short = [reach[:4] for reach in z]  # shorter than the 5 warm-up frames
    assert sc.classification_error(bank, z + short, np.concatenate([labels, labels]),
                                   warmup=5) == full
    assert sc.classification_error(bank, short, labels, warmup=5) == {
        "100": None, "75": None, "50": None}
    assert sc.online_predictions(bank, z[0][:1]).shape == (1,)
