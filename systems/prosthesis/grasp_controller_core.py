"""When to pre-shape and when to close a prosthetic hand, from an intent estimate: the
pure core of :class:`~intentsim.systems.prosthesis.grasp_controller.GraspController`
(no Drake).

The controller reads only the estimator port contract (``item_probabilities``,
``predicted_item``, ``time_to_arrive``) and the palm as the tracker measured it
(NaN in a dropout), for the approach gate, the fallback and the kinematic timings
below. Per frame (:func:`controller_step`):

1. **Hold** while the estimate is undecided: ``predicted_item`` is −1 (or not an
   item index) or its probability is below ``confidence`` (or NaN). The hand
   stays open and unshaped (grip command −1: no pattern change).
2. **Pre-shape** once confident: the grip command becomes the leading item's
   grasp (the scene's ``grasp``); the hand stays open. A later confident frame
   for another item re-shapes; an undecided frame keeps the last pre-shape
   (the hand cannot profit from dropping it).
3. **Close** on a confident frame when the hand is due to close: with a time to
   arrive t_a (finite, >= 0), when ``t_a <= lead_k + closing_margin``, lead_k
   being the time the hand takes from fully open to within ``tolerance`` of item
   k's width (:func:`~intentsim.systems.prosthesis.prosthetic_hand_core.time_to_reach`):
   so that the hand is closed at the predicted arrival (``closing_margin`` > 0
   closes earlier), and only once the palm is within ``approach_distance`` of the
   item's centre (a hand does not close in free space on an early estimate; the
   gate measures the latest palm seen in the kept frames, so a dropout does not
   shut it, and with none seen it stays shut; ``.inf`` disables it).
   **Fallback** when the estimator does not estimate t_a (``time_to_arrive`` −1,
   or any negative number: the HMM bank, the nearest-item baseline): close when
   the palm is within ``close_distance`` of the leading item's centre (a
   distance, not a time: those estimators say nothing about when; measured like
   the gate). A NaN ``time_to_arrive`` never closes. The aperture command is
   then the leading item's width, and the decision is final
   (committed): the hand does not reopen on a later, noisier frame, and the grip
   stays (the hand could not switch pattern closed anyway).

**Pre-close** (``preclose_clearance`` c, default 5 cm; ``.inf`` keeps the hand open until
step 3, as before it existed): while pre-shaped and not yet due, the aperture command is the
leading item's width plus c, once the hand's grip is that item's (a pattern switch runs on
an open hand only, so the hand stays open until it is done). As a person's grip aperture
scales with the object during the reach and closes on it only at the end (Jeannerod 1984,
J Motor Behav 16:235–254; Smeets and Brenner 1999, Motor Control 3:237–271), the close of
step 3 then travels c instead of the whole aperture, and its lead (the time the hand takes
from its aperture now to the width) shrinks with it: the timing has to be right only over
the reach's last tenths of a second. The controller knows where its hand is from its own
commands (an efference copy: :func:`~intentsim.systems.prosthesis.prosthetic_hand_core.step`
over the commands it held, in :attr:`ControllerState.hand_state`, stepped on after a
commit too), so step 3's lead is the predicted hand's ``time_to_reach`` from its current
aperture (from the open hand: the static lead of the plan), plus, for a pre-closed hand
whose grip is not the item's, the reopening to the switch's aperture and the switch
(:meth:`GraspPlan.lead`). A close committed on such a hand commands it open until it can
switch (the one reopening a committed hand makes; it would otherwise stall half open,
the switch never running). c, the clearance over the object for the fingertips and the
tracker's error, was chosen with the timing (``evaluate grasp --tune``, paper world,
subjects 0–7): 5 cm, about the few centimetres by which a person's maximum grip
aperture exceeds the object (Jeannerod 1984).

**Timing** (``timing``): which time to arrive step 3 compares with the lead.

- ``estimate``: the estimator's t_a, as above (the default before the kinematic
  timing existed).
- ``kinematic``: a time to contact from the
  palm alone, Lee's tau (Lee 1976, Perception 5:437–459: the gap over its
  closing rate, the variable motor control finds timing interceptions and
  grasps): over the last ``tau_window``
  frames of the palm, the gap to the leading item g_i = |palm_i − centre| −
  ``contact_distance`` (the palm stops at the object's face, not its centre) is
  fitted by a straight line in time (least squares: the smoothing), and
  τ = g(now) / (−dg/dt) from the fit (:func:`time_to_contact`); the time to
  arrive is ``tau_gain`` · τ. τ assumes a constant closing speed; a hand
  that decelerates to rest at the object arrives later (2τ under a constant
  deceleration, 3τ in a minimum-jerk tail), hence the gain. A hand not closing
  in (fitted speed <= 0) is never due; frames with a non-finite palm (tracker
  dropouts) are left out of the fit; fewer than two finite frames or a
  non-finite current palm give no τ, and the hand stays open. Every estimator is
  then timed by τ (those without a t_a too), and ``time_to_arrive`` only has to
  be non-NaN. A palm within ``close_distance`` of the item closes whatever τ
  says (the fallback's rule as a backstop: a hand that came to rest just short
  of ``contact_distance`` has no finite τ, and would otherwise never close).
- ``fused``: the later of the estimator's t_a and ``tau_gain`` · τ (both run
  short -- a particle filter's t_a late in a reach, τ on a decelerating hand --
  so the later one closes less early); τ alone for an estimator without a t_a.
- ``minimum_jerk`` (the default, chosen by the tuning): the time to arrive of a
  minimum-jerk reach (Flash & Hogan 1985, J Neurosci 5:1688–1703) fitted to the
  palm's gap to the leading item over the last ``fit_window`` frames
  (:func:`minimum_jerk_time_to_arrive`): where τ reads the last few frames and
  needs a gain for the deceleration, the fit uses the whole reach seen so far and
  the deceleration is in the model; the stopping gap is fitted too, so no contact
  distance. No distance backstop (the fit of a hand at rest at the object says
  0). Like ``kinematic``, it times every estimator, those without a t_a too.
  Beware the match: the paper world's simulated reaches *are* minimum-jerk
  (:mod:`~intentsim.systems.prosthesis.reach_kinematics`), so there the model is
  exact up to tracker noise and the path's bow; the surround world's asymmetric
  profiles are not, and recorded human reaches will deviate more.

In every mode the approach gate applies and a NaN ``time_to_arrive`` never
closes. The controller keeps the palms of the last ``tau_window`` frames
(``fit_window`` for ``minimum_jerk``) in its state (:class:`ControllerState`);
a NaN palm (a tracker dropout) is kept as a NaN row, left out of the fits.

Outputs are never NaN: grip command −1 or a pattern index, aperture command the
open aperture or an item's width.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np
from scipy import optimize

from intentsim.systems.prosthesis import prosthetic_hand_core as hand
from intentsim.systems.prosthesis.reach_kinematics import minimum_jerk_progress
from intentsim.systems.prosthesis.scene import Scene

#: The hand is closed on an object when its aperture is within this of the object's
#: width (m): 5 mm, about the slack of a compliant finger pad.
CLOSED_TOLERANCE = 0.005
#: Fewest finite palms a minimum-jerk fit is made from.
MIN_FIT_FRAMES = 10
#: Least approach (m) a minimum-jerk fit must explain: below it the window holds a hand
#: at rest (tracker jitter is ~5 mm), which the fit cannot tell arrived from not started.
MIN_FIT_APPROACH = 0.02


@dataclasses.dataclass
class GraspControllerParams:
    """Tuning of the controller (see the module docstring). The defaults were chosen
    on the training subjects (0–7) of the paper world's default dataset, by the
    procedure of :mod:`intentsim.diagrams.prosthesis.grasp_evaluation` (``intentsim
    evaluate grasp --tune``)."""

    #: Least probability of the leading item to act on (pre-shape, close).
    confidence: float = 0.5
    #: Seconds before the predicted arrival by which the hand is to be closed (tuned
    #: with the minimum-jerk timing: the tracker's latency and the fit's lateness).
    closing_margin: float = 0.15
    #: Fallback without a time to arrive: close within this distance (m) of the item.
    close_distance: float = 0.06
    #: A timed closure waits until the palm is within this distance (m) of the item.
    approach_distance: float = 0.12
    #: Time to arrive the closure uses: ``estimate``, ``kinematic``, ``fused`` or
    #: ``minimum_jerk``.
    timing: str = "minimum_jerk"
    #: Frames of the palm the kinematic time to contact is fitted over (>= 2). This and
    #: the next two were chosen when ``kinematic`` was the default, on the prefiltered palm.
    tau_window: int = 8
    #: Kinematic time to arrive = tau_gain * tau (tau: constant closing speed).
    tau_gain: float = 2.0
    #: Palm-to-item-centre distance (m) at contact: the gap tau closes.
    contact_distance: float = 0.05
    #: Frames of the palm the ``minimum_jerk`` timing is fitted over (>= 10).
    fit_window: int = 90
    #: Pre-close: the aperture (m) over the leading item's width the hand closes to while
    #: pre-shaped (> the closed tolerance; ``.inf``: stays open until it closes).
    preclose_clearance: float = 0.05

    TIMINGS: ClassVar[tuple[str, ...]] = ("estimate", "kinematic", "fused", "minimum_jerk")

    @property
    def history_frames(self) -> int:
        """Palms the controller keeps: what its timing fits over."""
        return int(self.fit_window if self.timing == "minimum_jerk" else self.tau_window)

    def timed_by_estimate(self):
        """These parameters (or a subclass's, e.g. the scenario schema) for an estimator
        whose time to arrive is the truth (the oracle): ``timing: estimate``, no
        ``closing_margin`` and no approach gate -- a kinematic timing would replace the
        true t_a by an estimate from the palm, a margin tuned for an estimate's bias
        would only move a closure that is on time, and the gate guards against an
        estimate's errors, which the truth does not make (gated, the oracle would bound
        this controller, not grasping on the estimate)."""
        return dataclasses.replace(self, timing="estimate", closing_margin=0.0,
                                   approach_distance=math.inf)

    def validate(self) -> None:
        if not (math.isfinite(self.confidence) and 0 <= self.confidence <= 1):
            raise ValueError(f"confidence: must be in [0, 1], got {self.confidence}")
        if not math.isfinite(self.closing_margin):
            raise ValueError(f"closing_margin: must be finite seconds, got "
                             f"{self.closing_margin}")
        if not (math.isfinite(self.close_distance) and self.close_distance >= 0):
            raise ValueError(f"close_distance: must be >= 0 m, got {self.close_distance}")
        if not self.approach_distance >= 0:  # .inf allowed: no gate
            raise ValueError(f"approach_distance: must be >= 0 m (.inf: none), got "
                             f"{self.approach_distance}")
        if self.timing not in self.TIMINGS:
            raise ValueError(f"timing: must be one of {', '.join(self.TIMINGS)}, got "
                             f"{self.timing!r}")
        if isinstance(self.tau_window, bool) or not (
                float(self.tau_window).is_integer() and self.tau_window >= 2):
            raise ValueError(f"tau_window: must be a whole number of frames >= 2, got "
                             f"{self.tau_window}")
        if isinstance(self.fit_window, bool) or not (
                float(self.fit_window).is_integer() and self.fit_window >= MIN_FIT_FRAMES):
            raise ValueError(f"fit_window: must be a whole number of frames >= "
                             f"{MIN_FIT_FRAMES}, got {self.fit_window}")
        if not (math.isfinite(self.tau_gain) and self.tau_gain > 0):
            raise ValueError(f"tau_gain: must be > 0, got {self.tau_gain}")
        if not (math.isfinite(self.contact_distance) and self.contact_distance >= 0):
            raise ValueError(f"contact_distance: must be >= 0 m, got {self.contact_distance}")
        if not self.preclose_clearance > CLOSED_TOLERANCE:  # .inf allowed: no pre-close
            raise ValueError(f"preclose_clearance: must be > {CLOSED_TOLERANCE} m (the closed "
                             f"tolerance; .inf: none), got {self.preclose_clearance}")


@dataclasses.dataclass(frozen=True)
class ControllerState:
    """The item pre-shaped for (−1: none yet), the item closed on (−1: open), the
    palms of the last frames, oldest first (at most
    :attr:`GraspControllerParams.history_frames`; NaN rows: dropouts), and the hand as the
    controller's commands have moved it (the efference copy; None: the open hand it
    starts with, as :meth:`GraspPlan.open_hand`)."""

    shaped_item: int = -1
    closing_item: int = -1
    palms: tuple = ()
    hand_state: hand.HandState | None = None


@dataclasses.dataclass(frozen=True)
class GraspPlan:
    """What the controller knows of the scene, the hand and its clock: per item its grasp
    index, width (m), centre (scene frame) and the hand's closing lead time (s); the
    open aperture (m) and the frame period (s)."""

    grasps: np.ndarray
    widths: np.ndarray
    positions: np.ndarray
    leads: np.ndarray
    open_aperture: float
    period: float = 1.0 / 30.0
    #: The hand (the controller's efference copy of it steps with these) and the closed
    #: tolerance (m).
    hand_params: hand.HandParams = dataclasses.field(default_factory=hand.HandParams)
    tolerance: float = CLOSED_TOLERANCE

    def open_hand(self) -> hand.HandState:
        return hand.open_hand(self.hand_params)

    def lead(self, item: int, predicted: hand.HandState | None) -> float:
        """Seconds the hand takes to close on ``item`` from ``predicted`` (None: open).
        A pre-closed hand whose grip is not the item's must first reopen to the switch's
        aperture and switch: those times are added (the open hand's lead is the plan's
        static one, as before the pre-close)."""
        if predicted is None or predicted.aperture == self.open_aperture:
            return float(self.leads[item])
        h, width = self.hand_params, float(self.widths[item])
        if predicted.grip == self.grasps[item] and not predicted.switching:
            return hand.time_to_reach(predicted.aperture, width, self.tolerance, h)
        reopen = max(self.open_aperture - h.switch_min_aperture, 1e-9)
        elapsed = predicted.switch_elapsed if predicted.pending_grip == self.grasps[item] else 0.0
        return (hand.time_to_reach(predicted.aperture, self.open_aperture, reopen, h)
                + max(h.switch_time - elapsed, 0.0)
                + hand.time_to_reach(h.switch_min_aperture, width, self.tolerance, h))

    @classmethod
    def of(cls, scene: Scene, hand_params: hand.HandParams,
           tolerance: float = CLOSED_TOLERANCE, period: float = 1.0 / 30.0) -> GraspPlan:
        widths = np.asarray(scene.item_widths, dtype=float)
        for name, width in zip(scene.item_names, widths, strict=True):
            if width > hand_params.max_aperture:
                raise ValueError(
                    f"item {name!r} is {width:.3f} m wide, more than the hand opens "
                    f"(hand.max_aperture {hand_params.max_aperture:.3f} m): it cannot be "
                    "grasped; narrow the item or open the hand wider")
        leads = np.array([hand.time_to_reach(hand_params.max_aperture, w, tolerance,
                                             hand_params) for w in widths])
        return cls(scene.item_grasp_indices, widths, np.asarray(scene.item_positions, float),
                   leads, float(hand_params.max_aperture), float(period), hand_params,
                   float(tolerance))


def leading_item(probabilities, predicted_item, confidence: float) -> int:
    """The predicted item if it is an item index with probability >= confidence, else −1."""
    k = float(np.asarray(predicted_item, dtype=float).reshape(-1)[0])
    p = np.asarray(probabilities, dtype=float).reshape(-1)
    if not (math.isfinite(k) and k.is_integer() and 0 <= k < p.size):
        return -1
    k = int(k)
    return k if math.isfinite(p[k]) and p[k] >= confidence else -1


def time_to_contact(palms, target, period: float, contact_distance: float = 0.0) -> float:
    """Lee's tau of a palm closing on ``target``: the gap |palm − target| −
    ``contact_distance`` over the frames ``palms`` (n, 3; oldest first, ``period``
    s apart, the last one now) fitted by a line, its value now over its closing
    rate (s). NaN: no estimate (the current palm not finite, or fewer than two
    finite frames); inf: the palm is not closing in. A gap already closed is 0."""
    palms = np.asarray(palms, dtype=float).reshape(-1, 3)
    if palms.shape[0] < 2 or not np.all(np.isfinite(palms[-1])):
        return math.nan
    gap = np.linalg.norm(palms - np.asarray(target, dtype=float), axis=1) - contact_distance
    times = (np.arange(palms.shape[0]) - (palms.shape[0] - 1)) * period
    finite = np.isfinite(gap)
    if np.count_nonzero(finite) < 2:
        return math.nan
    times, gap = times[finite], gap[finite]
    t_mean, gap_mean = times.mean(), gap.mean()
    slope = float(np.dot(times - t_mean, gap - gap_mean) / np.dot(times - t_mean,
                                                                   times - t_mean))
    if not slope < 0:
        return math.inf
    return max(gap_mean - slope * t_mean, 0.0) / -slope


def _linear_fits(times, gaps, remaining, duration):
    """For candidate (time to arrive, duration) pairs, the least-squares fit of
    gap(t) = g_f + A (1 − s(φ(t))) in closed form: (residual, g_f, A) arrays, the
    residual inf where A <= 0 or the model is flat over the frames."""
    phase = np.clip(1.0 - (remaining[:, None] - times[None, :]) / duration[:, None], 0.0, 1.0)
    basis = 1.0 - minimum_jerk_progress(phase)
    basis_mean = basis.mean(axis=1)
    basis = basis - basis_mean[:, None]
    centred = gaps - gaps.mean()
    spread = np.einsum("ij,ij->i", basis, basis)
    scale = basis @ centred / np.maximum(spread, 1e-300)
    residual = centred @ centred - scale * (basis @ centred)
    residual = np.where((scale > 0) & (spread > 1e-12), residual, np.inf)
    return residual, gaps.mean() - scale * basis_mean, scale


#: The coarse grid the minimum-jerk fit starts from: time to arrive (s) and duration
#: (s, log-spaced).
FIT_REMAINING = np.arange(0.0, 3.0 + 1e-9, 0.1)
FIT_DURATIONS = np.geomspace(0.3, 8.0, 25)


def minimum_jerk_time_to_arrive(palms, target, period: float) -> float:
    """The time (s) until a palm reaching ``target`` arrives, from a minimum-jerk fit to
    its gap over the frames ``palms`` (n, 3; oldest first, ``period`` s apart, the
    last one now). The gap |palm − target| is fitted as g_f + A (1 − s(φ)), φ the
    reach's phase: 0 before it starts, 1 from arrival on, by least squares in the
    time to arrive, the duration, the stopping gap g_f and the amplitude A > 0: from
    the best point of a coarse grid (:data:`FIT_REMAINING` x :data:`FIT_DURATIONS`,
    g_f and A in closed form at each), refined by a bounded trust-region solve. The
    palm stops short of the centre by an unknown standoff, which g_f absorbs (no
    contact distance to tune), and the whole fitted reach constrains the arrival,
    not the last few frames (which, on a decelerating hand, say little about it).
    Frames with a non-finite palm (dropouts, the current one too) are left out.
    NaN: no estimate (fewer than :data:`MIN_FIT_FRAMES` finite frames, or an
    approach A below :data:`MIN_FIT_APPROACH`: a hand at rest)."""
    palms = np.asarray(palms, dtype=float).reshape(-1, 3)
    if palms.shape[0] < MIN_FIT_FRAMES:
        return math.nan
    gaps = np.linalg.norm(palms - np.asarray(target, dtype=float), axis=1)
    times = (np.arange(palms.shape[0]) - (palms.shape[0] - 1)) * period
    finite = np.isfinite(gaps)
    if np.count_nonzero(finite) < MIN_FIT_FRAMES:
        return math.nan
    times, gaps = times[finite], gaps[finite]
    remaining, duration = (g.ravel() for g in np.meshgrid(FIT_REMAINING, FIT_DURATIONS))
    residuals, offsets, scales = _linear_fits(times, gaps, remaining, duration)
    best = int(np.argmin(residuals))
    if not np.isfinite(residuals[best]):
        return math.nan  # the palm has not approached the target over the window

    def misfit(x):
        phase = np.clip(1.0 - (x[2] - times) / x[3], 0.0, 1.0)
        return x[0] + x[1] * (1.0 - minimum_jerk_progress(phase)) - gaps

    start = [offsets[best], scales[best], remaining[best], duration[best]]
    lower, upper = [-np.inf, 0.0, 0.0, FIT_DURATIONS[0]], [np.inf, np.inf, 10.0, 20.0]
    start = np.clip(start, lower, upper)
    fit = optimize.least_squares(misfit, start, bounds=(lower, upper),
                                 x_scale=[0.01, 0.1, 0.1, 0.5])
    return float(fit.x[2]) if fit.x[1] >= MIN_FIT_APPROACH else math.nan


def kinematic_time_to_arrive(item: int, time_to_arrive: float, palms, plan: GraspPlan,
                             params: GraspControllerParams) -> float:
    """The time to arrive a ``kinematic``, ``fused`` or ``minimum_jerk`` closure compares
    with the lead (see the module): ``tau_gain`` · tau, or for ``fused`` the later of
    that and a non-negative ``time_to_arrive``, or the minimum-jerk fit. NaN: no
    estimate."""
    if params.timing == "minimum_jerk":
        return minimum_jerk_time_to_arrive(palms, plan.positions[item], plan.period)
    tau = params.tau_gain * time_to_contact(palms, plan.positions[item], plan.period,
                                            params.contact_distance)
    if params.timing == "fused" and time_to_arrive >= 0 and not math.isnan(tau):
        return max(tau, time_to_arrive)
    return tau


def is_due(item: int, time_to_arrive: float, palm, plan: GraspPlan,
           params: GraspControllerParams, palms=(), predicted: hand.HandState | None = None
           ) -> bool:
    """Whether the hand must start closing on ``item`` now (see the module); ``palms``:
    the recent palms, the current one last (the kinematic timings); ``predicted``: the
    hand now (None: open), whose aperture sets the lead. The gate and the
    fallback measure the latest finite palm of ``palms`` (``palm`` without them): a
    dropout does not move the hand away; with no finite palm there is no distance,
    which fails the gate (unless there is none, ``.inf``) and the fallback."""
    if not math.isfinite(time_to_arrive):
        return False
    seen = np.asarray(palms if len(palms) else [palm], dtype=float).reshape(-1, 3)[::-1]
    seen = seen[np.all(np.isfinite(seen), axis=1)]  # newest first
    distance = (float(np.linalg.norm(seen[0] - plan.positions[item])) if len(seen)
                else math.nan)
    if not (distance <= params.approach_distance or params.approach_distance == math.inf):
        return False
    if params.timing != "estimate":
        if distance <= params.close_distance and params.timing != "minimum_jerk":
            return True  # at the object: a hand at rest there has no finite tau
        timed = kinematic_time_to_arrive(item, time_to_arrive, palms, plan, params)
        return timed <= plan.lead(item, predicted) + params.closing_margin  # NaN: False
    if time_to_arrive >= 0:
        return time_to_arrive <= plan.lead(item, predicted) + params.closing_margin
    return distance <= params.close_distance


def controller_step(state: ControllerState, probabilities, predicted_item,
                    time_to_arrive: float, palm, plan: GraspPlan,
                    params: GraspControllerParams) -> ControllerState:
    """The controller's state after one frame of the estimate."""
    # The hand now: where the commands held since the last frame have moved it.
    predicted = hand.step(state.hand_state or plan.open_hand(),
                          *commands(state, plan, params), plan.period, plan.hand_params)
    if state.closing_item >= 0:  # committed: only the hand moves on
        return dataclasses.replace(state, hand_state=predicted)
    palm = tuple(float(x) for x in np.asarray(palm, dtype=float).reshape(3))
    palms = (state.palms + (palm,))[-params.history_frames:]
    item = leading_item(probabilities, predicted_item, params.confidence)
    if item < 0:
        return dataclasses.replace(state, palms=palms, hand_state=predicted)  # hold
    due = is_due(item, float(time_to_arrive), palm, plan, params, palms, predicted)
    return ControllerState(shaped_item=item, closing_item=item if due else -1, palms=palms,
                           hand_state=predicted)


def commands(state: ControllerState, plan: GraspPlan,
             params: GraspControllerParams) -> tuple[float, float]:
    """(grip command, aperture command) of a controller state."""
    shaped, h = state.shaped_item, state.hand_state
    grip = float(plan.grasps[shaped]) if shaped >= 0 else -1.0
    # The hand has the shaped item's grip (a switch runs only on an open hand, so until
    # it has, a pre-closed hand reopens first, and a committed one to the switch's aperture).
    gripped = shaped >= 0 and h is not None and h.grip == plan.grasps[shaped] and not (
        h.switching)
    if state.closing_item >= 0:  # the width, once the hand is open enough to switch
        if gripped or h is None or h.aperture >= plan.hand_params.switch_min_aperture:
            return grip, float(plan.widths[state.closing_item])
        return grip, plan.open_aperture
    if gripped and math.isfinite(params.preclose_clearance):
        return grip, min(plan.open_aperture, float(plan.widths[shaped])
                         + params.preclose_clearance)
    return grip, plan.open_aperture
