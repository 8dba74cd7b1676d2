"""The maths of the three baseline intent estimators, as pure numpy functions.

A pure core (no Drake) behind
:class:`~intentsim.systems.prosthesis.nearest_item_estimator.NearestItem`,
:class:`~intentsim.systems.prosthesis.heading_estimator.Heading` and
:class:`~intentsim.systems.prosthesis.goal_inference_estimator.GoalInference`.
Shapes: ``items`` (K, 3) item centres and points (3,), metres, scene frame;
times in seconds. Every estimate is an :class:`Estimate` in the units of the
estimator port contract (probabilities (K) summing to 1, predicted item index
or −1, time to arrive in seconds or −1).

* **nearest item**: score_k = −‖q − x_k‖; probabilities
  softmax(−‖q − x_k‖ / ℓ) with the length scale ℓ = :data:`NEAREST_LENGTH_SCALE`.
* **heading**: d = q_now − q_then over the last ``frames`` valid samples;
  score_k = cos∠(d, x_k − q_now); probabilities softmax(cos / τ) with the
  temperature τ = :data:`HEADING_TEMPERATURE`; speed ‖d‖ / (t_now − t_then).
* **goal inference** (Dragan and Srinivasa, IJRR 2013, eq. for P(g | ξ_S→Q)):
  cost_g = C(ξ_S→Q) + V_g(Q) − V_g(S), C the path length travelled since S,
  V_g the straight distance to item g; probabilities softmax(−β cost) (uniform
  prior); speed = the last step's length over its duration. C is the same for
  every goal, so it cancels in the normalisation (neither the decision nor the
  probabilities depend on it), and the decision (argmin cost) does not depend
  on β: β only shapes the probabilities.

Decisions (:func:`decide`) are the argmax of the scores, or −1 when the best two
are equal within :data:`TIE_TOLERANCE` (relative to max(1, |best|)). A time to
arrive is distance / speed, or −1 when there is no decision or the speed is
below :data:`MIN_SPEED` (the hand is at rest: no finite estimate).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from intentsim.systems.prosthesis.scene import NO_ITEM

#: Best two scores closer than this (relative to max(1, |best|)) are a tie: no decision.
TIE_TOLERANCE = 1e-9
#: Below this speed (m/s) the hand is at rest and the time to arrive is not estimated.
MIN_SPEED = 1e-3
#: Nearest-item softmax length scale ℓ (m): the regions' radius in the paper's scene
#: (5 cm). Fixed a priori, not tuned on results.
NEAREST_LENGTH_SCALE = 0.05
#: Heading softmax temperature τ (cosine units): a 0.1 lead in cosine is a factor e.
#: Fixed a priori, not tuned on results.
HEADING_TEMPERATURE = 0.1
#: Goal-inference rationality β (1/m), chosen on training subjects only: see
#: :class:`~intentsim.systems.prosthesis.goal_inference_estimator.GoalInference`.
GOAL_INFERENCE_BETA = 200.0
#: Vectors shorter than this (m) have no direction (their cosine is taken as 0).
_MIN_LENGTH = 1e-12


class Estimate(NamedTuple):
    """One estimator output, in the port contract's units."""

    item_probabilities: np.ndarray  # (K,), or (K + 1,) with "no item" last
    predicted_item: int  # index, -1 (undecided / tie) or NO_ITEM (-2, "no item")
    time_to_arrive: float  # seconds, or -1 (not estimated)


# -- shared pieces -------------------------------------------------------------

def contract_values(estimate: Estimate) -> dict[str, np.ndarray]:
    """The estimate as the contract's output vectors, by port name."""
    return {"item_probabilities": np.asarray(estimate.item_probabilities, dtype=float),
            "predicted_item": np.array([float(estimate.predicted_item)]),
            "time_to_arrive": np.array([float(estimate.time_to_arrive)])}


def check_items(items) -> np.ndarray:
    """``items`` as a finite (K, 3) float array, K >= 2 (ValueError otherwise)."""
    items = np.asarray(items, dtype=float)
    if items.ndim != 2 or items.shape[1] != 3 or items.shape[0] < 2:
        raise ValueError(f"items must have shape (K, 3) with K >= 2, got {items.shape}")
    if not np.all(np.isfinite(items)):
        raise ValueError("item positions must be finite")
    return items


def is_valid_measurement(measurement, valid_flag: float | None = None) -> bool:
    """A measurement is used iff every coordinate is finite and the flag (if any) is > 0.5."""
    if valid_flag is not None and not valid_flag > 0.5:
        return False
    return bool(np.all(np.isfinite(measurement)))


def uniform(num_items: int) -> np.ndarray:
    """The (K,) uniform distribution: the estimate before any decision."""
    return np.full(num_items, 1.0 / num_items)


def softmax(scores: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    """softmax(scores / temperature), (K,) -> (K,), computed stably (max subtracted)."""
    s = np.asarray(scores, dtype=float) / temperature
    e = np.exp(s - np.max(s))
    return e / e.sum()


def decide(scores: np.ndarray, tolerance: float = TIE_TOLERANCE) -> int:
    """argmax of ``scores`` (K,), or −1 when the best two are within ``tolerance``
    (relative to max(1, |best|)) or a score is not finite."""
    scores = np.asarray(scores, dtype=float)
    if not np.all(np.isfinite(scores)):
        return -1
    order = np.argsort(scores)[::-1]
    best, second = scores[order[0]], scores[order[1]]
    if best - second <= tolerance * max(1.0, abs(best)):
        return -1
    return int(order[0])


def time_to_arrive(distance: float, speed: float, min_speed: float = MIN_SPEED) -> float:
    """``distance / speed`` (s), or −1 when the speed is below ``min_speed`` (or unknown)."""
    if not (math.isfinite(speed) and speed >= min_speed and math.isfinite(distance)):
        return -1.0
    return float(distance / speed)


def distances(items: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Straight distances ‖point − x_k‖ (K,)."""
    return np.linalg.norm(np.asarray(items, dtype=float) - np.asarray(point, dtype=float),
                          axis=1)


# -- nearest item --------------------------------------------------------------

def nearest_item_estimate(items: np.ndarray, point: np.ndarray,
                          length_scale: float = NEAREST_LENGTH_SCALE) -> Estimate:
    """The item nearest ``point``; probabilities softmax(−distance / ``length_scale``).

    No time to arrive (−1). Two items at the same distance are a tie (−1).
    """
    d = distances(items, point)
    return Estimate(softmax(-d, length_scale), decide(-d), -1.0)


# -- heading -------------------------------------------------------------------

def push_window(window: np.ndarray, count: int, sample: np.ndarray) -> tuple[np.ndarray, int]:
    """Append ``sample`` as the newest (last) row of a (N, d) window kept oldest first,
    dropping the oldest row when full; returns the new window and ``min(count + 1, N)``."""
    window = np.roll(np.asarray(window, dtype=float), -1, axis=0)
    window[-1] = sample
    return window, min(int(count) + 1, window.shape[0])


def heading_cosines(items: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """cos∠(end − start, x_k − end) for every item (K,).

    A displacement or an item direction shorter than 1e-12 m has no direction; its
    cosine is taken as 0 (a hand at rest scores every item 0: a tie).
    """
    d = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
    to_items = np.asarray(items, dtype=float) - np.asarray(end, dtype=float)
    nd = np.linalg.norm(d)
    nk = np.linalg.norm(to_items, axis=1)
    if nd < _MIN_LENGTH:
        return np.zeros(len(to_items))
    ok = nk >= _MIN_LENGTH
    cos = np.zeros(len(to_items))
    cos[ok] = (to_items[ok] @ d) / (nk[ok] * nd)
    return np.clip(cos, -1.0, 1.0)


def heading_estimate(items: np.ndarray, window: np.ndarray, count: int,
                     temperature: float = HEADING_TEMPERATURE,
                     min_speed: float = MIN_SPEED) -> Estimate:
    """Heading estimate from a (N, 4) window of ``[x, y, z, t]`` rows, oldest first.

    Undecided (uniform, −1, −1) until the window is full (``count == N``, i.e.
    N = frames + 1 valid samples). Then the displacement is newest − oldest row,
    the scores are :func:`heading_cosines`, the probabilities softmax(cos / τ),
    and the time to arrive is the distance from the newest point to the predicted
    item over the speed ‖displacement‖ / (t_newest − t_oldest).
    """
    window = np.asarray(window, dtype=float)
    k = len(items)
    if count < window.shape[0]:
        return Estimate(uniform(k), -1, -1.0)
    start, end = window[0, :3], window[-1, :3]
    cos = heading_cosines(items, start, end)
    predicted = decide(cos)
    tta = -1.0
    if predicted >= 0:
        dt = window[-1, 3] - window[0, 3]
        speed = float(np.linalg.norm(end - start) / dt) if dt > 0 else math.nan
        tta = time_to_arrive(float(np.linalg.norm(items[predicted] - end)), speed, min_speed)
    return Estimate(softmax(cos, temperature), predicted, tta)


# -- goal inference ------------------------------------------------------------

class PathState(NamedTuple):
    """The path travelled since the reach's first valid sample S.

    ``count`` valid samples so far; ``start`` S (3); ``last`` the newest sample
    (3) at ``last_time``; ``path_length`` C (m), the sum of the step lengths;
    ``speed`` the last step's length over its duration (m/s; NaN until two samples).
    """

    start: np.ndarray
    last: np.ndarray
    last_time: float
    path_length: float
    speed: float
    count: int


def initial_path_state() -> PathState:
    """No sample yet."""
    nan3 = np.full(3, np.nan)
    return PathState(nan3, nan3.copy(), math.nan, 0.0, math.nan, 0)


def extend_path(state: PathState, point: np.ndarray, time: float) -> PathState:
    """The path with the valid sample ``point`` (3) at ``time`` (s) appended."""
    point = np.array(point, dtype=float)
    if state.count == 0:
        return PathState(point.copy(), point, float(time), 0.0, math.nan, 1)
    step = float(np.linalg.norm(point - state.last))
    dt = float(time) - state.last_time
    speed = step / dt if dt > 0 else math.nan
    return PathState(np.array(state.start, dtype=float), point, float(time),
                     state.path_length + step, speed, state.count + 1)


def goal_costs(items: np.ndarray, start: np.ndarray, current: np.ndarray,
               path_length: float) -> np.ndarray:
    """C(ξ_S→Q) + V_g(Q) − V_g(S) for every item g (K,), V_g the straight distance."""
    return path_length + distances(items, current) - distances(items, start)


def goal_inference_estimate(items: np.ndarray, path: PathState,
                            beta: float = GOAL_INFERENCE_BETA,
                            min_speed: float = MIN_SPEED,
                            no_item_margin: float | None = None) -> Estimate:
    """P(g | ξ_S→Q) ∝ exp(−β cost_g) (uniform prior), argmin cost, and the time to
    arrive V_ĝ(Q) / speed. Undecided (uniform, −1, −1) before the first sample; at
    S itself every cost is 0 (a tie, −1).

    ``no_item_margin`` δ (m; None: no such hypothesis) adds "no item" as a goal that
    the hand always comes δ nearer to, V_∅(Q) − V_∅(S) ≡ −δ, so cost_∅ = C(ξ_S→Q) − δ:
    it is the most likely goal until some item's distance has shrunk by more than δ
    since S (a hand at rest, moving away from or past every item); its probability is
    the last of K + 1 and its decision :data:`NO_ITEM`."""
    num = len(items) + (no_item_margin is not None)
    if path.count == 0:
        return Estimate(uniform(num), -1, -1.0)
    # C(ξ_S→Q) is common to every goal: decided and normalised without it, so that adding
    # it cannot round a near-tie one way or the other (hypothesis found a 1e-8 m tie that
    # a path length of 4 m decided).
    costs = goal_costs(items, path.start, path.last, 0.0)
    if no_item_margin is not None:
        costs = np.append(costs, -float(no_item_margin))
    predicted = decide(-costs)
    if predicted == len(items):
        return Estimate(softmax(-costs, 1.0 / beta), NO_ITEM, -1.0)
    tta = -1.0
    if predicted >= 0:
        tta = time_to_arrive(float(np.linalg.norm(items[predicted] - path.last)),
                             path.speed, min_speed)
    return Estimate(softmax(-costs, 1.0 / beta), predicted, tta)


# -- the oracle (ground truth in the estimator contract) ---------------------------

def oracle_estimate(num_items: int, intended_item: float, true_time_to_arrive: float) -> Estimate:
    """The truth as an estimate: the intended item with probability 1 and the true time
    to arrive; undecided (uniform, −1, −1) if the truth is not a valid item index or
    the time is not finite (never NaN out)."""
    k = float(intended_item)
    if not (math.isfinite(k) and k.is_integer() and 0 <= k < num_items):
        return Estimate(uniform(num_items), -1, -1.0)
    p = np.zeros(num_items)
    p[int(k)] = 1.0
    t = float(true_time_to_arrive)
    return Estimate(p, int(k), max(t, 0.0) if math.isfinite(t) else -1.0)
