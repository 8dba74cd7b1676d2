"""The teleoperation phase bank: two categorical HMMs and the window decision (pure numpy).

Stefanov et al., section III.B-C: class 0 is transport (λ_T), class 1
positioning (λ_P); observations are the haptic symbols, integers ``0..M−1``.
:class:`PhaseHmmBank` wraps a kind-free
:class:`~intentsim.systems.shared.hmm_bank.HmmBank` (the models, class names
and file format) and keeps its emission tables as trained; the models used for
scoring (:attr:`PhaseHmmBank.scoring_models`) get additive smoothing with the
metadata's ``emission_pseudocount`` (see
:func:`~intentsim.systems.shared.hmm_forward.smooth_emissionprob`) when the
bank is built or loaded, so an unseen symbol never gives −inf.

Online (section III.C), one symbol at a time: :func:`teleop_step` keeps the
last ``max(windows)`` symbols and :func:`decide_by_windows` lets the window
(of the last 8, 10 or 12 symbols) whose two log-likelihoods differ most
decide. :func:`load_phase_bank` reads a bank file (``models/teleop_hmm*.npz``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from intentsim.systems.shared.hmm_bank import BankView, HmmBank, load_bank, save_bank
from intentsim.systems.shared.hmm_forward import (
    CategoricalEmissions,
    HmmParameters,
    smooth_emissionprob,
    suffix_log_likelihoods,
)
from intentsim.systems.teleop.operator_planning import PHASE_NAMES

#: The emission type of a phase bank's models (the file's ``kind``).
PHASE_BANK_KIND = "categorical"
#: Default additive smoothing of the emission tables (probability units).
DEFAULT_PSEUDOCOUNT = 1e-3
#: Stefanov et al., section III.C: windows of the last 8, 10 and 12 symbols.
DEFAULT_WINDOWS = (8, 10, 12)
#: :func:`decide_by_windows`: log-likelihood differences this close (relative) are ties.
TIE_RTOL = 1e-12


@dataclasses.dataclass(frozen=True, eq=False)
class PhaseHmmBank(BankView):
    """The two phase models (class 0 transport, 1 positioning) and their scoring models.

    Build with :meth:`from_hmmlearn` or :func:`load_phase_bank`.

    Attributes:
        bank: the models as trained, class names, training provenance and the
            metadata key ``emission_pseudocount`` (default
            :data:`DEFAULT_PSEUDOCOUNT` if absent).
        emission_pseudocount: the smoothing of the scoring models.
        scoring_models: the models with smoothed emission tables.
    """

    bank: HmmBank
    emission_pseudocount: float = dataclasses.field(init=False)
    scoring_models: tuple[HmmParameters, ...] = dataclasses.field(init=False, repr=False)

    def __post_init__(self):
        bank = self.bank
        if not isinstance(bank, HmmBank):
            raise TypeError(f"bank must be an HmmBank, got {type(bank).__name__}")
        if bank.kind != PHASE_BANK_KIND:
            raise ValueError(f"a phase bank needs categorical HMMs, got {bank.kind} ones")
        if tuple(bank.classes) != PHASE_NAMES:  # the index is the phase: order matters
            raise ValueError(
                f"a phase bank's classes are {list(PHASE_NAMES)}, in that order, got "
                f"{list(bank.classes)}"
            )
        p = bank.metadata.get("emission_pseudocount", DEFAULT_PSEUDOCOUNT)
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not (
                math.isfinite(p) and p >= 0):
            raise ValueError(f"emission_pseudocount must be finite and >= 0, got {p!r}")
        p = float(p)
        object.__setattr__(self, "emission_pseudocount", p)
        object.__setattr__(self, "scoring_models", tuple(
            HmmParameters(
                m.startprob,
                m.transmat,
                CategoricalEmissions(smooth_emissionprob(m.emissions.emissionprob, p)),
            )
            for m in bank.models
        ))

    @classmethod
    def from_hmmlearn(cls, models, classes, *, emission_pseudocount: float = DEFAULT_PSEUDOCOUNT,
                      training: dict | None = None) -> PhaseHmmBank:
        """A bank from two fitted hmmlearn ``CategoricalHMM`` models (stored as trained)."""
        return cls(HmmBank.from_hmmlearn(
            models, classes, training=training or {},
            metadata={"emission_pseudocount": emission_pseudocount}))

    def to_hmmlearn(self, k: int):
        """Class k's trained model as an hmmlearn ``CategoricalHMM``."""
        return self.bank.to_hmmlearn(k)

    def save(self, path) -> Path:
        """Write the bank file (:func:`~intentsim.systems.shared.hmm_bank.save_bank`)."""
        return save_bank(self.bank, path)


def load_phase_bank(path) -> PhaseHmmBank:
    """Read a phase bank file (:func:`~intentsim.systems.shared.hmm_bank.load_bank` of kind
    ``"categorical"``); ValueErrors name the file."""
    return load_bank(path, kind=PHASE_BANK_KIND, convert=PhaseHmmBank)


# ---------------------------------------------------------------- online decision


def decide_by_windows(
    pair: tuple[HmmParameters, HmmParameters], history, windows
) -> tuple[np.ndarray, int]:
    """The teleoperation decision (Stefanov et al., section III.C).

    Each window length ``w`` forms the sequence of the last ``w`` symbols of
    ``history`` (oldest first); both models score it; the window whose two
    log-likelihoods differ most decides. Windows longer than the history use
    the whole history (duplicates are scored once); ties go to the first
    window in ``windows``, and so do differences that exceed the best so far by
    no more than rounding error (:data:`TIE_RTOL` times the window's
    ``1 + |ℓ_0| + |ℓ_1|``), so that floating-point noise never decides between
    windows that explain the data equally well. All windows come from one
    :func:`~intentsim.systems.shared.hmm_forward.suffix_log_likelihoods` sweep
    per model over the longest one.

    Returns ``(log_likelihoods (2,), deciding_window_length)``; with an empty
    history, ``(zeros, 0)``.
    """
    history = np.asarray(history)
    windows = [int(w) for w in windows]
    if not windows:
        return np.zeros(2), 0
    longest = min(max(windows), history.shape[0])
    if longest <= 0:
        return np.zeros(2), 0
    # Every window ends at the newest symbol: one backward sweep per model scores them all.
    suffixes = np.stack([suffix_log_likelihoods(p, history[-longest:]) for p in pair])
    ll, window = choose_window(suffixes[:, None, :], windows)
    return ll[0], int(window[0])


def check_windows(windows, unit: str = "integers") -> tuple[int, ...]:
    """``windows`` (lengths in ``unit``) as a tuple of ints >= 1, not empty (ValueError
    otherwise)."""
    values = tuple(windows) if np.iterable(windows) else ()
    if not values or not all(isinstance(w, (int, np.integer)) and not isinstance(w, bool)
                             and w >= 1 for w in values):
        raise ValueError(f"windows must be a sequence of {unit} >= 1, got {windows!r}")
    return tuple(int(w) for w in values)


def choose_window(suffixes: np.ndarray, windows) -> tuple[np.ndarray, np.ndarray]:
    """The windows rule of :func:`decide_by_windows` over a batch of decisions:
    ``suffixes`` (2, E, L), per model and decision the log-likelihood of the last
    ``L − s`` observations at ``[:, :, s]``; windows longer than L use all L (each length
    once, in the order of ``windows``). Returns ``(log_likelihoods (E, 2),
    deciding_window (E,))``. Element by element, so a decision alone and a row of a
    batch agree bit for bit (the Gaussian pair's replay and its system rely on it)."""
    length, batch = suffixes.shape[2], suffixes.shape[1]
    best_ll = np.zeros((2, batch))
    best_window = np.zeros(batch, dtype=int)
    best_gap = np.full(batch, -1.0)
    for n in dict.fromkeys(min(int(w), length) for w in windows):  # first wins ties
        if n <= 0:
            continue
        ll = suffixes[:, :, length - n]
        l0, l1 = ll
        finite = np.isfinite(l0) & np.isfinite(l1)
        with np.errstate(invalid="ignore"):
            # One model cannot explain the window: decisive; neither: no evidence.
            gap = np.where(finite, np.abs(l0 - l1),
                           np.where((l0 == -math.inf) & (l1 == -math.inf), 0.0, math.inf))
        tie = np.where(finite, TIE_RTOL * (1.0 + np.abs(l0) + np.abs(l1)), 0.0)
        better = gap > best_gap + tie
        best_gap = np.where(better, gap, best_gap)
        best_ll[:, better] = ll[:, better]
        best_window[better] = n
    return best_ll.T.copy(), best_window


@dataclasses.dataclass
class PhaseState:
    """What the online classifier keeps between symbols.

    ``log_likelihoods`` (2,) of the deciding window; ``count``: symbols
    processed; ``history``: the last ``len(history)`` symbols, oldest first
    (zeros before they arrive).
    """

    log_likelihoods: np.ndarray
    count: int
    history: np.ndarray


def initial_phase_state(history_length: int = max(DEFAULT_WINDOWS)) -> PhaseState:
    """State before the first symbol: uniform evidence (log-likelihoods 0)."""
    return PhaseState(np.zeros(2), 0, np.zeros(int(history_length)))


def teleop_step(bank: PhaseHmmBank, state: PhaseState, symbol, windows) -> tuple[PhaseState, int]:
    """One new symbol (Stefanov et al., section III.C).

    The symbol joins the history of the last ``len(state.history)`` symbols;
    windows of the last ``w`` symbols for each ``w`` in ``windows`` (the whole
    history while it is shorter) are scored by both models and the window with
    the largest log-likelihood difference sets ``log_likelihoods``. Cost is
    O(max(windows) N²) (one backward sweep per model scores every window),
    bounded whatever the length of the stream.

    Returns ``(new_state, deciding_window_length)``. Raises ValueError if the
    symbol is not an integer in ``[0, n_features)``.
    """
    if (isinstance(symbol, (int, float, np.integer, np.floating)) and 0 <= symbol < bank.n_features
            and float(symbol).is_integer()):
        symbol = int(symbol)  # the common case, without array validation
    else:  # anything else is validated (and rejected with a clear error) as an array
        symbol = int(bank.scoring_models[0].emissions.symbols(np.array([symbol]))[0])
    size = state.history.shape[0]
    history = np.concatenate([state.history[1:], [symbol]]) if size else state.history
    n = min(state.count + 1, size)
    ll, window = decide_by_windows(bank.scoring_models, history[size - n:], windows)
    return PhaseState(ll, state.count + 1, history), window
