"""Closing the loop (issue 15): how well each intent estimator drives a prosthetic hand.

Every reach of a dataset runs through the prosthesis diagram with
``controller: !GraspController`` (TrajectoryReplay -> prefilter -> estimator ->
GraspController -> ProstheticHand), for each estimator, with the estimator's own
scenario settings and input signal from
:func:`~intentsim.diagrams.prosthesis.evaluation.method_scenario` (its
METHODS table), and for the **oracle** (``estimator: !Oracle {}``: the true item
and the true time to arrive; its controller always has ``timing: estimate``,
:func:`oracle_controller`, so that it stays the upper bound whatever timing the
others use). The trained methods (the HMM bank, the goal filter) are scored on
held-out folds exactly as in ``evaluate prosthesis`` (5-fold CV stratified by item,
each fold's model trained on the other folds). On a mixed data set (issue 25) the
success metrics are the clean reaches'; the other movements are scored for *false
closes* (:func:`false_close`: the hand closing during a movement toward no item, or
on the item a change of mind gave up), per movement and per minute. The paper's
particle filter needs a plane Γ: on a plane-free world (surround) it is reported as
not applicable.

Each run goes on :data:`POST_ARRIVAL_S` seconds past the reach's last sample (its
arrival; the replay then holds the last measurement), so that a late closure is
seen and timed.

**Per-reach metrics** (:func:`reach_scores`). *Contact* (= *arrival*) is the
dataset's ``t_arrive``, the time the true hand reaches the intended object (the
truth, not an estimate). Row k of the logs is the hand at frame time t_k.

- right grip at contact: the hand's grip pattern at the last frame at or before
  contact is the intended item's ``grasp``;
- aperture error at contact: the aperture at contact (linear between frames)
  minus the intended object's ``width`` (m; > 0 still open, < 0 closed past the
  object, i.e. closed early or on a thinner object);
- *closed*: the first time the aperture is within
  :data:`~intentsim.systems.prosthesis.grasp_controller_core.CLOSED_TOLERANCE`
  (5 mm) of the intended object's width -- ``aperture <= width + 5 mm``, the
  fingers on the object (linear between frames); a hand that never gets there
  in the run never closed;
- closing-time error: closed − arrived (s; < 0 early);
- success: right grip at contact and closed within ±:data:`SUCCESS_WINDOW_S`
  (0.15 s) of arrival.

Per estimator (:func:`aggregate`): success rate, grip accuracy, the median
closing-time error over the reaches that closed (and how many never did), the
median absolute aperture error. Rates are also given for the training subjects
(:data:`TRAINING_SUBJECTS`, 0–7) and the held-out ones (8–9) separately.

**Controller parameters and how they were chosen** (the defaults of
:class:`~intentsim.systems.prosthesis.grasp_controller_core.GraspControllerParams`).
Chosen with :func:`tune` (``intentsim evaluate grasp --tune``: the loop replayed
over the logged estimates, :func:`replay`, which the tests check against the
diagram) on the training subjects 0–7 of the paper world's default dataset (seed
0) only, in three steps, then reported on all subjects and on the held-out
subjects 8–9; one controller serves every estimator (no per-estimator values):

1. ``approach_distance``: the smallest gate on the grid that leaves the oracle's
   training success, run through that gate, as it is without one (a gate must not
   delay correctly timed closures); the oracle itself is reported ungated;
2. ``confidence`` and ``closing_margin``: the PF's best training success (the
   issue's target is the PF against the oracle) with ``timing: estimate``, ties to
   the smaller margin, then to the higher confidence (the more conservative);
   then, at that confidence, the **timing mode**: for ``kinematic`` and ``fused``
   the grid of ``tau_gain`` x ``contact_distance`` x ``tau_window`` x
   ``closing_margin`` (``closing_margin_kinematic``), for ``minimum_jerk`` the
   grid of ``fit_window`` x ``closing_margin`` (``closing_margin_fit``); a mode
   replaces ``estimate`` only if it is strictly better on the PF's training
   success (ties: the first on the grid, ``estimate`` first); then, at the chosen
   timing, ``confidence`` again (the same grid, ties to the higher); steps 1–2c
   run with an open hand (``preclose_clearance`` ``.inf``), then **the pre-close**:
   ``preclose_clearance`` x ``closing_margin`` (the chosen timing's margin grid) on
   the PF's training success, replacing the open hand only if strictly better (ties:
   the first on the grid);
3. ``close_distance`` (the estimators without a time to arrive use it; the
   kinematic timings as a backstop): the best mean training success of the HMM
   and the nearest-item baseline with ``timing: estimate``.

Chosen (``--tune`` on the paper world's default dataset, subjects 0–7 only; the
defaults are its fixed point): ``approach_distance`` 0.12 m (oracle training
success 1.0 ungated and at 0.12, 0.98 at 0.10), ``confidence`` 0.6 with ``timing:
estimate`` (PF training success 0.38 at its best margin), then ``timing:
minimum_jerk`` with ``fit_window`` 90 and ``closing_margin`` 0.15 s (PF training
success 0.92; 0.90 at 0.2, 0.87 at 0.1, 0.87 at the best margin with a 45-frame
window; the best ``kinematic`` and ``fused`` points 0.61, ``estimate`` 0.38), then
``confidence`` 0.5 at that timing (0.93; 0.4 ties and loses to the higher, 0.92 at
0.6, 0.66 at 0.7), then ``preclose_clearance`` 0.05 m at the same margin 0.15 s (PF
training success 0.930 → 0.969; 0.06 m 0.961, 0.02–0.04 m 0.906–0.914, 0.05 m at 0.1 s
0.961), ``close_distance`` 0.06 m (mean HMM and nearest training success 0.43 with
``timing: estimate``, pre-closed; 0.38 with the open hand). The positive margin absorbs
the tracker's 66 ms latency and the fit's lateness on a noisy tail. The ``tau_*`` and
``contact_distance`` defaults are those chosen when ``kinematic`` was the default
(on the prefiltered palm, before the controller read the tracker's).

**Measured** (``intentsim evaluate grasp`` on the default datasets, the defaults;
success on all subjects, held-out subjects 8–9 in brackets). Paper world: PF 0.956
(0.906), pf3d 0.963 (1.000), HMM 0.713 (0.688), goal filter 0.981 (1.000), heading
0.938 (0.969), nearest 0.887 (0.875), oracle 1.00 (1.00). **The issue's target (PF >=
90 % of the oracle) is met**: 0.956, median closing error −0.004 s. But one timing
serves every estimator, and on the paper world every estimator but the HMM picks the
right grip at contact (the PF misses it on one reach, the HMM on 19 %; 33 HMM reaches
never close), so success is mostly the fit's: **the PF does not beat the heading
baseline on the held-out subjects** (0.956 vs 0.938 overall, 0.906 vs 0.969 on 32
held-out reaches). Timed by
its own t_a (``timing: estimate, closing_margin: 0``, open hand) the PF gets 0.36: its
t_a runs short by 0.3–0.5 s in the reach's last second. With the hand kept open until it
closes (``preclose_clearance: .inf``, before the pre-close) the table read PF 0.93
(0.91), pf3d 0.92 (0.94), HMM 0.70 (0.69), goal filter 0.93 (0.94), heading 0.91 (0.94),
nearest 0.84 (0.81); before the minimum-jerk fit (``kinematic``, prefiltered palm) PF
0.74, pf3d 0.36, HMM 0.29, heading 0.73, nearest 0.41.
Surround world (not tuned on): pf3d 0.672 (0.639), HMM 0.178 (0.056), goal filter 0.717
(0.722), heading 0.656 (0.611), nearest 0.472 (0.444), oracle 0.989 (0.972); the PF
needs Γ (n/a); open-handed it read pf3d 0.66, goal filter 0.68, heading 0.63, nearest
0.44. Its reaches are faster and asymmetric (the speed peaks at 0.45 of the reach). Of
the goal filter's 41 misses on subjects 0–7, 23 are late, 17 on the 9 mm phone (confident
0.1–0.4 s into the reach, then the 0.5 s pattern switch and 0.73 s of closing from the
open hand: more than a fast reach has left), and 18 early (the 0.15 s margin chosen on the
paper world's slower reaches). The gate, the timing and the pre-close were not re-chosen
there (that would tune on the reported world).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from pathlib import Path

import numpy as np

from intentsim.diagrams.prosthesis import evaluation
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.metrics import format_cell
from intentsim.diagrams.shared import budget, compute
from intentsim.diagrams.shared.figures import pyplot, save_figure
from intentsim.systems.prosthesis import grasp_controller_core as controller_core
from intentsim.systems.prosthesis import prosthetic_hand_core as hand_core
from intentsim.systems.prosthesis.reach_dataset import ReachDataset
from intentsim.systems.prosthesis.scene import GRASPS, NO_ITEM

ORACLE = "oracle"
#: The estimators compared, in table order (the oracle last: the reference).
METHODS = ("pf", "pf3d", "hmm", "goal-filter", "heading", "nearest", ORACLE)
#: Seconds each run goes on past the reach's last sample.
POST_ARRIVAL_S = 0.5
#: A closure within this of arrival (s) is on time.
SUCCESS_WINDOW_S = 0.15
#: Subjects the controller's parameters were chosen on.
TRAINING_SUBJECTS = tuple(range(8))
#: The tuning grid of :func:`tune`.
TUNING_GRID = {"confidence": (0.4, 0.5, 0.6, 0.7, 0.8, 0.9),
               "closing_margin": (-0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2),
               "approach_distance": (0.06, 0.08, 0.10, 0.12, 0.15, 0.2, 0.25),
               "close_distance": (0.04, 0.06, 0.08, 0.10, 0.12, 0.15),
               "timing": controller_core.GraspControllerParams.TIMINGS,
               "tau_gain": (1.5, 2.0, 2.5),
               "contact_distance": (0.02, 0.04, 0.05, 0.06),
               "tau_window": (4, 6, 8),
               "closing_margin_kinematic": (-0.1, 0.0, 0.1),
               "fit_window": (45, 90),
               "closing_margin_fit": (0.0, 0.05, 0.1, 0.15, 0.2, 0.25),
               "preclose_clearance": (0.02, 0.03, 0.04, 0.05, 0.06)}
#: The margin axis of TUNING_GRID each timing mode is tuned on (the pre-close's too).
PRECLOSE_MARGINS = {"estimate": "closing_margin", "kinematic": "closing_margin_kinematic",
                    "fused": "closing_margin_kinematic", "minimum_jerk": "closing_margin_fit"}


def parse_methods(value) -> list[str]:
    """``--estimator`` values (repeated and/or comma lists) as method names, in table
    order; None or empty: all of :data:`METHODS`."""
    if not value:
        return list(METHODS)
    names = [n.strip() for v in value for n in str(v).split(",") if n.strip()]
    unknown = [n for n in names if n not in METHODS]
    if unknown or not names:
        raise ValueError(f"--estimator: unknown estimator(s) {unknown or value}; choose from "
                         f"{', '.join(METHODS)}")
    return [m for m in METHODS if m in names]


def controller_config(scenario: ps.ProsthesisScenario) -> ps.GraspController:
    """The scenario's controller if it is a GraspController, else the defaults."""
    if isinstance(scenario.controller, ps.GraspController):
        return scenario.controller
    return ps.GraspController()


def oracle_controller(config):
    """``config`` (a controller schema or its parameters) as the oracle runs it (the
    diagram builder does the same for ``estimator: !Oracle``):
    :meth:`~intentsim.systems.prosthesis.grasp_controller_core.GraspControllerParams.timed_by_estimate`."""
    return config.timed_by_estimate()


def method_scenario(name: str, scenario: ps.ProsthesisScenario) -> ps.ProsthesisScenario:
    """The closed-loop scenario of method ``name``: the estimator and signal of
    ``evaluate prosthesis`` (or the oracle) with the scenario's grasp controller."""
    controller = controller_config(scenario)
    if name == ORACLE:  # the upper bound: always timed by the TRUE time to arrive
        return dataclasses.replace(scenario, estimator=ps.Oracle(), prefilter=ps.NoPrefilter(),
                                   controller=oracle_controller(controller))
    return dataclasses.replace(evaluation.method_scenario(name, scenario),
                               controller=controller)


def not_applicable(name: str, scene) -> str | None:
    """Why ``name`` cannot run on ``scene`` (None: it can)."""
    if name == "pf" and not scene.has_plane:
        return "the paper's particle filter needs a plane Γ; this scene has none"
    return None


# -- per-reach metrics ------------------------------------------------------------

def first_crossing(times: np.ndarray, values: np.ndarray, level: float) -> float | None:
    """First time ``values`` (linear between samples) falls to ``level`` or below."""
    below = np.flatnonzero(values <= level)
    if below.size == 0:
        return None
    k = int(below[0])
    if k == 0:
        return float(times[0])
    v0, v1 = values[k - 1], values[k]
    return float(times[k - 1] + (times[k] - times[k - 1]) * (v0 - level) / (v0 - v1))


def reach_scores(times, grip, aperture, t_arrive: float, label: int, scene,
                 window: float = SUCCESS_WINDOW_S) -> dict:
    """The metrics of one reach (see the module docstring)."""
    times = np.asarray(times, dtype=float)
    grip = np.asarray(grip)
    aperture = np.asarray(aperture, dtype=float)
    width = float(scene.item_widths[label])
    at = max(int(np.searchsorted(times, t_arrive + 1e-9, side="right")) - 1, 0)
    right_grip = int(grip[at]) == int(scene.item_grasp_indices[label])
    aperture_error = float(np.interp(t_arrive, times, aperture)) - width
    closed = first_crossing(times, aperture, width + controller_core.CLOSED_TOLERANCE)
    error = None if closed is None else closed - float(t_arrive)
    on_time = error is not None and abs(error) <= window + 1e-9
    return {"right_grip": bool(right_grip), "aperture_error_m": aperture_error,
            "closing_time_error_s": error, "success": bool(right_grip and on_time)}


def aggregate(scores: list[dict]) -> dict:
    """Rates and medians over reaches' :func:`reach_scores`."""
    n = len(scores)
    if n == 0:
        return {"n_reaches": 0, "success_rate": None, "grip_accuracy": None,
                "closing_time_error_s": None, "aperture_error_m": None, "never_closed": 0}
    errors = [s["closing_time_error_s"] for s in scores if s["closing_time_error_s"] is not None]
    return {"n_reaches": n,
            "success_rate": float(np.mean([s["success"] for s in scores])),
            "grip_accuracy": float(np.mean([s["right_grip"] for s in scores])),
            "closing_time_error_s": float(np.median(errors)) if errors else None,
            "aperture_error_m": float(np.median([abs(s["aperture_error_m"]) for s in scores])),
            "never_closed": n - len(errors)}


def false_close(closing_item: np.ndarray, intent: np.ndarray) -> bool:
    """Whether the hand began to close on an item the user did not want: at any frame of
    a movement toward no item, or on the item a change of mind gave up (the first
    target; the truth ``frame_item`` per frame, −2 for no item)."""
    closing = np.asarray(closing_item, dtype=float).ravel()
    if intent[-1] < 0:
        return bool(np.any(closing >= 0))
    given_up = set(np.unique(intent[intent != intent[-1]]).tolist()) - {NO_ITEM}
    return bool(any(np.any(closing == item) for item in given_up))


def false_closes(runs: list[dict], dataset: ReachDataset, subjects=None) -> dict:
    """False closes (:func:`false_close`) over the movements of a mixed data set that are
    not clean reaches: how many, their share of those movements, and per minute of
    them."""
    clean = set(dataset.clean_reaches().tolist())
    intent = dataset.frame_intent()
    hits, minutes, n = 0, 0.0, 0
    for run in runs:
        r = run["reach"]
        if r in clean or (subjects is not None and int(dataset.subject[r]) not in subjects):
            continue
        rows = dataset.rows(r)
        n += 1
        hits += false_close(run["closing_item"], intent[rows])
        minutes += float(np.ptp(dataset.t[rows])) / 60.0
    return {"movements": n, "false_closes": hits, "per_movement": hits / n if n else None,
            "per_minute": hits / minutes if minutes > 0 else None}


def score_runs(runs: list[dict], dataset: ReachDataset, *, subjects=None, grips=None) -> dict:
    """:func:`aggregate` of the runs of reaches of ``subjects`` (None: all; the clean
    reaches of a mixed data set); ``grips`` replaces each run's (grip, aperture) logs, by
    reach (a :func:`replay`)."""
    scores = []
    clean = set(dataset.clean_reaches().tolist())
    for run in runs:
        r = run["reach"]
        if r not in clean or (subjects is not None and int(dataset.subject[r]) not in subjects):
            continue
        grip, aperture = grips[r] if grips is not None else (run["grip"], run["aperture"])
        scores.append(reach_scores(run["times"], grip, aperture, float(dataset.t_arrive[r]),
                                   int(dataset.label[r]), dataset.scene))
    return aggregate(scores)


# -- the loop replayed over logged estimates (tuning) ------------------------------

def replay(run: dict, plan: controller_core.GraspPlan,
           params: controller_core.GraspControllerParams, hand_params: hand_core.HandParams,
           period: float) -> tuple[np.ndarray, np.ndarray]:
    """The controller and hand cores over a run's logged estimate, frame by frame as the
    diagram runs them (controller after the estimator, reading the tracker's palm, NaN
    where the frame was not valid; the hand integrating the command it held since the
    last frame): the (grip, aperture) rows the diagram would log with ``params``."""
    grips, apertures, _ = replay_with_closing(run, plan, params, hand_params, period)
    return grips, apertures


def replay_with_closing(run: dict, plan: controller_core.GraspPlan,
                        params: controller_core.GraspControllerParams,
                        hand_params: hand_core.HandParams,
                        period: float) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`replay`, and the item the controller closed on at the end (−1: it never
    closed)."""
    state, hand = controller_core.ControllerState(), hand_core.open_hand(hand_params)
    held = (-1.0, hand_params.max_aperture)
    palms = np.where(np.asarray(run["valid"], dtype=float).reshape(-1, 1) >= 0.5,
                     run["measured"], np.nan)
    grips, apertures = [], []
    for k in range(len(run["times"])):
        state = controller_core.controller_step(
            state, run["probabilities"][k], run["predicted"][k], float(run["tta"][k]),
            palms[k], plan, params)
        hand = hand_core.step(hand, held[0], held[1], period, hand_params)
        held = controller_core.commands(state, plan, params)
        grips.append(hand.grip)
        apertures.append(hand.aperture)
    return np.array(grips, dtype=int), np.array(apertures), int(state.closing_item)


def tune(runs: dict[str, list[dict]], dataset: ReachDataset, scenario: ps.ProsthesisScenario,
         grid: dict = TUNING_GRID, subjects=TRAINING_SUBJECTS) -> dict:
    """Choose the controller's parameters on ``subjects`` (see the module docstring),
    replaying the loop over the logged estimates (:func:`replay`). Returns the chosen
    values and every grid point's training success rates."""
    config = controller_config(scenario)
    hand_params = config.hand
    period = scenario.tracker.period
    plan = controller_core.GraspPlan.of(dataset.scene, hand_params, period=period)
    chosen = {f.name: getattr(config, f.name)
              for f in dataclasses.fields(controller_core.GraspControllerParams)}
    timed = "pf" if "pf" in runs else "pf3d"
    if timed in runs:  # steps 1-2c choose for an open hand; 2d the pre-close
        chosen["preclose_clearance"] = float("inf")

    def success(name, **changes):
        params = controller_core.GraspControllerParams(**{**chosen, **changes})
        if name == ORACLE:
            params = oracle_controller(params)
            if "approach_distance" in changes:  # the gate under test (it runs ungated)
                params = dataclasses.replace(params,
                                             approach_distance=changes["approach_distance"])
        mine = [run for run in runs[name] if int(dataset.subject[run["reach"]]) in subjects]
        grips = {run["reach"]: replay(run, plan, params, hand_params, period)
                 for run in mine}
        return score_runs(mine, dataset, grips=grips)["success_rate"]

    record = {}
    if ORACLE in runs:  # 1. the tightest approach gate that costs the oracle nothing
        ungated = success(ORACLE, approach_distance=float("inf"), closing_margin=0.0)
        gates = {d: success(ORACLE, approach_distance=d, closing_margin=0.0)
                 for d in grid["approach_distance"]}
        chosen["approach_distance"] = min(
            (d for d, v in gates.items() if v >= ungated), default=float("inf"))
        record["oracle_ungated"] = ungated
        record["grid_gate_oracle"] = [{"approach_distance": d, "success_rate": v}
                                      for d, v in gates.items()]
    if timed in runs:  # 2. confidence and margin for the PF
        first = {(c, m): success(timed, confidence=c, closing_margin=m, timing="estimate")
                 for c, m in itertools.product(grid["confidence"], grid["closing_margin"])}
        chosen["confidence"], chosen["closing_margin"] = max(
            first, key=lambda key: (first[key], -abs(key[1]), key[0]))
        record["grid_timed"] = [{"confidence": c, "closing_margin": m, "success_rate": v}
                                for (c, m), v in first.items()]
        best = {"timing": "estimate", "success_rate": first[(chosen["confidence"],
                                                             chosen["closing_margin"])]}
        tau_axes = {"tau_gain": grid["tau_gain"],
                    "contact_distance": grid["contact_distance"],
                    "tau_window": grid["tau_window"],
                    "closing_margin": grid["closing_margin_kinematic"]}
        fit_axes = {"fit_window": grid["fit_window"], "closing_margin": grid["closing_margin_fit"]}
        record["grid_kinematic"] = []
        for timing in grid["timing"]:  # 2b. the timing mode, at that confidence
            if timing == "estimate":
                continue
            axes = fit_axes if timing == "minimum_jerk" else tau_axes
            for values in itertools.product(*axes.values()):
                point = {"timing": timing, **dict(zip(axes, values, strict=True))}
                point["success_rate"] = success(timed, **point)
                record["grid_kinematic"].append(point)
                if point["success_rate"] > best["success_rate"]:  # ties: the simpler
                    best = point
        chosen.update({k: v for k, v in best.items() if k != "success_rate"})
        if best["timing"] != "estimate":  # 2c. the confidence again, at that timing
            again = {c: success(timed, confidence=c) for c in grid["confidence"]}
            chosen["confidence"] = max(again, key=lambda c: (again[c], c))
            record["grid_confidence"] = [{"confidence": c, "success_rate": v}
                                         for c, v in again.items()]
        # 2d. the pre-close: clearance x margin at that timing and confidence; it
        # replaces the open hand only if strictly better (ties: the first on the grid)
        margins = grid[PRECLOSE_MARGINS[chosen["timing"]]]
        best = {"preclose_clearance": float("inf"), "closing_margin": chosen["closing_margin"]}
        best["success_rate"] = success(timed)
        record["grid_preclose"] = []
        for clearance, margin in itertools.product(grid["preclose_clearance"], margins):
            point = {"preclose_clearance": clearance, "closing_margin": margin,
                     "success_rate": success(timed, preclose_clearance=clearance,
                                             closing_margin=margin)}
            record["grid_preclose"].append(point)
            if point["success_rate"] > best["success_rate"]:
                best = point
        chosen.update({k: v for k, v in best.items() if k != "success_rate"})
    untimed = [m for m in ("hmm", "nearest") if m in runs]
    if untimed:  # 3. the fallback distance for the estimators without a time to arrive
        second = {d: float(np.mean([success(m, close_distance=d, timing="estimate")
                                    for m in untimed]))
                  for d in grid["close_distance"]}
        chosen["close_distance"] = max(second, key=lambda d: second[d])
        record["grid_untimed"] = [{"close_distance": d, "mean_success_rate": v}
                                  for d, v in second.items()]
    return {"chosen": chosen, "timed_method": timed, "untimed_methods": untimed,
            "subjects": list(subjects), **record}


def format_timing_choice(tuning: dict) -> list[str]:
    """One line per timing mode: the timed method's best training success with it."""
    timed = [p for p in tuning.get("grid_timed", []) if p["success_rate"] is not None]
    if not timed:
        return []
    best = {"estimate": max(p["success_rate"] for p in timed)}
    for point in tuning.get("grid_kinematic", []):
        if point["success_rate"] is not None:
            best[point["timing"]] = max(best.get(point["timing"], 0.0),
                                        point["success_rate"])
    return [f"  timing {mode}: best {tuning['timed_method']} training success {value:.3f}"
            for mode, value in best.items()]


# -- the evaluation ----------------------------------------------------------------

def evaluate(dataset: ReachDataset, scenario: ps.ProsthesisScenario, methods=METHODS, *,
             world: str = "custom", folds: int = 5, seed: int = 0,
             engine: compute.Engine | None = None,
             limits: bool = True) -> tuple[dict, dict[str, list[dict]]]:
    """Run and score ``methods`` on every reach of ``dataset`` (see the module
    docstring) on ``engine`` (default: this process); ``limits``: refuse methods
    estimated above :mod:`~intentsim.diagrams.shared.budget`'s limits. Returns the result
    (the JSON of ``evaluate grasp``) and the runs."""
    methods = parse_methods(list(methods))
    skipped = {m: why for m in methods if (why := not_applicable(m, dataset.scene))}
    scenarios = {m: method_scenario(m, scenario) for m in methods if m not in skipped}
    for name, method in scenarios.items() if limits else ():
        budget.check_estimator(f"{name} on {dataset.t.size} frames", method.estimator,
                               dataset.t.size)
    start = time.perf_counter()
    runs = {}
    # The trained methods' folds are checked before any method runs, not after the others'
    # minutes (a request checks them when made).
    # (limits=False: every method's budget was checked just above, --no-limits honoured.)
    requests = {name: evaluation.EvaluationRequest(name, dataset, scenarios[name], folds=folds,
                                                   seed=seed, baselines=(), limits=False)
                for name in scenarios if name in evaluation.TRAINERS}
    with compute.engine(cluster=engine) as engine:
        for name, method in scenarios.items():
            if name in requests:
                runs[name], _ = evaluation.trained_runs(requests[name], method, engine,
                                                        post_time=POST_ARRIVAL_S)
            else:
                runs[name] = evaluation.run_reaches(method, dataset, range(dataset.num_reaches),
                                                    engine, desc=name, post_time=POST_ARRIVAL_S)
        engine_name = engine.describe()
    held_out = sorted(set(int(s) for s in dataset.subject) - set(TRAINING_SUBJECTS))
    tables = {name: score_runs(runs[name], dataset) for name in runs}
    splits = {"training": {name: score_runs(runs[name], dataset, subjects=TRAINING_SUBJECTS)
                           for name in runs},
              "held_out": {name: score_runs(runs[name], dataset, subjects=held_out)
                           for name in runs}}

    def per_method(key, table=tables):
        return {name: (table[name][key] if name in table else None) for name in methods}

    config = controller_config(scenario)
    trained_cv = {name: {"cv": evaluation.CV_DEFAULT, "folds": folds} for name in requests}
    oracle = tables.get(ORACLE, {}).get("success_rate")
    pf = tables.get("pf", {}).get("success_rate")
    result = {
        "world": world, "n_reaches": dataset.num_reaches, "estimators": methods,
        "success_rate": per_method("success_rate"),
        "grip_accuracy": per_method("grip_accuracy"),
        "closing_time_error_s": per_method("closing_time_error_s"),
        "aperture_error_m": per_method("aperture_error_m"),
        "never_closed": per_method("never_closed"),
        "pf_over_oracle": (pf / oracle) if pf is not None and oracle else None,
        "training_subjects": list(TRAINING_SUBJECTS), "held_out_subjects": held_out,
        "success_rate_training": per_method("success_rate", splits["training"]),
        "success_rate_held_out": per_method("success_rate", splits["held_out"]),
        "not_applicable": skipped,
        "controller": {f.name: getattr(config, f.name)
                       for f in dataclasses.fields(controller_core.GraspControllerParams)},
        "hand": dataclasses.asdict(config.hand),
        "post_arrival_s": POST_ARRIVAL_S, "success_window_s": SUCCESS_WINDOW_S,
        "closed_tolerance_m": controller_core.CLOSED_TOLERANCE,
        "hmm_cv": trained_cv.get("hmm"),  # the key before the goal filter trained here too
        "trained_cv": trained_cv,
        "false_closes": ({name: false_closes(runs[name], dataset) for name in runs}
                         if dataset.frame_item is not None else None),
        "engine": engine_name, "wall_time_s": time.perf_counter() - start,
    }
    return result, runs


def format_table(result: dict) -> str:
    """One row per estimator (the oracle included)."""
    lines = [f"{result['world']} world, {result['n_reaches']} reaches; success = right grip "
             f"and closed within ±{result['success_window_s']} s of arrival "
             f"({result['wall_time_s']:.1f} s)",
             f"{'estimator':<10}{'success':>9}{'held-out':>10}{'grip ok':>9}"
             f"{'close err s':>13}{'|ap err| mm':>13}{'never closed':>14}"]
    for name in result["estimators"]:
        if name in result["not_applicable"]:
            lines.append(f"{name:<10}  n/a: {result['not_applicable'][name]}")
            continue
        ap = result["aperture_error_m"][name]
        lines.append(
            f"{name:<10}{format_cell(result['success_rate'][name], '9.3f')}"
            f"{format_cell(result['success_rate_held_out'][name], '10.3f')}"
            f"{format_cell(result['grip_accuracy'][name], '9.3f')}"
            f"{format_cell(result['closing_time_error_s'][name], '+13.3f')}"
            f"{format_cell(None if ap is None else 1000 * ap, '13.1f')}"
            f"{result['never_closed'][name]:>14d}")
    if result.get("false_closes"):
        lines.append("movements that are not one clean reach: false closes (the hand closing "
                     "during a movement toward no item, or on the item a change of mind gave up)")
        for name, f in result["false_closes"].items():
            lines.append(f"{name:<10}{f['false_closes']:>5d} of {f['movements']} "
                         f"({format_cell(f['per_movement'], '5.3f')}), "
                         f"{format_cell(f['per_minute'], '5.2f')} per minute")
    if result["pf_over_oracle"] is not None:
        lines.append(f"PF success / oracle success: {result['pf_over_oracle']:.3f} "
                     "(target >= 0.9)")
    return "\n".join(lines)


def write_figure(directory: Path, runs: dict[str, list[dict]], dataset: ReachDataset,
                 sample: int = 0) -> list[Path]:
    """Aperture and grip over reach ``sample``, one line per estimator."""
    plt = pyplot()
    directory.mkdir(parents=True, exist_ok=True)
    label = int(dataset.label[sample])
    scene = dataset.scene
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True,
                             gridspec_kw={"height_ratios": [3, 1.5]})
    for i, (name, method_runs) in enumerate(runs.items()):
        run = next((r for r in method_runs if r["reach"] == sample), None)
        if run is None:
            continue
        axes[0].plot(run["times"], 1000 * run["aperture"], label=name)
        grip = np.where(run["grip"] >= 0, run["grip"], np.nan)
        offset = 0.06 * (i - (len(runs) - 1) / 2)  # side by side where estimators agree
        axes[1].step(run["times"], grip + offset, where="post", label=name)
    t_arrive = float(dataset.t_arrive[sample])
    width = float(scene.item_widths[label])
    for ax in axes:
        ax.axvline(t_arrive, color="k", ls="--", lw=1)
        ax.axvspan(t_arrive - SUCCESS_WINDOW_S, t_arrive + SUCCESS_WINDOW_S, color="0.92")
    axes[0].axhline(1000 * width, color="k", lw=1, ls=":",
                    label=f"object width ({1000 * width:.0f} mm)")
    axes[0].axhline(1000 * (width + controller_core.CLOSED_TOLERANCE), color="0.5", lw=0.8,
                    ls=":", label="closed")
    axes[0].set_ylabel("aperture (mm)")
    axes[0].set_title(f"reach {sample}: {scene.item_names[label]} "
                      f"({scene.item_grasps[label]} grip); dashed: arrival ±"
                      f"{SUCCESS_WINDOW_S} s")
    axes[0].legend(fontsize=8, ncol=2)
    axes[1].axhline(int(scene.item_grasp_indices[label]), color="k", ls="--", lw=1)
    axes[1].set_yticks(range(len(GRASPS)), GRASPS, fontsize=8)
    axes[1].set_ylim(-0.5, len(GRASPS) - 0.5)
    axes[1].set_ylabel("grip")
    axes[1].set_xlabel("time (s)")
    return [save_figure(fig, directory / f"grasp_reach{sample}.png")]
