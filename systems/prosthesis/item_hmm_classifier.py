"""ItemHmmClassifier: the prosthesis HMM baseline, an intent estimator over a bank of item HMMs."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from intentsim.systems.prosthesis.item_hmm_bank import (
    CandidateHmmBank,
    ItemHmmBank,
    OnlineState,
    ProsthesisBank,
    initial_online_state,
    prosthesis_step,
)
from intentsim.systems.prosthesis.scene import NO_ITEM
from intentsim.systems.shared.hmm_forward import softmax_log_likelihoods
from intentsim.systems.shared.system_contexts import (
    check_integer,
    check_timing,
    declare_periodic_update,
)

#: Default update period: the 30 Hz tracker clock.
DEFAULT_PERIOD = 1.0 / 30.0


class ItemHmmClassifier(LeafSystem):
    """Classifies a reach by the item model with the largest likelihood (eq. 23 of
    Sharif et al.), updated online with an incremental scaled forward recursion.

    .. pydrake_system::

        name: ItemHmmClassifier
        input_ports:
        - measurement
        - measurement_valid (optional)
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
        - log_likelihoods

    Every ``period`` seconds (the tracker frame, default 1/30 s, first sample
    at ``offset``) the system reads ``measurement`` (3, scene frame). The sample
    is skipped -- state untouched -- if ``measurement_valid`` (if connected)
    is ≤ 0.5 or the measurement is not finite. Otherwise, for each class κ,
    the bank's features are computed w.r.t. item κ of ``scene`` (default: the
    items the bank was trained with), standardised with class κ's scaler and
    pushed through model κ's forward recursion
    (:func:`~intentsim.systems.prosthesis.item_hmm_bank.prosthesis_step`):
    O(Σ N_κ²) work per sample whatever the length of the reach. A
    :class:`~intentsim.systems.prosthesis.item_hmm_bank.CandidateHmmBank` (feature
    set O(5)) has no items of its own: it scores each of the ``scene``'s K items
    (required) with its two shared models, and ``log_likelihoods`` holds the K
    log-likelihood ratios s_κ, with the bank's forgetting (each frame's evidence fades
    by γ per valid sample; the module docstring of
    :mod:`~intentsim.systems.prosthesis.item_hmm_bank`).

    Outputs: ``log_likelihoods`` (K) is ``log p(O^[κ]_1..O^[κ]_t | λ_κ)`` in
    unscaled feature units (the bank adds its scalers' log Jacobian);
    ``item_probabilities`` is their softmax (uniform before the first sample);
    ``predicted_item`` is their argmax (ties: lowest index), or −1 during the
    first ``undecided_steps`` sampling steps, valid or not (25, the paper's T+Q,
    is the frames its protocol excludes; the particle filter decides one frame
    earlier, on its T+Q-th frame, so from frame 25 on both are decided whatever
    the dropouts; :attr:`warmup_frames`), and always −1 before the first valid
    sample; ``time_to_arrive`` is always −1 (an HMM does not estimate it).

    ``no_item`` (a candidate bank only) adds "no item" as one more hypothesis whose
    score is 0: the likelihood ratio of a candidate that looks no more like a target
    than like a non-target. ``item_probabilities`` then has K + 1 entries (softmax of
    [s_1, ..., s_K, 0], "no item" last) and ``predicted_item`` is −2 while no
    candidate's recent frames are more target-like than not (with the bank's
    forgetting, s_κ is recent evidence).

    All outputs depend on the discrete state only (no direct feedthrough):
    ``log_likelihoods`` is a state output port, the other outputs declare the
    state they read as their only prerequisites. The update also runs as a
    forced discrete update, so ``CalcForcedDiscreteVariableUpdate`` steps the
    classifier by one sample.
    """

    def __init__(self, bank: ProsthesisBank, *, scene=None, period: float = DEFAULT_PERIOD,
                 offset: float = 0.0, undecided_steps: int = 0, no_item: bool = False):
        """
        Args:
            bank: the per-item models.
            scene: the scene whose items the features are relative to (default:
                the item positions stored in the bank); its item count must match.
            period: update period in seconds (default 1/30 s).
            offset: time of the first update (s), in [0, period).
            undecided_steps: sampling steps before the first decision (0).
            no_item: judge "no item" (a candidate bank only): see the class docstring.
        """
        super().__init__()
        if not isinstance(bank, (ItemHmmBank, CandidateHmmBank)):
            raise TypeError(f"bank must be an ItemHmmBank or a CandidateHmmBank, got "
                            f"{type(bank).__name__}")
        self._period, offset = check_timing(period, offset)
        self._undecided_steps = check_integer(undecided_steps, "undecided_steps", 0)
        self._bank = bank
        self._items = bank.items_for(scene)
        k = len(self._items)
        if no_item and not isinstance(bank, CandidateHmmBank):
            raise ValueError("no_item: only a candidate bank (feature set O(5)) can judge "
                             '"no item"; its scores are likelihood ratios against a non-target')
        self._no_item = bool(no_item)
        state = initial_online_state(bank, k)
        self._measurement = self.DeclareVectorInputPort("measurement", 3)
        self._valid = self.DeclareVectorInputPort("measurement_valid", 1)
        self._features_index = self.DeclareDiscreteState(state.features)
        self._alphas_index = self.DeclareDiscreteState(max(state.alphas.size, 1))
        self._ll_index = self.DeclareDiscreteState(k)
        self._count_index = self.DeclareDiscreteState(1)
        self._steps_index = self.DeclareDiscreteState(1)  # every sampling step, valid or not
        ll_ticket = {self.discrete_state_ticket(self._ll_index)}
        decided_ticket = ll_ticket | {self.discrete_state_ticket(self._count_index),
                                      self.discrete_state_ticket(self._steps_index)}
        self.DeclareVectorOutputPort(
            "item_probabilities", k + int(self._no_item), self._calc_probabilities,
            prerequisites_of_calc=ll_ticket
        )
        self.DeclareVectorOutputPort(
            "predicted_item", 1, self._calc_prediction, prerequisites_of_calc=decided_ticket
        )
        self.DeclareVectorOutputPort(
            "time_to_arrive", BasicVector([-1.0]), self._calc_time_to_arrive,
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclareStateOutputPort("log_likelihoods", self._ll_index)
        declare_periodic_update(self, self._period, offset, self._update)

    # ------------------------------------------------------------ accessors

    @property
    def bank(self) -> ProsthesisBank:
        return self._bank

    @property
    def period(self) -> float:
        return self._period

    @property
    def undecided_steps(self) -> int:
        return self._undecided_steps

    @property
    def warmup_frames(self) -> int:
        """Frames before the first decision: ``undecided_steps``."""
        return self._undecided_steps

    def observation_count(self, context) -> int:
        """Valid samples processed so far."""
        return int(context.get_discrete_state(self._count_index).value()[0])

    # ------------------------------------------------------------ outputs

    def _log_likelihoods(self, context) -> np.ndarray:
        return context.get_discrete_state(self._ll_index).value()

    def _scores(self, context) -> np.ndarray:
        """The hypotheses' scores: the K log-likelihoods (ratios), and 0 for "no item"."""
        ll = self._log_likelihoods(context)
        return np.append(ll, 0.0) if self._no_item else ll

    def _calc_probabilities(self, context, output) -> None:
        output.SetFromVector(softmax_log_likelihoods(self._scores(context)))

    def _calc_prediction(self, context, output) -> None:
        steps = context.get_discrete_state(self._steps_index).GetAtIndex(0)
        decided = steps > self._undecided_steps and self.observation_count(context) > 0
        best = int(np.argmax(self._scores(context)))
        if not decided:
            output.SetAtIndex(0, -1.0)
        else:
            output.SetAtIndex(0, float(NO_ITEM if best == len(self._items) else best))

    def _calc_time_to_arrive(self, context, output) -> None:
        output.SetAtIndex(0, -1.0)

    # ------------------------------------------------------------ update

    def _update(self, context, discrete_state):
        steps = context.get_discrete_state(self._steps_index).GetAtIndex(0)
        discrete_state.get_mutable_vector(self._steps_index).SetAtIndex(0, steps + 1)
        if self._valid.HasValue(context) and not self._valid.Eval(context)[0] > 0.5:
            return EventStatus.Succeeded()  # the sample is skipped; only the step counts
        z = self._measurement.Eval(context)
        if not np.all(np.isfinite(z)):
            return EventStatus.Succeeded()
        state = OnlineState(
            features=context.get_discrete_state(self._features_index).value().copy(),
            alphas=context.get_discrete_state(self._alphas_index).value().copy(),
            log_likelihoods=self._log_likelihoods(context).copy(),
            count=self.observation_count(context),
        )
        new = prosthesis_step(self._bank, self._items, state, z)
        discrete_state.get_mutable_vector(self._features_index).SetFromVector(new.features)
        discrete_state.get_mutable_vector(self._alphas_index).SetFromVector(new.alphas)
        discrete_state.get_mutable_vector(self._ll_index).SetFromVector(new.log_likelihoods)
        discrete_state.get_mutable_vector(self._count_index).SetAtIndex(0, float(new.count))
        return EventStatus.Succeeded()
