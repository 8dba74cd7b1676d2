"""The continuous-emission phase pair: two Gaussian HMMs on raw sensor blocks (pure numpy).

Beyond the paper (issue 26): instead of Stefanov et al.'s event symbols, a pair of
diagonal Gaussian HMMs (class 0 transport, 1 positioning) scores the interface's four
``sensors`` (x, ẋ, ẍ, f_h at 1 kHz) directly:

- **Blocks** (:func:`block_means`): the samples averaged over consecutive blocks of
  ``block`` samples (a box filter, so the noise of ẍ and f_h is averaged, not
  aliased), summed one sample after another, so a running accumulator (the
  :class:`~intentsim.systems.teleop.gaussian_phase_classifier.GaussianPhaseClassifier`'s)
  gets the same bits as a whole recording.
- **Features**: the rail position means nothing about the phase (a task starts
  anywhere), so the position is measured from the newest block of the sequence or
  window scored (:func:`relative_position`); then each channel is standardised with
  the training blocks' mean and standard deviation (:class:`Scaler`).
- **Decision** (:func:`window_decisions`): section III.C's windows rule on blocks, as
  :func:`~intentsim.systems.teleop.phase_hmm_bank.decide_by_windows` applies it to
  symbols: every window of the last ``w`` blocks (``w`` in ``windows``; the whole
  history while it is shorter) ends at the newest block, so one backward sweep per
  model scores them all (:func:`batch_suffix_log_likelihoods`), and the window whose
  two log-likelihoods differ most decides, ties (to
  :data:`~intentsim.systems.teleop.phase_hmm_bank.TIE_RTOL`) to the first. It is
  vectorised over decisions, element by element (no BLAS product, whose rounding may
  depend on the batch size; a diagonal-covariance pair, as trained here), so one
  decision in a running system and every decision of a replayed recording agree bit
  for bit. The batched backward sweep repeats
  :func:`~intentsim.systems.shared.hmm_forward.suffix_log_likelihoods`' recursion for
  that reason.

:class:`GaussianPhaseModel` is what a model file holds: the pair, its scaler, the
block length and windows it was chosen with, and the training provenance; it is an
:mod:`~intentsim.systems.shared.hmm_bank` file of kind ``"gaussian"`` (metadata
``block_samples``, ``windows_blocks``, ``sample_period``; arrays ``scaler_mean``,
``scaler_scale``), saved with :meth:`GaussianPhaseModel.save` and read with
:func:`load_gaussian_phase_model` (``allow_pickle=False``; a malformed file is a
one-line ValueError naming it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from intentsim.systems.shared.hmm_bank import HmmBank, load_bank, save_bank
from intentsim.systems.shared.hmm_forward import GaussianEmissions, HmmParameters
from intentsim.systems.shared.system_contexts import check_integer, check_positive
from intentsim.systems.teleop.operator_planning import PHASE_NAMES
from intentsim.systems.teleop.phase_hmm_bank import check_windows, choose_window

#: Index of the position among the sensor channels (measured from the newest block).
POSITION = 0
#: Channels of the interface's ``sensors`` port the pair reads (x, ẋ, ẍ, f_h).
N_CHANNELS = 4
#: The file's emission kind (:mod:`~intentsim.systems.shared.hmm_bank`).
GAUSSIAN_KIND = "gaussian"
#: Longest window a model may decide over (s): phases last seconds (the shipped pair's
#: longest window is 1.5 s); a model asking for more is refused, not allocated.
MAX_WINDOW_SECONDS = 60.0


# ---------------------------------------------------------------- features


def check_block(block) -> int:
    """``block`` as an int, if it is an integer >= 1 (ValueError otherwise)."""
    return check_integer(block, "block", 1)


def block_means(samples, block: int) -> np.ndarray:
    """(T // block, D) means of consecutive blocks of ``block`` rows (a partial last block
    is dropped), summed row after row from zero and divided by ``block``: a running
    accumulator's arithmetic."""
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 2:
        raise ValueError(f"samples must be (T, D), got shape {samples.shape}")
    block = check_block(block)
    n = samples.shape[0] // block
    rows = samples[:n * block].reshape(n, block, samples.shape[1])
    total = np.zeros((n, samples.shape[1]))
    for j in range(block):
        total = total + rows[:, j]
    return total / block


def relative_position(blocks: np.ndarray, origin) -> np.ndarray:
    """``blocks`` with the position channel measured from ``origin``."""
    out = np.array(blocks, dtype=float)
    out[..., POSITION] -= origin
    return out


def block_features(samples, block: int) -> np.ndarray:
    """A whole sequence's features: block means, the position from the newest block."""
    blocks = block_means(samples, block)
    if blocks.shape[0] == 0:
        return blocks
    return relative_position(blocks, blocks[-1, POSITION])


@dataclasses.dataclass(frozen=True)
class Scaler:
    """Per-channel standardisation ``(z − mean) / scale`` fitted on training features."""

    mean: np.ndarray
    scale: np.ndarray

    def __post_init__(self):
        mean, scale = np.array(self.mean, dtype=float), np.array(self.scale, dtype=float)
        if mean.ndim != 1 or scale.shape != mean.shape:
            raise ValueError(f"scaler mean and scale must be (D,) alike, got {mean.shape} "
                             f"and {scale.shape}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(scale)) and np.all(scale > 0)):
            raise ValueError("scaler mean must be finite and its scale finite and > 0")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "scale", scale)

    @classmethod
    def fit(cls, sequences: Sequence[np.ndarray]) -> Scaler:
        z = np.concatenate([np.asarray(s, dtype=float) for s in sequences])
        scale = z.std(axis=0)
        if z.shape[0] < 2 or not np.all(scale > 0):
            raise ValueError("standardising needs at least two samples varying in every "
                             f"channel, got {z.shape[0]} samples, scales {scale}")
        return cls(z.mean(axis=0), scale)

    def __call__(self, features) -> np.ndarray:
        return (np.asarray(features, dtype=float) - self.mean) / self.scale


@dataclasses.dataclass(frozen=True)
class GaussianPhasePair:
    """The two phase models (scoring parameters) and the scaler of their features."""

    models: tuple[HmmParameters, HmmParameters]
    scaler: Scaler
    transition_ranks: tuple[int, int]

    def __post_init__(self):
        models = tuple(self.models)
        if len(models) != 2 or not all(isinstance(m, HmmParameters)
                                       and isinstance(m.emissions, GaussianEmissions)
                                       for m in models):
            raise ValueError("a Gaussian phase pair needs two Gaussian HMMs (transport, "
                             "positioning)")
        dims = {m.emissions.n_features for m in models} | {self.scaler.mean.size}
        if len(dims) != 1:
            raise ValueError(f"the models and the scaler disagree on the feature count: {dims}")
        object.__setattr__(self, "models", models)

    @property
    def n_states(self) -> int:
        return self.models[0].n_states

    @property
    def n_features(self) -> int:
        return self.models[0].emissions.n_features


# ---------------------------------------------------------------- scoring


def _positive_or_one(x):
    """``x`` where it is > 0, else 1 (a float or an array alike)."""
    if isinstance(x, float):
        return x if x > 0 else 1.0
    return np.where(x > 0, x, 1.0)


def _backward_sweep(e, rows, n: int) -> tuple[list, list]:
    """The products of the scaled backward sweep, newest observation first: per step
    ``π·g`` and ``Σ_i (A g)_i`` with ``g = b(O_t) ∘ β_t``. ``e[t][i]``: the shifted
    emission of state i at step t, and ``rows``: ``[A; π; column sums of A]`` as
    nested lists, of floats (one sequence: plain Python arithmetic, no array call
    per step) or of (E,) arrays (a batch); the same operations in the same order
    either way, so the two agree bit for bit."""
    beta = [1.0] * n
    starts, totals = [], []
    for t in range(len(e) - 1, -1, -1):
        g = [e[t][i] * beta[i] for i in range(n)]
        v = []
        for row in rows:
            acc = g[0] * row[0]
            for j in range(1, n):
                acc = acc + g[j] * row[j]
            v.append(acc)
        starts.append(v[n])
        totals.append(v[n + 1])
        safe = _positive_or_one(v[n + 1])
        beta = [v[i] / safe for i in range(n)]
    return starts, totals


def batch_suffix_log_likelihoods(model: HmmParameters, X) -> np.ndarray:
    """:func:`~intentsim.systems.shared.hmm_forward.suffix_log_likelihoods` of a batch of
    sequences X (E, L, D): (E, L), ``out[e, s] = log P(X[e, s:] | λ)``, by the same scaled
    backward sweep (equal to it to rounding), each batch row on its own: a batch of one
    and a row of a larger batch agree bit for bit (module docstring)."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 3:
        raise ValueError(f"observations must be (E, L, D), got shape {X.shape}")
    batch, length, d = X.shape
    n = model.n_states
    if batch == 0 or length == 0:
        return np.full((batch, length), -math.inf)
    log_b = model.emissions.log_prob(X.reshape(batch * length, d)).reshape(batch, length, n)
    shift = log_b.max(axis=2)
    if np.any(np.isnan(shift)) or np.any(shift == math.inf):
        raise ValueError("log emission densities must not be +inf or NaN")
    shift = np.where(shift > -math.inf, shift, 0.0)  # a row no state can emit: e = 0
    e = np.exp(log_b - shift[:, :, None])
    rows = np.vstack([model.transmat, model.startprob, model.transmat.sum(axis=0)])
    if batch == 1:
        starts, totals = _backward_sweep(e[0].tolist(), rows.tolist(), n)
    else:
        starts, totals = _backward_sweep(np.ascontiguousarray(np.moveaxis(e, 0, 2)),
                                         [list(r) for r in rows], n)
    # Rows k = 0, 1, ...: steps t = L − 1, L − 2, ... (the sweep's order).
    starts = np.asarray(starts, dtype=float).reshape(length, batch)
    totals = np.asarray(totals, dtype=float).reshape(length, batch)
    shift = shift.T[::-1]
    with np.errstate(divide="ignore"):
        log_start = np.log(starts)
    increments = shift + np.log(_positive_or_one(totals))
    # log of the scale dropped from β before step k: the increments of the steps after t.
    scale = np.zeros_like(increments)
    scale[1:] = np.cumsum(increments[:-1], axis=0)
    ok = totals > 0  # no state can precede: every longer suffix is impossible too
    alive = np.ones_like(ok)
    alive[1:] = np.logical_and.accumulate(ok[:-1], axis=0)
    out = np.where(alive, log_start + shift + scale, -math.inf)
    return np.ascontiguousarray(out[::-1].T)


def window_decisions(pair: GaussianPhasePair, blocks, windows
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The windows rule over a batch of histories (module docstring).

    ``blocks`` (E, L, D): per decision the last L block means (oldest first, the
    position as measured). Returns ``(log_likelihoods (E, 2), deciding_window (E,))``:
    per decision the deciding window's two log-likelihoods and its length (in blocks).
    """
    blocks = np.asarray(blocks, dtype=float)
    windows = check_windows(windows, "block counts")
    if blocks.ndim != 3 or blocks.shape[1] < 1:
        raise ValueError(f"blocks must be (E, L >= 1, D), got shape {blocks.shape}")
    z = pair.scaler(relative_position(blocks, blocks[:, -1:, POSITION]))
    suffixes = np.stack([batch_suffix_log_likelihoods(m, z) for m in pair.models])
    return choose_window(suffixes, windows)


def online_decisions(pair: GaussianPhasePair, sensors, block: int, windows
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every block's decision over a recording ``sensors`` (T, D): ``(predicted (n,),
    log_likelihoods (n, 2), deciding_window (n,))`` for its n whole blocks; block k
    decides over the last ``min(k + 1, max(windows))`` blocks, undecided (−1, zeros, 0)
    until the shortest window has filled (k + 1 < min(windows))."""
    windows = check_windows(windows, "block counts")
    sensors = np.asarray(sensors, dtype=float)
    bad = np.flatnonzero(~np.isfinite(sensors).all(axis=-1)) if sensors.ndim == 2 else []
    if len(bad):
        raise ValueError(f"sensors row {bad[0]} is not finite: {sensors[bad[0]].tolist()}")
    z = block_means(sensors, block)
    n, longest, shortest = z.shape[0], max(windows), min(windows)
    predicted = np.full(n, -1)
    ll = np.zeros((n, 2))
    deciding = np.zeros(n, dtype=int)
    # Histories shorter than the longest window one by one, full ones all at once.
    for k in range(shortest - 1, min(longest - 1, n)):
        ll[k], deciding[k] = (v[0] for v in window_decisions(pair, z[None, :k + 1], windows))
    if n >= longest:
        histories = np.lib.stride_tricks.sliding_window_view(z, longest, axis=0)
        full_ll, full_w = window_decisions(pair, np.ascontiguousarray(
            np.moveaxis(histories, -1, 1)), windows)
        ll[longest - 1:], deciding[longest - 1:] = full_ll, full_w
    decided = np.arange(n) >= shortest - 1
    predicted[decided] = np.argmax(ll[decided], axis=1)  # ties: the lower index
    return predicted, ll, deciding


def online_predictions(pair: GaussianPhasePair, sensors, block: int, windows) -> np.ndarray:
    """``predicted_phase`` per sample of ``sensors`` (T, D) as a classifier that steps on
    each sample logs it: block k ends at sample (k + 1)·block − 1 and its decision holds
    from the next sample until the next block's (−1 before the first)."""
    predicted, _, _ = online_decisions(pair, sensors, block, windows)
    latest = np.arange(np.shape(sensors)[0]) // check_block(block) - 1
    latest = np.minimum(latest, predicted.size - 1)
    if predicted.size == 0:
        return np.full(latest.shape, -1)
    return np.where(latest >= 0, predicted[np.maximum(latest, 0)], -1)


# ---------------------------------------------------------------- files


@dataclasses.dataclass(frozen=True)
class GaussianPhaseModel:
    """A model file's content: the pair, the block length and windows it decides with
    (chosen with it on the training seeds), the sample period they assume, provenance."""

    pair: GaussianPhasePair
    block: int
    windows: tuple[int, ...]
    sample_period: float = 1e-3
    training: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.pair, GaussianPhasePair):
            raise ValueError(f"pair must be a GaussianPhasePair, got {type(self.pair).__name__}")
        if self.pair.n_features != N_CHANNELS:
            raise ValueError(f"a phase pair reads the {N_CHANNELS} sensor channels, these "
                             f"models have {self.pair.n_features} features")
        object.__setattr__(self, "block", check_block(self.block))
        object.__setattr__(self, "windows", check_windows(self.windows, "block counts"))
        object.__setattr__(self, "sample_period",
                           check_positive(self.sample_period, "sample_period"))
        span = max(self.windows) * self.block * self.sample_period
        if span > MAX_WINDOW_SECONDS:  # a phase lasts seconds: a corrupt or foreign file
            raise ValueError(f"the longest window spans {span:.6g} s (blocks of {self.block} "
                             f"samples of {self.sample_period:g} s); at most "
                             f"{MAX_WINDOW_SECONDS:g} s")

    def to_bank(self) -> HmmBank:
        return HmmBank(
            PHASE_NAMES, self.pair.models,
            training={**self.training,
                      "transition_ranks": list(self.pair.transition_ranks)},
            metadata={"block_samples": self.block, "windows_blocks": list(self.windows),
                      "sample_period": self.sample_period},
            arrays={"scaler_mean": self.pair.scaler.mean,
                    "scaler_scale": self.pair.scaler.scale})

    @classmethod
    def from_bank(cls, bank: HmmBank) -> GaussianPhaseModel:
        """The model of a bank read from a file (ValueError if it is not a phase pair)."""
        if tuple(bank.classes) != PHASE_NAMES:  # the index is the phase: order matters
            raise ValueError(f"a Gaussian phase pair's classes are {list(PHASE_NAMES)}, in "
                             f"that order, got {list(bank.classes)}")
        missing = [k for k in ("block_samples", "windows_blocks", "sample_period")
                   if k not in bank.metadata]
        missing += [k for k in ("scaler_mean", "scaler_scale") if k not in bank.arrays]
        if missing:
            raise ValueError(f"not a Gaussian phase pair: no {', '.join(missing)}")
        ranks = bank.training.get("transition_ranks", list(bank.n_states))
        if not (isinstance(ranks, list) and len(ranks) == 2
                and all(isinstance(r, int) and not isinstance(r, bool) for r in ranks)):
            raise ValueError(f"training transition_ranks must be two integers, got {ranks!r}")
        meta = bank.metadata
        pair = GaussianPhasePair(bank.models, Scaler(bank.arrays["scaler_mean"],
                                                     bank.arrays["scaler_scale"]), tuple(ranks))
        return cls(pair, meta["block_samples"], meta["windows_blocks"],
                   meta["sample_period"],
                   {k: v for k, v in bank.training.items() if k != "transition_ranks"})

    def save(self, path) -> Path:
        """Write the model file (an HMM bank file of kind ``"gaussian"``)."""
        return save_bank(self.to_bank(), path)


def load_gaussian_phase_model(path) -> GaussianPhaseModel:
    """Read a model file written by :meth:`GaussianPhaseModel.save`; anything else is a
    ValueError naming the file."""
    return load_bank(path, kind=GAUSSIAN_KIND, convert=GaussianPhaseModel.from_bank)
