"""The prosthesis item bank: one Gaussian HMM per item, its features, online scoring (numpy).

Sharif et al., section 2.4: class κ is item κ of the scene, model λ_κ
(eq. 22) scores the features of :mod:`hmm_features` computed w.r.t. item κ,
standardised with class κ's scaler (mean and standard deviation of those
features over class κ's training sequences: "for each class"), and the bank
classifies by maximum likelihood (eq. 23). Because every class has its own
scaler, raw scaled-space likelihoods of different classes are densities of
differently scaled variables; the bank adds the log Jacobian ``−Σ_d log σ_κd``
per observation so that every class's log-likelihood is a density of the
*unscaled* features and eq. 23 compares like with like.

:class:`ItemHmmBank` wraps a kind-free :class:`~intentsim.systems.shared.hmm_bank.HmmBank`
(the models, class names and file format) and reads what the item bank keeps in
it: metadata ``feature_set`` and ``moving_average_window``, arrays
``scaler_mean``, ``scaler_scale`` (K, D) and ``item_positions`` (K, 3).
:func:`load_item_bank` reads a bank file (``models/prosthesis_hmm.npz``).

The candidate-relative feature set O(5) (issue 23) is scored by a
:class:`CandidateHmmBank` instead: not one model per item but two shared by all
items, λ_target (the reach as seen from the item it goes to) and λ_other (as
seen from an item it does not go to), each standardised with its own scaler
(log Jacobian added, as above). Candidate κ of any scene scores a
log-likelihood ratio with forgetting: with each model's one-step predictive
log-likelihood (the log scaling factor of its forward recursion, whose filtered
state distribution sees the whole reach)

    ℓ_c(O^[κ]_t) = log p(O^[κ]_t | O^[κ]_1..O^[κ]_{t−1}, λ_c),   c ∈ {target, other},

    s_κ(t) = γ s_κ(t−1) + ℓ_target(O^[κ]_t) − ℓ_other(O^[κ]_t),   s_κ(0) = 0,

and the bank classifies by its maximum (eq. 23 with the ratio for the
likelihood: a background model as in speaker verification, Reynolds, Quatieri
and Dunn, Digital Signal Processing 2000). λ_target alone would score every
candidate's sequence against one density and prefer the sequences that are
merely typical; the ratio asks which candidate looks more like a target than
like a non-target. With γ = 1, s_κ(t) is the ratio of the whole prefix,
``log p(O^[κ]_1..O^[κ]_t | λ_target) − log p(O^[κ]_1..O^[κ]_t | λ_other)``; with
γ < 1 (metadata ``forgetting``, default :data:`DEFAULT_FORGETTING`, chosen by
subject cross-validation: ``docs/hmm_tuning.md``) the evidence of a frame fades
by γ per frame (t counts valid samples: a dropped frame neither adds evidence
nor fades it), so the frames at rest and the start of a curved reach do not
outvote where the hand goes now. A file without the key scores with γ = 1 (the
banks made before it). Nothing in it depends on the items' number or place: it
runs on any scene, and its file holds no item positions.

Scoring, two forms that give the same numbers: :func:`prefix_log_likelihoods`
over a whole reach (training and evaluation) and :func:`prosthesis_step` one
tracker sample at a time over a small :class:`OnlineState` (the
:class:`~intentsim.systems.prosthesis.item_hmm_classifier.ItemHmmClassifier`
keeps it in its discrete state).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

from intentsim.systems.prosthesis.hmm_features import (
    CANDIDATE_FEATURE_SET,
    DEFAULT_WINDOW,
    FEATURE_DIMENSIONS,
    batch_features,
    check_feature_set,
    stream_state_size,
    stream_step,
)
from intentsim.systems.shared.hmm_bank import BankView, HmmBank, load_bank, save_bank
from intentsim.systems.shared.hmm_forward import (
    HmmParameters,
    forward_log_likelihoods,
    forward_step,
)

#: The emission type of an item bank's models (the file's ``kind``).
ITEM_BANK_KIND = "gaussian"
#: A candidate bank's two classes: the model of the target, and the one of the others.
CANDIDATE_CLASSES = ("target", "other")
#: γ of a candidate bank's score (module docstring): a frame's evidence fades by γ per frame.
DEFAULT_FORGETTING = 0.6


def _check_feature_meta(bank: HmmBank) -> tuple[int, int]:
    """(feature set, moving-average window) from a bank's metadata, checked against its
    models' dimension."""
    if bank.kind != ITEM_BANK_KIND:
        raise ValueError(f"an item bank needs Gaussian HMMs, got {bank.kind} ones")
    fs = check_feature_set(bank.metadata.get("feature_set"))
    if FEATURE_DIMENSIONS[fs] != bank.n_features:
        raise ValueError(f"feature set {fs} has {FEATURE_DIMENSIONS[fs]} features but the "
                         f"models have {bank.n_features}")
    w = bank.metadata.get("moving_average_window")
    if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < 1:
        raise ValueError(f"moving_average_window must be an integer >= 1, got {w!r}")
    return fs, int(w)


def _read_arrays(view, shapes: dict[str, tuple[int, ...]]) -> None:
    for name, shape in shapes.items():
        value = view.bank.arrays.get(name)
        if value is None:
            raise ValueError(f"an item bank needs {name}")
        if value.shape != shape or not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be finite with shape {shape}, got {value.shape}")
        object.__setattr__(view, name, value)
    if np.any(view.scaler_scale <= 0):
        raise ValueError("scaler_scale must be positive")


class _ScaledBank(BankView):
    """What both prosthesis banks do with their models and per-class scalers."""

    def _read_features(self) -> int:
        """Check the wrapped bank and set ``feature_set`` and ``moving_average_window`` from
        its metadata; the feature set."""
        if not isinstance(self.bank, HmmBank):
            raise TypeError(f"bank must be an HmmBank, got {type(self.bank).__name__}")
        fs, w = _check_feature_meta(self.bank)
        object.__setattr__(self, "feature_set", fs)
        object.__setattr__(self, "moving_average_window", w)
        return fs

    # ------------------------------------------------------------ the models

    @property
    def n_restarts(self) -> int | None:
        """Baum-Welch restarts N_B the bank was trained with (training metadata), if known."""
        value = self.training.get("n_restarts")
        return None if value is None else int(value)

    def with_training(self, training: dict) -> _ScaledBank:
        """The same bank with other training provenance."""
        return type(self)(dataclasses.replace(self.bank, training=training))

    def to_hmmlearn(self, k: int):
        """Class k's trained model as an hmmlearn ``GaussianHMM``."""
        return self.bank.to_hmmlearn(k)

    def save(self, path) -> Path:
        """Write the bank file (:func:`~intentsim.systems.shared.hmm_bank.save_bank`)."""
        return save_bank(self.bank, path)

    # ------------------------------------------------------------ features

    @functools.cached_property
    def log_jacobian(self) -> np.ndarray:
        """Per-observation log Jacobian of each class's scaler (K,)."""
        return -np.sum(np.log(self.scaler_scale), axis=1)

    def scale(self, k: int, features) -> np.ndarray:
        """Features (..., D) standardised with class k's scaler."""
        return (np.asarray(features, dtype=float) - self.scaler_mean[k]) / self.scaler_scale[k]


@dataclasses.dataclass(frozen=True, eq=False)
class ItemHmmBank(_ScaledBank):
    """Per-item Gaussian HMMs and their feature set, scalers and item positions.

    Build with :meth:`from_hmmlearn` / :meth:`from_models`, or :func:`load_item_bank`.

    Attributes:
        bank: the models, class names (item names), training provenance and the
            file content below.
        feature_set: 1..4 (:mod:`hmm_features`), metadata ``feature_set``.
        moving_average_window: window of feature set 2.
        scaler_mean, scaler_scale: (K, D) per-class standardisation.
        item_positions: (K, 3) item centres the bank was trained with.
    """

    bank: HmmBank
    feature_set: int = dataclasses.field(init=False)
    moving_average_window: int = dataclasses.field(init=False)
    scaler_mean: np.ndarray = dataclasses.field(init=False, repr=False)
    scaler_scale: np.ndarray = dataclasses.field(init=False, repr=False)
    item_positions: np.ndarray = dataclasses.field(init=False, repr=False)

    def __post_init__(self):
        if self._read_features() == CANDIDATE_FEATURE_SET:
            raise ValueError("feature set 5 is candidate-relative: its bank is a "
                             "CandidateHmmBank, not one model per item")
        k, d = self.bank.n_classes, self.bank.n_features
        _read_arrays(self, {"scaler_mean": (k, d), "scaler_scale": (k, d),
                            "item_positions": (k, 3)})

    @classmethod
    def from_models(cls, classes, models, *, feature_set: int, scaler_mean, scaler_scale,
                    item_positions, moving_average_window: int = DEFAULT_WINDOW,
                    training: dict | None = None) -> ItemHmmBank:
        """A bank from :class:`HmmParameters` (Gaussian), one per item, and its feature data."""
        return cls(HmmBank(
            tuple(classes), tuple(models), training=training or {},
            metadata={"feature_set": feature_set, "moving_average_window": moving_average_window},
            arrays={name: value for name, value in (
                ("scaler_mean", scaler_mean), ("scaler_scale", scaler_scale),
                ("item_positions", item_positions)) if value is not None},
        ))

    @classmethod
    def from_hmmlearn(cls, models, classes, **fields) -> ItemHmmBank:
        """A bank from fitted hmmlearn ``GaussianHMM`` models; ``fields`` as :meth:`from_models`."""
        return cls.from_models(classes, [HmmParameters.from_hmmlearn(m) for m in models],
                               **fields)

    def items_for(self, scene=None) -> np.ndarray:
        """Item positions (K, 3) to compute features against: the scene's, else the bank's.

        The scene must have as many items as the bank has classes; the features are
        relative, so a scene whose items moved is accepted (its positions are used).
        """
        if scene is None:
            return self.item_positions
        check_scene(self, scene)
        return np.asarray(scene.item_positions, dtype=float)


@dataclasses.dataclass(frozen=True, eq=False)
class CandidateHmmBank(_ScaledBank):
    """The two shared models of the candidate-relative feature set O(5) (module docstring):
    classes :data:`CANDIDATE_CLASSES`, scalers (2, D), no item positions: it scores the
    items of whatever scene it runs on.

    Build with :meth:`from_hmmlearn` or :func:`load_item_bank`.

    Attributes:
        forgetting: γ in (0, 1] of the score (module docstring), metadata
            ``forgetting`` (1 if the file has none).
    """

    bank: HmmBank
    feature_set: int = dataclasses.field(init=False)
    moving_average_window: int = dataclasses.field(init=False)
    scaler_mean: np.ndarray = dataclasses.field(init=False, repr=False)
    scaler_scale: np.ndarray = dataclasses.field(init=False, repr=False)
    forgetting: float = dataclasses.field(init=False)

    def __post_init__(self):
        fs = self._read_features()
        if fs != CANDIDATE_FEATURE_SET or self.bank.classes != CANDIDATE_CLASSES:
            raise ValueError(f"a candidate bank holds feature set {CANDIDATE_FEATURE_SET} "
                             f"models of classes {CANDIDATE_CLASSES}, got feature set {fs}, "
                             f"classes {self.bank.classes}")
        d = self.bank.n_features
        _read_arrays(self, {"scaler_mean": (2, d), "scaler_scale": (2, d)})
        object.__setattr__(self, "forgetting",
                           check_forgetting(self.bank.metadata.get("forgetting", 1.0)))

    @classmethod
    def from_hmmlearn(cls, models, *, scaler_mean, scaler_scale,
                      moving_average_window: int = DEFAULT_WINDOW,
                      forgetting: float = DEFAULT_FORGETTING,
                      training: dict | None = None) -> CandidateHmmBank:
        """A bank from the fitted hmmlearn ``GaussianHMM`` of the target and of the others."""
        return cls(HmmBank(
            CANDIDATE_CLASSES, tuple(HmmParameters.from_hmmlearn(m) for m in models),
            training=training or {},
            metadata={"feature_set": CANDIDATE_FEATURE_SET,
                      "moving_average_window": moving_average_window,
                      "forgetting": check_forgetting(forgetting)},
            arrays={"scaler_mean": np.asarray(scaler_mean, dtype=float),
                    "scaler_scale": np.asarray(scaler_scale, dtype=float)}))

    def items_for(self, scene=None) -> np.ndarray:
        """The scene's item positions (K, 3), any K >= 2: the bank has none of its own."""
        if scene is None:
            raise ValueError("a candidate-relative HMM bank holds no item positions: give "
                             "the scene whose items it scores")
        return np.asarray(scene.item_positions, dtype=float)


#: Either prosthesis bank.
ProsthesisBank = ItemHmmBank | CandidateHmmBank


def check_forgetting(value) -> float:
    """A candidate bank's γ as float; ValueError unless it is a number in (0, 1]."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)) \
            or not 0.0 < float(value) <= 1.0:
        raise ValueError(f"forgetting must be a number in (0, 1], got {value!r}")
    return float(value)


def check_scene(bank: ItemHmmBank, scene) -> None:
    """ValueError unless ``scene`` has one item per class of ``bank``."""
    if scene.num_items != bank.n_classes:
        raise ValueError(
            f"the HMM bank has {bank.n_classes} classes ({list(bank.classes)}) but the scene "
            f"has {scene.num_items} items ({list(scene.item_names)})"
        )


def _convert(bank: HmmBank) -> ProsthesisBank:
    if bank.metadata.get("feature_set") == CANDIDATE_FEATURE_SET:
        return CandidateHmmBank(bank)
    return ItemHmmBank(bank)


def load_item_bank(path, scene=None) -> ProsthesisBank:
    """Read a prosthesis bank file (:func:`~intentsim.systems.shared.hmm_bank.load_bank` of
    kind ``"gaussian"``): an :class:`ItemHmmBank`, or a :class:`CandidateHmmBank` for feature
    set 5; with ``scene``, an item bank's item count must match its classes.

    Raises:
        ValueError: naming the file, for anything that is not a valid item bank
            (as ``load_bank``, and a wrong item count).
    """
    bank = load_bank(path, kind=ITEM_BANK_KIND, convert=_convert)
    if scene is not None and isinstance(bank, ItemHmmBank):
        try:
            check_scene(bank, scene)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
    return bank


# ---------------------------------------------------------------- scoring


def prefix_log_likelihoods(bank: ProsthesisBank, z, items=None) -> np.ndarray:
    """Online log-likelihoods of the bank over a whole reach.

    Args:
        bank: the item bank (or a candidate bank: then the log-likelihood ratios s_κ).
        z: palm positions (T, 3); non-finite rows are skipped.
        items: (K, 3) item positions; default the bank's (a candidate bank needs them).

    Returns:
        (K, T') with ``[κ, t] = log p(O^[κ]_1..O^[κ]_t | λ_κ)`` over the valid rows
        (a candidate bank: s_κ(t)): what :func:`prosthesis_step` holds after the t-th
        valid sample.
    """
    if isinstance(bank, CandidateHmmBank):
        return _candidate_prefix(bank, z, items)
    items = bank.item_positions if items is None else np.asarray(items, dtype=float)
    feats = batch_features(z, items, bank.feature_set, bank.moving_average_window)
    steps = np.arange(1, feats.shape[1] + 1)
    return np.stack(
        [
            forward_log_likelihoods(m, bank.scale(k, feats[k])) + steps * bank.log_jacobian[k]
            for k, m in enumerate(bank.models)
        ]
    ) if feats.shape[1] else np.zeros((bank.n_classes, 0))


def _candidate_prefix(bank: CandidateHmmBank, z, items) -> np.ndarray:
    if items is None:
        raise ValueError("a candidate-relative HMM bank needs the items it scores")
    items = np.asarray(items, dtype=float)
    feats = batch_features(z, items, bank.feature_set, bank.moving_average_window)
    if not feats.shape[1]:
        return np.zeros((items.shape[0], 0))
    target, other = (
        np.diff(np.stack([forward_log_likelihoods(m, bank.scale(c, f)) for f in feats]),
                axis=1, prepend=0.0) + bank.log_jacobian[c]
        for c, m in enumerate(bank.models))
    increments = target - other  # ℓ_target − ℓ_other per frame
    if bank.forgetting == 1.0:
        return np.cumsum(increments, axis=1)
    scores = np.empty_like(increments)
    running = np.zeros(increments.shape[0])
    for t in range(increments.shape[1]):
        running = bank.forgetting * running + increments[:, t]
        scores[:, t] = running
    return scores


def alpha_offsets(bank: ItemHmmBank) -> np.ndarray:
    """Offsets (K+1,) of each class's filtered distribution in a packed alpha vector."""
    return np.concatenate([[0], np.cumsum(bank.n_states)]).astype(int)


@dataclasses.dataclass
class OnlineState:
    """What the online classifier keeps between samples (flat float arrays and a count).

    ``features``: the :mod:`hmm_features` stream; ``alphas``: filtered state
    distributions of all classes, packed (:func:`alpha_offsets`);
    ``log_likelihoods`` (K,) (a candidate bank: the scores s_κ); ``count``: valid samples
    processed.
    """

    features: np.ndarray
    alphas: np.ndarray
    log_likelihoods: np.ndarray
    count: int


def initial_online_state(bank: ProsthesisBank, num_items: int | None = None) -> OnlineState:
    """State before the first sample: uniform evidence (log-likelihoods 0). A candidate
    bank keeps both models' filtered distributions for each of ``num_items`` candidates
    (packed candidate-major, :func:`alpha_offsets` per candidate)."""
    if isinstance(bank, CandidateHmmBank):
        if num_items is None:
            raise ValueError("a candidate-relative HMM bank needs the number of items")
        k, alphas = int(num_items), int(num_items) * int(alpha_offsets(bank)[-1])
    else:
        k, alphas = bank.n_classes, int(alpha_offsets(bank)[-1])
    return OnlineState(features=np.zeros(stream_state_size(bank.moving_average_window)),
                       alphas=np.zeros(alphas), log_likelihoods=np.zeros(k), count=0)


@dataclasses.dataclass(frozen=True)
class _Stacked:
    """A bank whose classes share N and diagonal covariances, stacked along K for one
    vectorised forward step (the shipped banks are like this)."""

    scaler_mean: np.ndarray  # (K, D)
    scaler_scale: np.ndarray  # (K, D)
    means: np.ndarray  # (K, N, D)
    std: np.ndarray  # (K, N, D)
    log_norm: np.ndarray  # (K, N)
    log_start: np.ndarray  # (K, N)
    transmat: np.ndarray  # (K, N, N)
    log_jacobian: np.ndarray  # (K,)


@functools.lru_cache(maxsize=32)
def _stacked(bank: ItemHmmBank) -> _Stacked | None:
    models = bank.models
    if len({m.n_states for m in models}) != 1 or models[0].emissions.layout != "diag":
        return None
    return _Stacked(
        bank.scaler_mean, bank.scaler_scale,
        np.stack([m.emissions.means for m in models]),
        np.stack([m.emissions._factor for m in models]),
        np.stack([m.emissions._log_norm for m in models]),
        np.stack([m._log_startprob for m in models]),
        np.stack([m.transmat for m in models]),
        bank.log_jacobian)


def _stacked_step(st: _Stacked, feats: np.ndarray, alphas: np.ndarray | None):
    """:func:`forward_step` of every class at once: ``(alphas (K, N), log_c (K,))``, or
    None when some class finds the observation impossible (the caller then takes the
    per-class path, which defines that case)."""
    x = (feats - st.scaler_mean) / st.scaler_scale
    white = (x[:, None, :] - st.means) / st.std
    log_b = st.log_norm - 0.5 * (white * white).sum(axis=2)
    if alphas is None:
        log_pred = st.log_start
    else:
        with np.errstate(divide="ignore"):
            log_pred = np.log(np.matmul(alphas[:, None, :], st.transmat)[:, 0, :])
    s = log_pred + log_b
    peak = s.max(axis=1, keepdims=True)
    if not np.all(np.isfinite(peak)):
        return None
    w = np.exp(s - peak)
    c = w.sum(axis=1)
    return w / c[:, None], peak[:, 0] + np.log(c)


def prosthesis_step(bank: ProsthesisBank, items, state: OnlineState, z) -> OnlineState:
    """One tracker sample: O(Σ_κ N_κ²) whatever the reach length (a candidate bank:
    O(K Σ_c N_c²)).

    A non-finite ``z`` is skipped (the same state is returned).
    """
    features, feats = stream_step(
        state.features, z, items, bank.feature_set, bank.moving_average_window
    )
    if feats is None:
        return state
    if isinstance(bank, CandidateHmmBank):
        return _candidate_step(bank, state, features, feats)
    st = _stacked(bank)
    if st is not None:
        k, n = st.log_start.shape
        prev = None if state.count == 0 else state.alphas.reshape(k, n)
        stepped = _stacked_step(st, feats, prev)
        if stepped is not None:
            alphas, log_c = stepped
            return OnlineState(features, alphas.ravel(), state.log_likelihoods + log_c
                               + st.log_jacobian, state.count + 1)
    offsets = alpha_offsets(bank)
    alphas = state.alphas.copy()
    ll = state.log_likelihoods.copy()
    for k, m in enumerate(bank.models):
        x = bank.scale(k, feats[k])[None, :]
        prev = None if state.count == 0 else alphas[offsets[k]:offsets[k + 1]]
        alpha, log_c = forward_step(m, prev, m.emissions.log_prob(x)[0])
        alphas[offsets[k]:offsets[k + 1]] = alpha
        ll[k] += log_c + bank.log_jacobian[k]
    return OnlineState(features, alphas, ll, state.count + 1)


def _candidate_step(bank: CandidateHmmBank, state: OnlineState, features: np.ndarray,
                    feats: np.ndarray) -> OnlineState:
    """Both models' forward step for every candidate; s_κ(t) = γ s_κ(t−1) + the ratio's
    increment."""
    offsets = alpha_offsets(bank)
    width = int(offsets[-1])
    alphas = state.alphas.copy()
    ll = bank.forgetting * state.log_likelihoods
    for k, f in enumerate(feats):
        for c, m in enumerate(bank.models):
            rows = slice(k * width + offsets[c], k * width + offsets[c + 1])
            x = bank.scale(c, f)[None, :]
            alpha, log_c = forward_step(m, None if state.count == 0 else alphas[rows],
                                        m.emissions.log_prob(x)[0])
            alphas[rows] = alpha
            ll[k] += (log_c + bank.log_jacobian[c]) * (1.0 if c == 0 else -1.0)
    return OnlineState(features, alphas, ll, state.count + 1)
