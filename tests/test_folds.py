import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intentsim.diagrams.shared import folds as fo


def test_item_folds_are_stratified_and_partition_the_reaches():
    labels = np.repeat([0, 1, 2], 6)
    folds = fo.make_folds("item", labels, np.zeros(18, int), 3, seed=0)
    assert sorted(np.concatenate(folds).tolist()) == list(range(18))
    for f in folds:
        assert np.bincount(labels[f], minlength=3).tolist() == [2, 2, 2]
    # --cv item is today's stratified_folds, unchanged
    for a, b in zip(folds, fo.stratified_folds(labels, 3, 0), strict=True):
        assert np.array_equal(a, b)


@settings(max_examples=40, deadline=None)
@given(subjects=st.integers(2, 7), per_subject=st.integers(2, 6), num_folds=st.integers(2, 9),
       seed=st.integers(0, 50))
def test_no_subject_is_in_two_folds(subjects, per_subject, num_folds, seed):
    subject = np.repeat(np.arange(subjects), per_subject)
    labels = np.tile(np.arange(2), subjects * per_subject // 2 + 1)[:subject.size]
    labels[:2] = [0, 1]
    try:
        folds = fo.make_folds("subject", labels, subject, num_folds, seed, 2)
    except ValueError as e:  # only for a fold whose training side lacks an item
        assert "no training reach" in str(e)
        return
    assert len(folds) == min(num_folds, subjects)
    assert sorted(np.concatenate(folds).tolist()) == list(range(subject.size))
    seen = [set(subject[f]) for f in folds]
    for i in range(len(seen)):
        for j in range(i + 1, len(seen)):
            assert not seen[i] & seen[j]


def test_folds_at_least_subjects_is_leave_one_subject_out():
    subject = np.repeat([3, 5, 9], 4)
    labels = np.tile([0, 1], 6)
    folds = fo.make_folds("subject", labels, subject, 10, seed=1)
    assert sorted(len(set(subject[f])) for f in folds) == [1, 1, 1]


@pytest.mark.parametrize("folds, message", [(0, ">= 2"), (1, ">= 2"), (500, "at most 4"),
                                            (True, ">= 2"), (2.5, ">= 2")])
def test_bad_fold_counts_are_rejected(folds, message):
    labels = np.repeat([0, 1], 4)
    with pytest.raises(ValueError, match=message):
        fo.make_folds("item", labels, np.zeros(8, int), folds, 0)


def test_subject_cv_needs_two_subjects_and_every_item_in_training():
    with pytest.raises(ValueError, match="at least 2 subjects"):
        fo.make_folds("subject", np.array([0, 1]), np.array([4, 4]), 2, 0)
    # subject 1 is the only one with item 1: holding it out leaves no training reach of item 1
    with pytest.raises(ValueError, match="no training reach for item 1"):
        fo.make_folds("subject", np.array([0, 0, 1]), np.array([0, 0, 1]), 2, 0)
    with pytest.raises(ValueError, match="cv must be"):
        fo.make_folds("reach", np.array([0, 1]), np.array([0, 1]), 2, 0)
