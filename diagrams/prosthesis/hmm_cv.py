"""Cross-validating one prosthesis HMM configuration (one cell of the training grid).

Folds come from :func:`~intentsim.diagrams.shared.folds.make_folds`, the
same as ``intentsim evaluate prosthesis`` draws: ``cv="item"`` (the default)
stratifies by item (:func:`~intentsim.diagrams.shared.folds.stratified_folds`;
a subject's reaches then appear in training and test folds, as the paper does
not say otherwise), ``cv="subject"`` holds out whole subjects. In every fold a
bank is trained on the other folds
(:func:`~intentsim.diagrams.prosthesis.hmm_fit.train_bank`, seed a
function of (seed, feature set, N_M, fold)) and scored on its training and test
reaches (:func:`~intentsim.diagrams.prosthesis.hmm_scoring.classification_error`,
the first ``warmup`` frames excluded). Reported errors are means over folds.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time

import numpy as np

from intentsim.diagrams.prosthesis import metrics
from intentsim.diagrams.prosthesis.hmm_fit import (
    DEFAULT_OPTIONS,
    TrainingOptions,
    derived_seed,
    train_bank,
)
from intentsim.diagrams.prosthesis.hmm_scoring import (
    DEFAULT_WARMUP,
    classification_error,
)
from intentsim.diagrams.shared.folds import make_folds


@dataclasses.dataclass
class ReachData:
    """What training needs from a reach dataset (picklable, for worker processes).

    ``fingerprint`` identifies the recordings (times, positions, offsets,
    labels, scene); the subjects enter a checkpoint's fingerprint when folds
    are grouped by them.
    """

    t: list[np.ndarray]
    z: list[np.ndarray]
    labels: np.ndarray
    subjects: np.ndarray
    scene: object
    fingerprint: str

    def __post_init__(self):
        self.labels = np.asarray(self.labels)
        self.subjects = np.asarray(self.subjects)
        if not (len(self.t) == len(self.z) == self.labels.size == self.subjects.size):
            raise ValueError(f"{len(self.t)} time arrays, {len(self.z)} position arrays, "
                             f"{self.labels.size} labels and {self.subjects.size} subjects: "
                             "need one of each per reach")

    @classmethod
    def from_dataset(cls, dataset) -> ReachData:
        """From a :class:`~intentsim.systems.prosthesis.reach_dataset.ReachDataset`."""
        t, z = zip(*(dataset.reach(r) for r in range(dataset.num_reaches)), strict=True)
        digest = hashlib.sha256()
        for array in (dataset.t, dataset.z, dataset.offsets, dataset.label):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(dataset.scene.to_yaml(grasps=False).encode())  # the HMM sees no grasps
        return cls(list(t), list(z), np.asarray(dataset.label), np.asarray(dataset.subject),
                   dataset.scene, digest.hexdigest())

    @property
    def num_reaches(self) -> int:
        return len(self.labels)


def cross_validate(data: ReachData, feature_set: int, n_states: int, n_restarts: int,
                   seed: int = 0, n_folds: int = 5, options: TrainingOptions = DEFAULT_OPTIONS,
                   warmup: int = DEFAULT_WARMUP, cv: str = "item") -> dict:
    """One grid cell: train and test error of every fold, and their means."""
    start = time.perf_counter()
    folds = []
    tests = make_folds(cv, data.labels, data.subjects, n_folds, seed,
                       num_items=data.scene.num_items)
    for f, test in enumerate(tests):
        train = np.setdiff1d(np.arange(data.num_reaches), test)
        bank = train_bank([data.t[r] for r in train], [data.z[r] for r in train],
                          data.labels[train], data.scene, feature_set, n_states, n_restarts,
                          seed=derived_seed(seed, feature_set, n_states, f), options=options)
        items = data.scene.item_positions  # a candidate bank has none of its own
        folds.append({
            "train": classification_error(bank, [data.z[r] for r in train], data.labels[train],
                                          items, warmup=warmup),
            "test": classification_error(bank, [data.z[r] for r in test], data.labels[test],
                                         items, warmup=warmup),
        })

    def fold_mean(split, basis):
        values = [f[split][basis] for f in folds if f[split][basis] is not None]
        return float(np.mean(values)) if values else None  # None: no reach long enough

    mean = {split: {b: fold_mean(split, b) for b in metrics.BASES} for split in ("train", "test")}
    return {"feature_set": int(feature_set), "n_states": int(n_states),
            "n_restarts": int(n_restarts), "folds": folds, "train_error": mean["train"],
            "test_error": mean["test"], "seconds": time.perf_counter() - start}
