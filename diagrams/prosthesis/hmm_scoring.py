"""Scoring a prosthesis item bank on reaches, online, with the paper's metrics (section 3).

Online predictions (:func:`online_predictions`): after every frame, the argmax
over classes of the log-likelihood of the prefix seen so far -- the numbers
the :class:`~intentsim.systems.prosthesis.item_hmm_classifier.ItemHmmClassifier`
outputs, computed in batch. Scored with
:mod:`~intentsim.diagrams.prosthesis.metrics`: per reach the
fraction of wrong frames on the 100 %, 75 % and 50 % bases, the first
``warmup`` frames excluded (default :data:`DEFAULT_WARMUP` = T+Q = 25, the
particle filter's undecided frames), every reach weighing one.
"""

from __future__ import annotations

import numpy as np

from intentsim.diagrams.prosthesis import metrics
from intentsim.systems.prosthesis.hmm_features import valid_rows
from intentsim.systems.prosthesis.item_hmm_bank import ProsthesisBank, prefix_log_likelihoods

#: Frames before the particle filter's first decision (T + Q), excluded from every basis.
DEFAULT_WARMUP = 25


def online_predictions(bank: ProsthesisBank, z, items=None) -> np.ndarray:
    """Predicted item after every frame of a reach (T,), as the ItemHmmClassifier outputs it.

    Dropped (NaN) frames repeat the previous prediction; −1 before the first valid frame.
    """
    valid = valid_rows(z)
    prefixes = prefix_log_likelihoods(bank, z, items)
    last = np.cumsum(valid) - 1
    out = np.full(len(valid), -1, dtype=int)
    if prefixes.shape[1]:
        best = np.argmax(prefixes, axis=0)
        out[last >= 0] = best[last[last >= 0]]
    return out


def classification_error(bank: ProsthesisBank, reaches_z, labels, items=None,
                         warmup: int = DEFAULT_WARMUP) -> dict[str, float | None]:
    """Mean per-reach error on each basis (``{"100", "75", "50"}``; None if no reach counts).

    The first ``warmup`` frames of every reach are not counted; a reach with no
    counted frame on a basis is left out of that basis.
    """
    scores = []
    for z, label in zip(reaches_z, labels, strict=True):
        pred = online_predictions(bank, z, items)
        scores.append(metrics.reach_scores(pred, int(label), None, np.zeros(len(pred)), 1.0,
                                           warmup))
    num_items = bank.n_classes if items is None else len(items)
    table = metrics.aggregate(scores, np.asarray(labels), num_items)
    return {b: None if a is None else 1.0 - a for b, a in table["accuracy"].items()}
