"""Tests of cross-validating one configuration: the training data and item / subject folds."""

import numpy as np
import pytest
from test_prosthesis_hmm_fit import FAST, default_scene, synthetic_data

from intentsim.diagrams.prosthesis import hmm_cv as cv
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.prosthesis.hmm_fit import (
    ESTEPS,
    TrainingOptions,
    derived_seed,
    train_bank,
)
from intentsim.diagrams.prosthesis.hmm_scoring import classification_error
from intentsim.diagrams.shared.folds import stratified_folds, subject_folds


@pytest.fixture(scope="module")
def data():
    return synthetic_data(default_scene())


def by_hand(data, folds, warmup):
    """Each fold's test error, trained and scored as cross_validate documents it."""
    errors = []
    for f, test in enumerate(folds):
        train = np.setdiff1d(np.arange(data.num_reaches), test)
        bank = train_bank([data.t[r] for r in train], [data.z[r] for r in train],
                          data.labels[train], data.scene, 3, 1, 1,
                          seed=derived_seed(0, 3, 1, f), options=FAST)
        errors.append(classification_error(bank, [data.z[r] for r in test], data.labels[test],
                                           warmup=warmup))
    return errors


@pytest.mark.parametrize("mode", ["item", "subject"])
def test_folds_and_errors_follow_the_cv_mode(data, mode):
    cell = cv.cross_validate(data, 3, 1, 1, n_folds=3, options=FAST, warmup=5, cv=mode)
    folds = (stratified_folds(data.labels, 3, 0) if mode == "item"
             else subject_folds(data.subjects, 3, 0))
    if mode == "subject":  # no subject in both a training and a test fold
        for test in folds:
            train = np.setdiff1d(np.arange(data.num_reaches), test)
            assert not set(data.subjects[test]) & set(data.subjects[train])
    assert [f["test"] for f in cell["folds"]] == by_hand(data, folds, 5)
    for split in ("train_error", "test_error"):
        assert set(cell[split]) == {"100", "75", "50"}
    with pytest.raises(ValueError, match="cv must be one of"):
        cv.cross_validate(data, 3, 1, 1, n_folds=3, options=FAST, cv="day")


def test_reach_data_from_a_dataset_keeps_the_subjects():
    dataset = generate_prosthesis_dataset(num_subjects=2, reaches_per_subject=4, seed=0)
    data = cv.ReachData.from_dataset(dataset)
    np.testing.assert_array_equal(data.subjects, dataset.subject)
    np.testing.assert_array_equal(data.labels, dataset.label)
    assert data.num_reaches == dataset.num_reaches == len(data.t) == len(data.z)
    assert len(data.fingerprint) == 64
    with pytest.raises(ValueError, match="one of each per reach"):
        cv.ReachData(data.t, data.z, data.labels, data.subjects[:3], data.scene, "x")


@pytest.mark.parametrize("n_states", [2, 12])  # both recursions of the batched E-step
def test_the_batched_estep_gives_the_cells_of_hmmlearns(data, n_states):
    cells = {estep: cv.cross_validate(data, 3, n_states, 2, n_folds=3, warmup=5,
                                      options=TrainingOptions(n_iter=15, estep=estep))
             for estep in ESTEPS}
    for fold_log, fold_batched in zip(cells["log"]["folds"], cells["batched"]["folds"],
                                      strict=True):
        for split in ("train", "test"):
            for basis, value in fold_log[split].items():
                assert fold_batched[split][basis] == pytest.approx(value, abs=1e-12)
