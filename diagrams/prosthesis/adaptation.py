"""A prosthesis that learns its user: prequential evaluation of online adaptation (issue 27).

A model trained on the population (``--dataset``, subjects never scored) meets each
held-out subject of ``--test``. The subject's reaches are replayed in order; the
prosthesis knows after every grasp which item it closed on, so after each reach
the model learns from it. **Prequential** (Dawid, "Statistical theory: the
prequential approach", JRSS A 1984): reach i is scored by the model after reaches
0..i−1 only, then learnt from (:func:`prequential`: score, then update, strictly).
Three models are scored on the same reaches:

* ``adapted``: the population model updated online
  (:mod:`~intentsim.systems.prosthesis.goal_filter_adaptation` for the goal filter,
  :mod:`~intentsim.systems.shared.hmm_adaptation` for an HMM bank);
* ``frozen``: the population model as trained;
* ``user_only``: the trivial baseline, a model of the same configuration trained on
  the user's reaches 0..n−1 alone (no prior; none before the first reach: null).

**Scores** are those of ``evaluate prosthesis``
(:mod:`~intentsim.diagrams.prosthesis.metrics`): a reach's accuracy on the
100 / 75 / 50 % bases from frame ``warmup`` on, and whether the prediction at the
frame when 30 % of it has been seen is right ("0.3"); the predictions are the
estimator's core run frame by frame over the raw tracker output, what its
LeafSystem outputs in the diagram (:func:`~intentsim.systems.prosthesis.goal_filter_core.run_reach`;
the HMM's :func:`~intentsim.diagrams.prosthesis.hmm_scoring.online_predictions`,
undecided for its first ``warmup`` frames as ``evaluate prosthesis`` runs it).
"Accuracy after n reaches" is the score of the reach at position n of a session
(the model has learnt from n), averaged over ``orders`` replays of the session:
the recorded order, then random permutations of it (seeded), so each checkpoint
averages subjects x orders reaches rather than one per subject. A checkpoint a
subject's session is too short for is null for it. How a reach is scored, and what is
learnt from it, is a :class:`Scorer`: here :class:`AccuracyScorer`; ``evaluate grasp
--adapt`` scores the grasp of the hand the model drives instead
(:mod:`~intentsim.diagrams.prosthesis.grasp_adaptation`).

**Label noise** (``label_noise`` P): in each replay, round(P n) of the session's n
labels the models learn from, chosen at random, are another item (uniform); the
scores always use the true labels.

**Prior strength** (:func:`choose_prior_strength`): chosen on the population's
subjects only, leave-one-subject-out: for each training subject a population model
of the others, the prequential run on that subject's session for each candidate
τ of :data:`PRIOR_GRID`, the τ of the best mean 100 % accuracy over every position
after the first, learning from labels with the run's label noise. The test subjects
never enter the choice.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from intentsim.diagrams.prosthesis import goal_filter_fit as fit
from intentsim.diagrams.prosthesis import metrics
from intentsim.diagrams.prosthesis.evaluation import TRAINERS, not_held_out_warning
from intentsim.diagrams.prosthesis.hmm_fit import train_bank
from intentsim.diagrams.prosthesis.hmm_scoring import online_predictions
from intentsim.diagrams.shared.figures import pyplot, save_figure
from intentsim.systems.prosthesis import goal_filter_adaptation as gfa
from intentsim.systems.prosthesis import goal_filter_core as gf
from intentsim.systems.prosthesis.hmm_features import batch_features
from intentsim.systems.prosthesis.item_hmm_bank import (
    CandidateHmmBank,
    ProsthesisBank,
    initial_online_state,
    load_item_bank,
    prosthesis_step,
)
from intentsim.systems.prosthesis.reach_dataset import ReachDataset
from intentsim.systems.shared import hmm_adaptation as hma
from intentsim.systems.shared.hmm_forward import softmax_log_likelihoods

#: The reaches seen at which the table is read (JSON keys of ``accuracy_after``).
CHECKPOINTS = (0, 5, 10, 20, 40)
#: The scores of a reach (JSON keys): the three bases and the prediction at 30 % observed.
SCORES = (*metrics.BASES, "0.3")
#: The models compared (JSON keys).
MODELS = ("adapted", "frozen", "user_only")
#: Candidate prior strengths τ per estimator (reaches for the goal filter, frames for
#: the HMM's relevance factor), chosen among by :func:`choose_prior_strength`.
PRIOR_GRID = {"goal-filter": (1.0, 3.0, 10.0, 30.0, 100.0),
              "hmm": (30.0, 100.0, 300.0, 1000.0, 3000.0)}
#: The cap on one reach's move (standardised units; module docstrings of the cores). The
#: goal filter's: 0.1 of its weights' norm of about 2, chosen on training subjects (surround
#: subjects 1, 4, 7 left out in turn, τ 3 and 30: with label noise 0.2 a cap of 0.5 lost
#: 0.007-0.017 of 100 % accuracy to the frozen model, 0.1 lost none; without noise both
#: within 0.005 of it). The HMM's: no cap tried (0.05, 0.25) changed its accuracy there.
DEFAULT_CAP = {"goal-filter": 0.1, "hmm": 0.25}
#: Orders replayed per session (the recorded one, then permutations).
DEFAULT_ORDERS = 5


class Adapter(Protocol):
    """What :func:`prequential` needs of an adaptive estimator: a state before the user's
    first reach, the predicted item per frame of a reach under a state, and the state after
    learning one reach with a label. The closed loop
    (:mod:`~intentsim.diagrams.prosthesis.grasp_adaptation`) also needs the model of a
    state (``model``) and a model's estimator outputs over the frames the diagram runs
    (``estimates_with``)."""

    def initial(self): ...

    def predict(self, state, reach: int) -> np.ndarray: ...

    def update(self, state, reach: int, label: int): ...


class Scorer(Protocol):
    """How :func:`prequential` and :func:`run_subject` score a reach under a model and what
    it learns from it: ``names`` the per-reach scores (JSON keys), ``curve`` the one
    followed at every position, ``table_key`` the JSON key of the table; ``adapted``,
    ``frozen`` and ``user_only`` one reach's scores under the adapted state, the
    population model and a user-only model; ``learnt`` the label the model learns from a
    reach so scored (None: it learns nothing from it)."""

    names: tuple
    curve: str
    table_key: str

    def adapted(self, adapter, state, reach: int, true: int) -> dict: ...

    def frozen(self, adapter, reach: int, true: int) -> dict: ...

    def user_only(self, adapter, model, reach: int, true: int) -> dict: ...

    def learnt(self, scores: dict, label: int) -> int | None: ...


def reach_score(predicted: np.ndarray, label: int, warmup: int) -> dict[str, float]:
    """One reach's :data:`SCORES` (NaN on a basis with no frame after the warm-up)."""
    predicted = np.asarray(predicted, dtype=int)
    bases = metrics.reach_scores(predicted, int(label), None, np.zeros(len(predicted)), 1.0,
                                 warmup)
    out = {name: bases[name]["accuracy"] for name in metrics.BASES}
    out["0.3"] = float(predicted[metrics.observed_frame(len(predicted), 0.3)] == label)
    return out


@dataclasses.dataclass(frozen=True)
class AccuracyScorer:
    """``evaluate adaptation``'s scores (:func:`reach_score`, the predicted items from frame
    ``warmup`` on); every reach is learnt with its label."""

    warmup: int
    names: tuple = SCORES
    curve: str = "100"
    table_key: str = "accuracy_after"

    def adapted(self, adapter, state, reach, true):
        return reach_score(adapter.predict(state, reach), true, self.warmup)

    def frozen(self, adapter, reach, true):
        return reach_score(adapter.frozen(reach), true, self.warmup)

    def user_only(self, adapter, model, reach, true):
        return reach_score(adapter.predict_with(model, reach), true, self.warmup)

    def learnt(self, scores, label):
        return label


def prequential(adapter: Adapter, order: Sequence[int], labels: Sequence[int],
                truth: Sequence[int], warmup: int, scorer: Scorer | None = None):
    """Score reach ``order[i]`` (against ``truth[i]``) with the state after learning
    ``order[:i]`` (with ``labels[:i]``, each as ``scorer.learnt`` says), then learn it: the
    per-position scores and the final state. ``scorer`` default: :class:`AccuracyScorer`."""
    scorer = AccuracyScorer(warmup) if scorer is None else scorer
    state = adapter.initial()
    scores = []
    for reach, label, true in zip(order, labels, truth, strict=True):
        scores.append(scorer.adapted(adapter, state, int(reach), int(true)))
        learnt = scorer.learnt(scores[-1], int(label))
        if learnt is not None:
            state = adapter.update(state, int(reach), int(learnt))
    return scores, state


# ---------------------------------------------------------------- the goal filter

def batch_rows(batch: fit.ReachBatch, rows) -> fit.ReachBatch:
    """The reaches ``rows`` of a batch (the padding beyond each reach is masked, so the
    objective is the batch's own reaches')."""
    rows = np.asarray(rows, dtype=int)
    return fit.ReachBatch(gf.Geometry(*(field[rows] for field in batch.geometry)),
                          batch.used[rows], batch.inside[rows], batch.labels[rows],
                          batch.remaining[rows], batch.durations[rows],
                          batch.frame_labels[rows])


class GoalFilterAdapter:
    """The goal filter of ``population`` (fitted on ``training``'s reaches
    ``training_reaches``) adapted on ``dataset``'s reaches (module docstring of
    :mod:`~intentsim.systems.prosthesis.goal_filter_adaptation`)."""

    name = "goal-filter"

    def __init__(self, population: gf.GoalFilterModel, training: ReachDataset,
                 training_reaches, dataset: ReachDataset, prior_strength: float,
                 cap: float = DEFAULT_CAP["goal-filter"]):
        self.population, self.dataset = population, dataset
        self.prior_strength, self.cap = gfa.check_settings(prior_strength, cap)
        self.items = gf.check_goal_items(dataset.scene.item_positions)
        train = fit.reach_batch(population, training, np.asarray(training_reaches))
        if train.has_no_item != population.judges_no_item:
            raise ValueError("the population goal filter and its training reaches disagree "
                             "on the no-item hypothesis")
        phi, self.scale = fit.standardised_cues(population, train)
        weights = np.concatenate([population.weights, population.no_item_weights
                                  if population.judges_no_item else []])
        self.u0 = weights * self.scale
        eps = population.switch_probability
        self.logit = math.log(eps / (1.0 - eps))
        penalty = float(population.training.get("penalty", fit.PENALTY))
        frame_w = fit.frame_weights(train)

        def gradient(u):  # fit_filter's objective, per reach: mean log-posterior − λ‖u‖²
            _, _, g = fit.filter_batch(phi, train.used, u, self.logit, train.frame_labels,
                                       frame_w)
            return g[:u.size] - 2.0 * penalty * u

        self.population_curvature = gfa.curvature(gradient, self.u0)
        self.batch = fit.reach_batch(population, dataset, np.arange(dataset.num_reaches))
        self.phi = fit.hypothesis_cues(population, self.batch.geometry,
                                       population.judges_no_item) / self.scale
        self._frozen = {}

    def with_prior_strength(self, prior_strength: float) -> GoalFilterAdapter:
        """The same adapter with another τ (the population's curvature is not recomputed)."""
        other = copy.copy(self)
        other.prior_strength, _ = gfa.check_settings(prior_strength, self.cap)
        return other

    def initial(self) -> gfa.AdaptationState:
        return gfa.initial_state(self.u0, self.scale, self.population_curvature,
                                 self.prior_strength, self.cap)

    def objective(self, reach: int, label: int) -> gfa.Objective:
        """J and ∇J of reach ``reach`` learnt as a reach to ``label``."""
        one = batch_rows(self.batch, [reach])
        phi, labels = self.phi[[reach]], np.full_like(one.frame_labels, int(label))
        weights = fit.frame_weights(one)

        def objective(u):
            _, total, grad = fit.filter_batch(phi, one.used, u, self.logit, labels, weights)
            return total, grad[:u.size]

        return objective

    def update(self, state: gfa.AdaptationState, reach: int, label: int):
        return gfa.update(state, self.objective(reach, label))

    def model(self, state: gfa.AdaptationState) -> gf.GoalFilterModel:
        return gfa.adapted_model(self.population, state)

    def predict(self, state: gfa.AdaptationState, reach: int) -> np.ndarray:
        return self.predict_with(self.model(state), reach)

    def predict_with(self, model: gf.GoalFilterModel, reach: int) -> np.ndarray:
        return gf.run_reach(model, self.items, *self.dataset.reach(reach))[1]

    def estimates_with(self, model: gf.GoalFilterModel, reach: int, frames) -> tuple:
        """``model``'s outputs (probabilities, predicted items, times to arrive) at the
        diagram's ``frames`` (:class:`~intentsim.diagrams.prosthesis.grasp_adaptation.TrackerFrames`
        of reach ``reach``): :func:`~intentsim.systems.prosthesis.goal_filter_core.step` at
        each frame's estimator time, as the LeafSystem steps (a frame not valid holds)."""
        state = gf.initial_state(model, len(self.items))
        out = []
        for t, z, valid in zip(frames.estimator_times, frames.measured, frames.valid,
                               strict=True):
            state, estimate = gf.step(model, self.items, state, float(t), z, bool(valid > 0.5))
            out.append(estimate)
        return tuple(np.array(column) for column in zip(*out, strict=True))

    def frozen(self, reach: int) -> np.ndarray:
        if reach not in self._frozen:
            self._frozen[reach] = self.predict_with(self.population, reach)
        return self._frozen[reach]

    def user_only(self, reaches, labels, seed: int) -> np.ndarray | None:
        """A goal filter of the population's configuration fitted on ``reaches`` learnt as
        reaches to ``labels`` alone; None without reaches."""
        if len(reaches) == 0:
            return None
        batch = batch_rows(self.batch, reaches)
        k = batch.num_items
        labels = np.asarray(labels, dtype=int)
        batch = dataclasses.replace(batch, labels=labels, frame_labels=np.where(
            batch.frame_labels < k, labels[:, None], batch.frame_labels))
        template = dataclasses.replace(self.population, training={"seed": seed})
        return fit.fit_goal_filter(template, batch)

    def save(self, state: gfa.AdaptationState, path) -> Path:
        return gfa.save_adapted(self.population, state, path)


# ---------------------------------------------------------------- the HMM bank

@dataclasses.dataclass(frozen=True)
class HmmState:
    """An HMM bank adapted so far, its counts and settings (:mod:`hmm_adaptation`)."""

    bank: ProsthesisBank
    counts: tuple[np.ndarray, ...]
    settings: hma.MeanAdaptation


class HmmAdapter:
    """An HMM bank (``population``) adapted by MAP means on ``dataset``'s reaches: a
    candidate bank's λ_target learns the reach's features w.r.t. the item grasped,
    λ_other w.r.t. each other item; an item bank's model of the item grasped learns its
    own features."""

    name = "hmm"

    def __init__(self, population: ProsthesisBank, dataset: ReachDataset, warmup: int,
                 prior_strength: float, cap: float = DEFAULT_CAP["hmm"],
                 forgetting: float = 1.0):
        self.population, self.dataset, self.warmup = population, dataset, int(warmup)
        self.settings = hma.MeanAdaptation(prior_strength, forgetting, cap)
        self.items = population.items_for(dataset.scene)  # the scene checked once, here
        self.candidate = isinstance(population, CandidateHmmBank)
        self._features, self._frozen = {}, {}

    def with_prior_strength(self, prior_strength: float) -> HmmAdapter:
        """The same adapter with another τ."""
        other = copy.copy(self)
        other.settings = dataclasses.replace(self.settings, prior_strength=prior_strength)
        return other

    def initial(self) -> HmmState:
        return HmmState(self.population,
                        tuple(hma.initial_counts(self.population.bank, self.settings)),
                        self.settings)

    def features(self, reach: int) -> np.ndarray:
        if reach not in self._features:
            z = self.dataset.reach(reach)[1]
            self._features[reach] = batch_features(z, self.items,
                                                   self.population.feature_set,
                                                   self.population.moving_average_window)
        return self._features[reach]

    def class_sequences(self, bank: ProsthesisBank, reach: int, label: int) -> list[list]:
        """The frames each class learns from reach ``reach`` taken as a reach to ``label``,
        in each class's standardised units."""
        feats = self.features(reach)
        if self.candidate:
            return [[bank.scale(0, feats[label])],
                    [bank.scale(1, feats[j]) for j in range(len(feats)) if j != label]]
        return [[bank.scale(c, feats[c])] if c == label else [] for c in range(len(feats))]

    def update(self, state: HmmState, reach: int, label: int) -> HmmState:
        bank, counts, settings = hma.adapt_bank(
            state.bank.bank, self.class_sequences(state.bank, reach, label), state.counts,
            state.settings)
        return HmmState(type(self.population)(bank), tuple(counts), settings)

    def model(self, state: HmmState) -> ProsthesisBank:
        return state.bank

    def predict(self, state: HmmState, reach: int) -> np.ndarray:
        return self.predict_with(state.bank, reach)

    def estimates_with(self, bank: ProsthesisBank, reach: int, frames) -> tuple:
        """``bank``'s outputs at the diagram's ``frames``, as the ItemHmmClassifier gives
        them with ``undecided_steps`` = warm-up: :func:`prosthesis_step` on each valid
        frame, the softmax of the scores, their argmax from frame ``warmup`` on (and once a
        frame was valid); no time to arrive (−1)."""
        state = initial_online_state(bank, len(self.items))
        probabilities, predicted = [], []
        for k, (z, valid) in enumerate(zip(frames.measured, frames.valid, strict=True)):
            if valid > 0.5:
                state = prosthesis_step(bank, self.items, state, z)
            probabilities.append(softmax_log_likelihoods(state.log_likelihoods))
            decided = k >= self.warmup and state.count > 0
            predicted.append(int(np.argmax(state.log_likelihoods)) if decided else -1)
        return (np.array(probabilities), np.array(predicted, dtype=int),
                np.full(len(predicted), -1.0))

    def predict_with(self, bank: ProsthesisBank, reach: int) -> np.ndarray:
        predicted = online_predictions(bank, self.dataset.reach(reach)[1], self.items)
        predicted[:self.warmup] = -1  # undecided_steps = warmup, as evaluate prosthesis
        return predicted

    def frozen(self, reach: int) -> np.ndarray:
        if reach not in self._frozen:
            self._frozen[reach] = self.predict_with(self.population, reach)
        return self._frozen[reach]

    def user_only(self, reaches, labels, seed: int) -> ProsthesisBank | None:
        """A bank of the population's configuration trained on ``reaches`` with ``labels``
        alone; None without reaches (or, for a bank of one model per item, until every
        item has a reach)."""
        if len(reaches) == 0 or (not self.candidate
                                 and len(set(labels)) < self.population.n_classes):
            return None
        training = self.population.training
        return train_bank([self.dataset.reach(r)[0] for r in reaches],
                          [self.dataset.reach(r)[1] for r in reaches], np.asarray(labels),
                          self.dataset.scene, self.population.feature_set,
                          list(self.population.n_states),
                          int(training.get("n_restarts") or 1), seed=seed)

    def save(self, state: HmmState, path) -> Path:
        bank = hma.with_adaptation(state.bank.bank, state.counts, state.settings)
        return type(self.population)(bank).save(path)


def load_adapted_bank(path, scene=None) -> HmmState:
    """An adapted HMM bank file (:meth:`HmmAdapter.save`) as an :class:`HmmState`."""
    bank = load_item_bank(path, scene)
    try:
        counts, settings = hma.adaptation_of(bank.bank)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return HmmState(bank, tuple(counts), settings)


# ---------------------------------------------------------------- the population

def train_population(estimator: str, dataset: ReachDataset, model: str | None,
                     seed: int, reaches=None):
    """The population model of ``estimator`` trained on ``reaches`` of ``dataset`` (default
    the reaches its trainer learns from) as ``evaluate prosthesis --test`` trains it
    (:data:`~intentsim.diagrams.prosthesis.evaluation.TRAINERS`); for the HMM ``model`` is the
    configuration (default: the candidate-relative O(5), ``prosthesis_hmm_candidate.npz``)."""
    trainer = TRAINERS[estimator]
    if estimator == "hmm" and model is None:
        model = "prosthesis_hmm_candidate.npz"
    config = trainer.config(model, dataset.scene)
    reaches = trainer.training_reaches(dataset) if reaches is None else np.asarray(reaches)
    with tempfile.TemporaryDirectory() as tmp:
        path = trainer.train(dataset, reaches, config, seed, Path(tmp) / "population.npz")
        if estimator == "hmm":
            return load_item_bank(path, dataset.scene), config
        return gf.load_goal_filter(path), config


def make_adapter(estimator: str, population, training: ReachDataset, training_reaches,
                 dataset: ReachDataset, warmup: int, prior_strength: float, cap: float):
    if estimator == "goal-filter":
        return GoalFilterAdapter(population, training, training_reaches, dataset,
                                 prior_strength, cap)
    return HmmAdapter(population, dataset, warmup, prior_strength, cap)


# ---------------------------------------------------------------- the protocol

def session_orders(reaches: np.ndarray, orders: int, seed: int, subject: int) -> list:
    """The recorded order of a session, then ``orders − 1`` seeded permutations of it."""
    out = [np.asarray(reaches)]
    for o in range(1, orders):
        rng = np.random.default_rng([seed, subject, o])
        out.append(rng.permutation(reaches))
    return out


def noisy_labels(labels: np.ndarray, share: float, num_items: int, seed: int, subject: int,
                 order: int) -> np.ndarray:
    """``labels`` with round(``share`` n) of them, chosen at random, replaced by another item."""
    labels = np.array(labels, dtype=int)
    flips = int(round(share * labels.size))
    if flips == 0:
        return labels
    rng = np.random.default_rng([seed, subject, order, 0x1AB])
    chosen = rng.choice(labels.size, size=flips, replace=False)
    shift = rng.integers(1, num_items, size=flips)
    labels[chosen] = (labels[chosen] + shift) % num_items
    return labels


def _mean(values) -> float | None:
    values = np.array([v for v in values if v is not None], dtype=float)
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else None


def session_reaches(dataset: ReachDataset, subject: int) -> np.ndarray:
    """A subject's session, in recorded order: its clean reaches (on a mixed data set a
    movement toward no item ends in no grasp to learn from, and the bases score clean
    reaches, as ``evaluate prosthesis``)."""
    return np.intersect1d(np.flatnonzero(dataset.subject == subject), dataset.clean_reaches())


def run_subject(adapter, dataset: ReachDataset, subject: int, *, orders: int,
                label_noise: float, seed: int, warmup: int,
                checkpoints=CHECKPOINTS, scorer: Scorer | None = None) -> dict:
    """One held-out subject: per checkpoint and model, per score, the mean over orders;
    and the adapted and frozen curves at every position (``scorer.curve``, default the
    100 % basis), over its :func:`session_reaches`. The user-only model at position n is
    fitted on the reaches before n that the adapted model learnt from, with the labels it
    learnt (``scorer.learnt``: every one, for :class:`AccuracyScorer`)."""
    scorer = AccuracyScorer(warmup) if scorer is None else scorer
    reaches = session_reaches(dataset, subject)
    k = dataset.scene.num_items
    per = {n: {m: [] for m in MODELS} for n in checkpoints if n < reaches.size}
    curves = {"adapted": [], "frozen": []}
    for o, order in enumerate(session_orders(reaches, orders, seed, subject)):
        truth = dataset.label[order].astype(int)
        labels = noisy_labels(truth, label_noise, k, seed, subject, o)
        adapted, _ = prequential(adapter, order, labels, truth, warmup, scorer)
        learnt = [scorer.learnt(s, int(y)) for s, y in zip(adapted, labels, strict=True)]
        frozen = [scorer.frozen(adapter, int(r), int(y)) for r, y in zip(order, truth,
                                                                         strict=True)]
        curves["adapted"].append([s[scorer.curve] for s in adapted])
        curves["frozen"].append([s[scorer.curve] for s in frozen])
        for n in per:
            per[n]["adapted"].append(adapted[n])
            per[n]["frozen"].append(frozen[n])
            seen = [i for i in range(n) if learnt[i] is not None]
            user = adapter.user_only(order[seen], [learnt[i] for i in seen], seed + n)
            per[n]["user_only"].append(None if user is None else scorer.user_only(
                adapter, user, int(order[n]), int(truth[n])))
    table = {str(n): {m: {s: _mean(None if row is None else row[s] for row in rows)
                          for s in scorer.names} for m, rows in models.items()}
             for n, models in per.items()}
    return {"subject": int(subject), "n_reaches": int(reaches.size),
            scorer.table_key: table,
            f"curve_{scorer.curve}": {m: [_mean(column) for column in zip(*c, strict=True)]
                                      for m, c in curves.items()}}


def average_subjects(subjects: list[dict], checkpoints=CHECKPOINTS, *,
                     key: str = "accuracy_after", names=SCORES) -> dict:
    """The table ``key`` (default ``accuracy_after``) of scores ``names`` averaged over
    subjects (each weighing one; null where no subject's session reaches the checkpoint)."""
    out = {}
    for n in map(str, checkpoints):
        rows = [s[key][n] for s in subjects if n in s[key]]
        out[n] = {m: {s: _mean(r[m][s] for r in rows) for s in names} for m in MODELS}
    return out


def window_means(subjects: list[dict], checkpoints=CHECKPOINTS, curve: str = "100") -> dict:
    """The score ``curve`` (default the 100 % accuracy) of the adapted and frozen models and
    their paired difference, averaged over every position from one checkpoint to the next
    (the last: to the end of the longest session) and over subjects: steadier than one
    position per checkpoint."""
    key = f"curve_{curve}"
    longest = max(len(s[key]["adapted"]) for s in subjects)
    bounds = [n for n in checkpoints if n < longest] + [longest]
    out = {}
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        pairs = [(x, y) for s in subjects for x, y in zip(s[key]["adapted"][a:b],
                                                           s[key]["frozen"][a:b],
                                                           strict=True)
                 if x is not None and y is not None]
        out[f"{a}-{b - 1}"] = {"adapted": _mean(x for x, _ in pairs),
                               "frozen": _mean(y for _, y in pairs),
                               "gain": _mean(x - y for x, y in pairs)}
    return out


def choose_prior_strength(estimator: str, dataset: ReachDataset, model: str | None, *,
                          seed: int, warmup: int, cap: float, label_noise: float = 0.0,
                          orders: int = 1, grid: Sequence[float] | None = None
                          ) -> tuple[float, dict]:
    """τ by leave-one-subject-out prequential runs on ``dataset``'s subjects only, learning
    from labels with the run's ``label_noise`` (module docstring); returns it and the mean
    100 % accuracy of every candidate (and of the frozen model, ``"frozen"``, beside)."""
    grid = tuple(PRIOR_GRID[estimator] if grid is None else grid)
    subjects = np.unique(dataset.subject)
    if subjects.size < 2:
        raise ValueError("choosing the prior strength needs at least 2 training subjects "
                         "(leave-one-subject-out)")
    trainer = TRAINERS[estimator]
    totals, frozen = {tau: [] for tau in grid}, []
    for s in subjects:
        rest = np.setdiff1d(trainer.training_reaches(dataset),
                            np.flatnonzero(dataset.subject == s))
        population, _ = train_population(estimator, dataset, model, seed, rest)
        adapter = make_adapter(estimator, population, dataset, rest, dataset, warmup,
                               grid[0], cap)
        reaches = session_reaches(dataset, s)
        for order in session_orders(reaches, orders, seed, int(s)):
            frozen += [reach_score(adapter.frozen(int(r)), int(dataset.label[r]), warmup)["100"]
                       for r in order[1:]]
        for tau in grid:
            with_tau = adapter.with_prior_strength(tau)
            for o, order in enumerate(session_orders(reaches, orders, seed, int(s))):
                truth = dataset.label[order].astype(int)
                labels = noisy_labels(truth, label_noise, dataset.scene.num_items, seed,
                                      int(s), o)
                scores, _ = prequential(with_tau, order, labels, truth, warmup)
                totals[tau] += [x["100"] for x in scores[1:]]
    means = {str(tau): _mean(v) for tau, v in totals.items()}
    best = max(grid, key=lambda tau: (means[str(tau)] or -1.0, -tau))
    return best, {**means, "frozen": _mean(frozen)}


@dataclasses.dataclass(frozen=True)
class Population:
    """The adapter a run starts from and how its settings were reached
    (:func:`population_adapter`)."""

    adapter: object
    prior_strength: float
    cap: float
    chosen: dict | None  # the leave-one-subject-out means, or None: τ was given
    config: dict


def population_adapter(estimator: str, dataset: ReachDataset, test: ReachDataset, *,
                       model: str | None, label_noise: float, prior_strength: float | None,
                       cap: float | None, orders: int, warmup: int, seed: int) -> Population:
    """The options checked (one-line ValueErrors naming the flag), τ chosen on ``dataset``
    if not given (:func:`choose_prior_strength`), and the adapter of the population
    trained on ``dataset`` meeting ``test``'s users."""
    if estimator not in PRIOR_GRID:
        raise ValueError(f"--estimator: adaptation is implemented for {list(PRIOR_GRID)}, "
                         f"got {estimator!r}")
    if not 0.0 <= label_noise < 1.0:
        raise ValueError(f"--label-noise must be in [0, 1), got {label_noise}")
    if isinstance(orders, bool) or orders < 1:
        raise ValueError(f"--orders must be an integer >= 1, got {orders!r}")
    cap = DEFAULT_CAP[estimator] if cap is None else cap
    try:
        gfa.check_settings(1.0 if prior_strength is None else prior_strength, cap)
    except ValueError as e:
        raise ValueError(f"--{str(e).replace('_', '-')}") from None
    cap, chosen = float(cap), None
    if prior_strength is None:
        prior_strength, chosen = choose_prior_strength(estimator, dataset, model, seed=seed,
                                                       warmup=warmup, cap=cap,
                                                       label_noise=label_noise)
    population, config = train_population(estimator, dataset, model, seed)
    training = TRAINERS[estimator].training_reaches(dataset)
    adapter = make_adapter(estimator, population, dataset, training, test, warmup,
                           prior_strength, cap)
    return Population(adapter, float(prior_strength), cap, chosen, config)


def run_settings(estimator: str, dataset: ReachDataset, test: ReachDataset,
                 subjects: list[dict], population: Population, *, label_noise: float,
                 orders: int, warmup: int, seed: int) -> dict:
    """The JSON keys both adaptation tables carry: the settings, the subjects and the
    users' reaches the population was trained on (the same file twice, or a split that
    shares reaches: the table is then not of users the model never saw)."""
    seen, users = set(dataset.reach_fingerprints()), test.reach_fingerprints()
    in_training = sum(users[r] in seen
                      for s in subjects for r in session_reaches(test, s["subject"]))
    chosen = population.chosen
    return {"estimator": estimator, "label_noise": float(label_noise),
            "checkpoints": list(CHECKPOINTS), "subjects": subjects,
            "n_test_reaches": int(sum(s["n_reaches"] for s in subjects)),
            "prior_strength": population.prior_strength,
            "prior_strength_choice": ({"method": "leave-one-subject-out prequential on the "
                                                 "training subjects", "mean_accuracy_100":
                                       chosen} if chosen is not None else "given"),
            "cap": population.cap, "orders": int(orders), "warmup": int(warmup),
            "seed": int(seed),
            "population_config": {k: v for k, v in population.config.items()
                                  if k != "template"},
            "reaches_in_training": int(in_training), "trained_on_test": bool(in_training)}


def evaluate_adaptation(estimator: str, dataset: ReachDataset, test: ReachDataset, *,
                        model: str | None = None, label_noise: float = 0.0,
                        prior_strength: float | None = None, cap: float | None = None,
                        orders: int = DEFAULT_ORDERS, warmup: int = 5, seed: int = 0,
                        save_after: tuple[int, Path] | None = None) -> dict:
    """The table of ``evaluate adaptation`` (ARCHITECTURE.md's keys ``accuracy_after`` and
    ``label_noise``, per subject, the settings). ``prior_strength`` None: chosen on
    ``dataset`` (:func:`choose_prior_strength`). ``save_after`` (k, path): the first test
    subject's model after k reaches of the recorded order is written there."""
    population = population_adapter(estimator, dataset, test, model=model,
                                    label_noise=label_noise, prior_strength=prior_strength,
                                    cap=cap, orders=orders, warmup=warmup, seed=seed)
    adapter = population.adapter
    subjects = [run_subject(adapter, test, int(s), orders=orders, label_noise=label_noise,
                            seed=seed, warmup=warmup) for s in np.unique(test.subject)]
    saved = None
    if save_after is not None:
        k, path = save_after
        first = session_reaches(test, test.subject.min())[:k]
        _, state = prequential(adapter, first, test.label[first], test.label[first], warmup)
        saved = str(adapter.save(state, path))
    return {"accuracy_after": average_subjects(subjects),
            "window_100": window_means(subjects),
            **run_settings(estimator, dataset, test, subjects, population,
                           label_noise=label_noise, orders=orders, warmup=warmup, seed=seed),
            "saved_model": saved}


# ---------------------------------------------------------------- output

def format_table(result: dict) -> str:
    """The printout: per checkpoint, each model's four scores, averaged over subjects."""
    def cell(value):
        return metrics.format_cell(value, "7.3f")

    lines = [not_held_out_warning(result["reaches_in_training"], result["n_test_reaches"])
             ] if result.get("trained_on_test") else []
    lines += [f"{result['estimator']}: {result['n_test_reaches']} test reaches, "
             f"{len(result['subjects'])} subjects, {result['orders']} orders each, warm-up "
             f"{result['warmup']}, label noise {result['label_noise']:.2f}, prior strength "
             f"{result['prior_strength']:g}, cap {result['cap']:g}",
             f"{'reaches seen':<14}{'model':<11}" + "".join(
                 f"{'acc ' + s + '%' if s in metrics.BASES else 'at 30%':>9}" for s in SCORES)]
    for n, models in result["accuracy_after"].items():
        for m in MODELS:
            lines.append(f"{n:<14}{m:<11}" + "".join(f"  {cell(models[m][s])}"
                                                     for s in SCORES))
    lines.append("100 % accuracy over every position of each window (adapted, frozen, "
                 "adapted − frozen): " + "; ".join(
                     f"{w}: {cell(v['adapted']).strip()}, {cell(v['frozen']).strip()}, "
                     + ("-" if v["gain"] is None else f"{v['gain']:+.3f}")
                     for w, v in result["window_100"].items()))
    return "\n".join(lines)


def plot_models(ax, table: dict, score: str, subjects: list[dict] | None = None) -> None:
    """One line per model of ``table`` ({checkpoint: {model: {score: value}}}) against the
    reaches seen; with ``subjects``, thin lines: the adapted and frozen curves
    (``curve_<score>``) at every position, averaged over subjects."""
    seen = [int(n) for n in table]
    for i, m in enumerate(MODELS):
        values = [np.nan if table[str(n)][m][score] is None else table[str(n)][m][score]
                  for n in seen]
        ax.plot(seen, values, marker="o", color=f"C{i}", label=m.replace("_", "-"))
    for i, m in enumerate(("adapted", "frozen") if subjects else ()):
        curves = [s[f"curve_{score}"][m] for s in subjects]
        longest = max(len(c) for c in curves)
        padded = np.full((len(curves), longest), np.nan)
        for j, c in enumerate(curves):
            padded[j, :len(c)] = np.array(c, dtype=float)  # None: NaN
        with np.errstate(all="ignore"):
            ax.plot(np.arange(longest), np.nanmean(padded, axis=0), color=f"C{i}",
                    alpha=0.3, lw=1)
    ax.set_xlabel("reaches of the user seen")
    ax.legend(fontsize=8)


def write_figure(directory: Path, result: dict) -> Path:
    """Accuracy (100 % basis, and at 30 % observed) against the reaches seen: adapted,
    frozen and user-only, averaged over subjects."""
    plt = pyplot()
    directory.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    table = result["accuracy_after"]
    for ax, score, title in ((axes[0], "100", "accuracy, 100 % basis"),
                             (axes[1], "0.3", "accuracy at 30 % observed")):
        plot_models(ax, table, score, result["subjects"] if score == "100" else None)
        ax.set_ylabel(title)
    fig.suptitle(f"{result['estimator']}: adaptation to held-out subjects (label noise "
                 f"{result['label_noise']:.2f})")
    noise = f"_noise{result['label_noise']:g}" if result["label_noise"] else ""
    return save_figure(fig, directory / f"{result['estimator']}_adaptation{noise}.png")
