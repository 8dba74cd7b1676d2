"""Closing the loop of adaptation (issue 27, item 4): ``evaluate grasp --adapt``.

The prequential protocol of ``evaluate adaptation``
(:mod:`~intentsim.diagrams.prosthesis.adaptation`: held-out subjects of ``--test``, each
session replayed in its recorded order and seeded permutations, every reach scored by the
model after the reaches before it, then learnt from; the models ``adapted``, ``frozen``
and ``user_only``; checkpoints 0, 5, 10, 20, 40; label noise; τ chosen on ``--dataset``
only), but each reach is scored by the **grasp** of the prosthetic hand the model drives,
as ``evaluate grasp`` scores it (:func:`grasp_score`, from
:func:`~intentsim.diagrams.prosthesis.grasp_evaluation.reach_scores`): success (right grip
at contact and closed within ±0.15 s of arrival), right grip, and whether the hand closed
early, late, on another item or never.

**The loop.** The palm is recorded, so the estimator's outputs do not depend on the hand:
per reach, the tracker's frames as the diagram's TrajectoryReplay gives them
(:func:`tracker_frames`, the run going on
:data:`~intentsim.diagrams.prosthesis.grasp_evaluation.POST_ARRIVAL_S` past the last
sample), the estimator core under the model at each frame
(``estimates_with`` of the adapters: probabilities, predicted item, time to arrive), then
the controller and hand cores over them
(:func:`~intentsim.diagrams.prosthesis.grasp_evaluation.replay_with_closing`). That is the
diagram of ``evaluate grasp`` (TrajectoryReplay -> estimator -> GraspController ->
ProstheticHand); the tests check it bit for bit against the diagram for the frozen models.
The estimators are those of ``evaluate grasp``'s rows: the goal filter (with a t_a, which
the default ``timing: minimum_jerk`` does not read: the fit of the palm times every
estimator) and the HMM bank (no t_a), the HMM deciding from frame ``warmup`` on
(``undecided_steps`` = warm-up, as ``evaluate adaptation`` runs it).
The controller is ``evaluate grasp``'s: the scenario's ``controller: !GraspController``
(``--config``) or its defaults, chosen on the paper world's training subjects 0-7 and not
re-tuned here (``--test`` never enters a choice). The prior strength τ (unless given) and
the cap are ``evaluate adaptation``'s: τ chosen leave-one-subject-out on ``--dataset``'s
subjects by the 100 % accuracy of the predictions
(:func:`~intentsim.diagrams.prosthesis.adaptation.choose_prior_strength`), not by grasp
success (an assumption: the grasp follows the predictions; a choice by grasp success is
not implemented).

**What the hand learns from** (:meth:`GraspScorer.learnt`; issue 27: "after every grasp it
knows which object it closed on, and whether the user kept it"). When the hand closed on
the intended item (on time or not) the user keeps it: the item is the label. When it
closed on another item the user rejects it and takes the intended one (a correction): the
label is the intended item too. When the hand never closed it learns nothing from the
reach (no grasp, no label): the state is unchanged, and the reach is still scored (as a
failure). ``--label-noise P`` flips the learnt labels as in ``evaluate adaptation`` (a
wrong label is a mistaken correction). The user-only model at position n is fitted on the
reaches before n the adapted hand learnt from, with the same labels: the same data
without the prior.

**Measured** (the goal filter, held-out subjects 8-9 with 60 reaches each, 5 orders, τ
chosen on ``--dataset``, the controller's defaults with the pre-close; success after 0 / 5
/ 10 / 20 / 40 reaches, adapted = frozen at every checkpoint): surround (``--dataset
SA.npz --test SLB.npz``, warm-up 5, τ 1) 0.60 / 0.80 / 0.60 / 0.70 / 1.00, user-only – /
0.60 / 0.60 / 0.60 / 1.00; paper world (``DA.npz``, ``DLB.npz``, warm-up 25, τ 10) 1.00 /
1.00 / 1.00 / 0.90 / 1.00, user-only – / 0.90 / 0.90 / 0.90 / 1.00. Over every position
the adapted and frozen hands' success is the same within one reach's score (surround
0.69-0.78 per window, adapted 0.005 below frozen on the windows 20-39 and 40-59; paper
world 0.96-0.99, equal). Why adaptation cannot pay here: the frozen hand already has the
right grip at contact on every checkpoint reach and never closes on a wrong item; its
failures are timing (early / late), which the minimum-jerk fit of the palm sets, not the
model. The paper's layout-bound O(4) bank (``--estimator hmm --model prosthesis_hmm.npz``,
paper world, warm-up 25, τ 30) does gain in the loop: success after 0 / 5 / 10 / 20 / 40
adapted 0.80 / 0.90 / 0.70 / 0.90 / 0.90, frozen 0.80 / 0.70 / 0.50 / 0.80 / 0.70,
user-only – / 0.00 / 1.00 / 0.90 / 1.00; +0.06, +0.10, +0.11, +0.23, +0.24 over frozen on
the windows 0-4, 5-9, 10-19, 20-39, 40-59 (its frozen grip is wrong at contact on up to
half the reaches; adapting fixes the grip). Each checkpoint cell averages 10 reaches (2
subjects x 5 orders). Before the pre-close (the hand open until it closed) the goal filter's
windows read surround 0.68-0.74 and paper world 0.88-0.95, adapted = frozen, and the O(4)
bank gained +0.04 to +0.22; the runs with 20 % wrong labels (adapted at frozen, the
user-only model falling to 0.30 after 10 reaches on surround and 0.50 on the paper world)
and the O(5) HMM's (adapted within ±0.010 of frozen) are from then and were not rerun.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from intentsim.diagrams.prosthesis import adaptation as ad
from intentsim.diagrams.prosthesis import grasp_evaluation as grasp
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import ESTIMATOR_OFFSET
from intentsim.diagrams.prosthesis.evaluation import not_held_out_warning
from intentsim.diagrams.prosthesis.metrics import format_cell
from intentsim.diagrams.shared.figures import pyplot, save_figure
from intentsim.systems.prosthesis import grasp_controller_core as controller_core
from intentsim.systems.prosthesis.reach_dataset import ReachDataset
from intentsim.systems.prosthesis.trajectory_replay import first_valid_position, replay_step

#: The per-reach grasp scores (JSON keys of ``scores_after``): rates but the last two, the
#: mean closing-time error over the reaches whose hand closed on the intended item's width
#: (s) and the mean |aperture error| at contact (m).
GRASP_SCORES = ("success", "right_grip", "early", "late", "wrong_item", "never_closed",
                "closing_time_error_s", "aperture_error_m")


@dataclasses.dataclass(frozen=True)
class TrackerFrames:
    """The tracker's output at every frame of a reach's closed-loop run: the frame times
    the diagram logs (F,), the times the estimator steps at (F,), the measured palm (F, 3;
    the last valid one held) and whether the frame brought a new valid sample (F,)."""

    times: np.ndarray
    estimator_times: np.ndarray
    measured: np.ndarray
    valid: np.ndarray


def tracker_frames(dataset: ReachDataset, r: int, period: float,
                   post_time: float = grasp.POST_ARRIVAL_S) -> TrackerFrames:
    """What :class:`~intentsim.systems.prosthesis.trajectory_replay.TrajectoryReplay` outputs
    at the frames :func:`~intentsim.diagrams.prosthesis.diagram.simulate_prosthesis` logs
    for ``run_reach(..., post_time)``: at each tick the newest sample at or before it (1 ns
    tolerance), valid iff it is new and finite, else the last valid position held."""
    t, z = dataset.reach(r)
    frames = int(np.floor((float(t[-1]) + post_time) / period + 1e-9)) + 1
    ticks = np.arange(frames) * period
    held = first_valid_position(z)
    measured, valid, last = np.empty((frames, 3)), np.zeros(frames), -1
    for k, tick in enumerate(ticks):
        i, fresh = replay_step(t, z, float(tick), last)
        if fresh:
            held, valid[k] = z[i], 1.0
        last = max(i, last)
        measured[k] = held
    # The loggers stamp frame k at tick k + 1 minus one period (FRAME_LOG_DELAY).
    return TrackerFrames((np.arange(frames) + 1) * period - period,
                         ticks + ESTIMATOR_OFFSET, measured, valid)


def grasp_score(run: dict, dataset: ReachDataset, r: int) -> dict:
    """One reach's :data:`GRASP_SCORES` from a closed-loop run (``times``, ``grip``,
    ``aperture``, ``closing_item``): ``success``, ``right_grip``, the closing-time and
    aperture errors of :func:`~intentsim.diagrams.prosthesis.grasp_evaluation.reach_scores`;
    ``early`` / ``late``: the hand closed on the intended item before / after the success
    window (late also if it closed on it too late to be closed by the run's end);
    ``wrong_item``: it closed on another item; ``never_closed``: on none."""
    label = int(dataset.label[r])
    base = grasp.reach_scores(run["times"], run["grip"], run["aperture"],
                              float(dataset.t_arrive[r]), label, dataset.scene)
    error, closing = base["closing_time_error_s"], int(run["closing_item"])
    window = grasp.SUCCESS_WINDOW_S + 1e-9  # as reach_scores' on-time test
    mine = closing == label
    return {"success": float(base["success"]), "right_grip": float(base["right_grip"]),
            "early": float(mine and error is not None and error < -window),
            "late": float(mine and (error is None or error > window)),
            "wrong_item": float(closing >= 0 and not mine),
            "never_closed": float(closing < 0),
            "closing_time_error_s": error if mine else None,
            "aperture_error_m": abs(base["aperture_error_m"])}


class GraspScorer:
    """The :class:`~intentsim.diagrams.prosthesis.adaptation.Scorer` of the closed loop
    (module docstring): a reach scored by the grasp of the hand its model drives, learnt
    from only if the hand closed."""

    names = GRASP_SCORES
    curve = "success"
    table_key = "scores_after"

    def __init__(self, dataset: ReachDataset, controller: ps.GraspController, period: float):
        self.dataset, self.controller, self.period = dataset, controller, float(period)
        self.plan = controller_core.GraspPlan.of(dataset.scene, controller.hand,
                                                 period=self.period)
        self._frames, self._frozen = {}, {}

    def frames(self, reach: int) -> TrackerFrames:
        if reach not in self._frames:
            self._frames[reach] = tracker_frames(self.dataset, reach, self.period)
        return self._frames[reach]

    def run(self, adapter, model, reach: int) -> dict:
        """The closed-loop run of reach ``reach`` with the estimator ``model`` (the keys of
        :func:`~intentsim.diagrams.prosthesis.evaluation.run_reach`'s logs the grasp needs;
        ``closing_item`` the item closed on at the end, −1 none)."""
        frames = self.frames(reach)
        probabilities, predicted, tta = adapter.estimates_with(model, reach, frames)
        run = {"reach": reach, "times": frames.times, "probabilities": probabilities,
               "predicted": predicted, "tta": tta, "measured": frames.measured,
               "valid": frames.valid}
        run["grip"], run["aperture"], run["closing_item"] = grasp.replay_with_closing(
            run, self.plan, self.controller, self.controller.hand, self.period)
        return run

    # ``true`` is the reach's label (the grasp is scored against the dataset's own).
    def adapted(self, adapter, state, reach, true):
        return grasp_score(self.run(adapter, adapter.model(state), reach), self.dataset, reach)

    def frozen(self, adapter, reach, true):
        if reach not in self._frozen:
            self._frozen[reach] = grasp_score(self.run(adapter, adapter.population, reach),
                                              self.dataset, reach)
        return self._frozen[reach]

    def user_only(self, adapter, model, reach, true):
        return grasp_score(self.run(adapter, model, reach), self.dataset, reach)

    def learnt(self, scores: dict, label: int) -> int | None:
        """The label learnt: ``label`` (the intended item, or its noisy stand-in) if the hand
        closed on any item, else None (module docstring)."""
        return None if scores["never_closed"] else int(label)


def success_after(table: dict) -> dict:
    """{model: {checkpoint: success rate}} of a ``scores_after`` table."""
    return {m: {n: row[m]["success"] for n, row in table.items()} for m in ad.MODELS}


def evaluate_grasp_adaptation(estimator: str, dataset: ReachDataset, test: ReachDataset,
                              scenario: ps.ProsthesisScenario | None = None, *,
                              model: str | None = None, label_noise: float = 0.0,
                              prior_strength: float | None = None, cap: float | None = None,
                              orders: int = ad.DEFAULT_ORDERS, warmup: int = 5,
                              seed: int = 0) -> dict:
    """The table of ``evaluate grasp --adapt`` (module docstring): ``success_after``
    {model: {checkpoint: success rate}}, ``scores_after`` {checkpoint: {model: {score:
    value}}} (:data:`GRASP_SCORES`), per subject the same, the settings."""
    start = time.perf_counter()
    scenario = ps.ProsthesisScenario() if scenario is None else scenario
    population = ad.population_adapter(estimator, dataset, test, model=model,
                                       label_noise=label_noise, prior_strength=prior_strength,
                                       cap=cap, orders=orders, warmup=warmup, seed=seed)
    controller = grasp.controller_config(scenario)
    scorer = GraspScorer(test, controller, scenario.tracker.period)
    subjects = [ad.run_subject(population.adapter, test, int(s), orders=orders,
                               label_noise=label_noise, seed=seed, warmup=warmup,
                               scorer=scorer) for s in np.unique(test.subject)]
    for s in subjects:
        s["success_after"] = success_after(s["scores_after"])
    table = ad.average_subjects(subjects, key="scores_after", names=GRASP_SCORES)
    return {"success_after": success_after(table), "scores_after": table,
            "window_success": ad.window_means(subjects, curve="success"),
            **ad.run_settings(estimator, dataset, test, subjects, population,
                              label_noise=label_noise, orders=orders, warmup=warmup,
                              seed=seed),
            "controller": {f.name: getattr(controller, f.name)
                           for f in dataclasses.fields(controller_core.GraspControllerParams)},
            "hand": dataclasses.asdict(controller.hand),
            "post_arrival_s": grasp.POST_ARRIVAL_S,
            "success_window_s": grasp.SUCCESS_WINDOW_S,
            "learns_from": "every reach the hand closed on (the intended item: kept, or "
                           "corrected by the user); none from a reach it never closed on",
            "wall_time_s": time.perf_counter() - start}


def format_table(result: dict) -> str:
    """The printout: per checkpoint, each model's grasp scores, averaged over subjects."""
    lines = [not_held_out_warning(result["reaches_in_training"], result["n_test_reaches"])
             ] if result.get("trained_on_test") else []
    columns = {"success": "success", "right_grip": "grip ok", "early": "early",
               "late": "late", "wrong_item": "wrong", "never_closed": "never",
               "closing_time_error_s": "close err s"}
    lines += [f"{result['estimator']} driving the hand: {result['n_test_reaches']} test "
              f"reaches, {len(result['subjects'])} subjects, {result['orders']} orders each, "
              f"warm-up {result['warmup']}, label noise {result['label_noise']:.2f}, prior "
              f"strength {result['prior_strength']:g}, cap {result['cap']:g} "
              f"({result['wall_time_s']:.1f} s)",
              f"{'reaches seen':<14}{'model':<11}" + "".join(f"{c:>12}"
                                                          for c in columns.values())]
    for n, models in result["scores_after"].items():
        for m in ad.MODELS:
            lines.append(f"{n:<14}{m:<11}" + "".join(
                f"{format_cell(models[m][s], '+12.3f' if s.endswith('_s') else '12.3f')}"
                for s in columns))
    lines.append("success over every position of each window (adapted, frozen, adapted − "
                 "frozen): " + "; ".join(
                     f"{w}: {format_cell(v['adapted'], '5.3f')}, "
                     f"{format_cell(v['frozen'], '5.3f')}, "
                     + ("-" if v["gain"] is None else f"{v['gain']:+.3f}")
                     for w, v in result["window_success"].items()))
    return "\n".join(lines)


def write_figure(directory: Path, result: dict) -> Path:
    """Grasp success against the reaches seen, one line per model (thin: adapted and
    frozen at every position), averaged over subjects."""
    plt = pyplot()
    directory.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ad.plot_models(ax, result["scores_after"], "success", result["subjects"])
    ax.set_ylabel("grasp success")
    ax.set_title(f"{result['estimator']} driving the hand, adapting to held-out subjects "
                 f"(label noise {result['label_noise']:.2f})\nsuccess: right grip at contact, "
                 f"closed within ±{result['success_window_s']:g} s of arrival", fontsize=9)
    noise = f"_noise{result['label_noise']:g}" if result["label_noise"] else ""
    return save_figure(fig, directory / f"{result['estimator']}_grasp_adaptation{noise}.png")
