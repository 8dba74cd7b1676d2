"""Cross-validation folds over reaches: stratified by item, or grouped by subject.

Every evaluation and training grid of the prosthesis side draws its folds
here, so ``evaluate prosthesis --cv subject`` and ``train prosthesis-hmm --cv
subject`` hold out the same people.

* ``"item"``: folds stratified by intended item, reaches shuffled with the
  seed (each item's reaches dealt round-robin over the folds). A subject's
  reaches fall into several folds: the model has seen the person it is tested
  on.
* ``"subject"``: no subject is in both a training and a test fold. Subjects
  are shuffled with the seed and dealt round-robin over the folds; with
  ``num_folds`` at least the number of subjects, every subject is a fold of
  its own (leave-one-subject-out).
"""

from __future__ import annotations

import numpy as np

CV_MODES = ("item", "subject")


def stratified_folds(labels: np.ndarray, num_folds: int, seed: int) -> list[np.ndarray]:
    """Reach indices of each fold, stratified by item, shuffled with ``seed``."""
    rng = np.random.default_rng([seed, 0xF01D])
    folds = [[] for _ in range(num_folds)]
    for item in np.unique(labels):
        members = rng.permutation(np.flatnonzero(labels == item))
        for i, r in enumerate(members):
            folds[i % num_folds].append(int(r))
    return [np.sort(np.array(f, dtype=int)) for f in folds]


def subject_folds(subjects: np.ndarray, num_folds: int, seed: int) -> list[np.ndarray]:
    """Reach indices of each fold, whole subjects per fold (leave-one-subject-out when
    ``num_folds`` >= the number of subjects)."""
    people = np.unique(subjects)
    order = np.random.default_rng([seed, 0x5B]).permutation(people)
    count = min(num_folds, people.size)
    groups = [order[i::count] for i in range(count)]
    return [np.sort(np.flatnonzero(np.isin(subjects, g))) for g in groups]


def make_folds(cv: str, labels, subjects, num_folds: int, seed: int,
               num_items: int | None = None) -> list[np.ndarray]:
    """The test reaches of each fold; raises ValueError where a fold could not be trained.

    Every training split must hold every item (a bank needs one model per item),
    and every test fold must be non-empty.
    """
    labels, subjects = np.asarray(labels), np.asarray(subjects)
    if cv not in CV_MODES:
        raise ValueError(f"cv must be one of {CV_MODES}, got {cv!r}")
    if isinstance(num_folds, bool) or not isinstance(num_folds, (int, np.integer)) \
            or num_folds < 2:
        raise ValueError(f"folds must be an integer >= 2, got {num_folds!r}")
    num_items = int(labels.max()) + 1 if num_items is None else num_items
    counts = np.bincount(labels, minlength=num_items)
    if cv == "item":
        if num_folds > counts.min():
            raise ValueError(f"{num_folds} folds stratified by item: the rarest item has "
                             f"{counts.min()} reaches, so at most {counts.min()} folds "
                             "(each fold tests every item)")
        folds = stratified_folds(labels, num_folds, seed)
    else:
        if np.unique(subjects).size < 2:
            raise ValueError("folds grouped by subject need reaches from at least 2 subjects")
        folds = subject_folds(subjects, num_folds, seed)
    everything = np.arange(labels.size)
    for f, test in enumerate(folds):
        missing = np.flatnonzero(np.bincount(labels[np.setdiff1d(everything, test)],
                                             minlength=num_items) == 0)
        if missing.size:
            raise ValueError(f"fold {f + 1} of {len(folds)} leaves no training reach for item "
                             f"{int(missing[0])}")
    return folds
