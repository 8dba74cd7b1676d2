"""``intentsim simulate prosthesis``: run one reach through the prosthesis diagram."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from intentsim.diagrams.commands import meshcat_options
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram, simulate_prosthesis
from intentsim.diagrams.shared import budget
from intentsim.systems.prosthesis.scene import GRASPS, NO_ITEM

#: Simulated seconds taken for ``duration: 0`` (until the reach ends) in the estimate:
#: longer than any reach of the simulated worlds (at most ~4 s, then back at rest).
UNTIL_THE_END = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, help="scenario YAML (default: built-in defaults)")
    meshcat_options.add_arguments(parser)
    budget.add_argument(parser)
    parser.add_argument("--every", type=int, default=5, help="print every N-th frame (5)")


def format_run(run, scene, every: int = 5) -> str:
    """A readable table of one run: truth against the estimate, frame by frame."""
    names = scene.item_names
    has_estimate = "predicted_item" in run.signals
    header = f"{'t (s)':>6} {'true palm (m)':>22} {'measured (m)':>22} {'ok':>2} {'tta':>5}"
    if has_estimate:
        header += f" | {'predicted':>9} {'p':>5} {'tta est':>7}"
    lines = [header]
    frames = list(range(0, len(run.times), max(every, 1)))
    if frames[-1] != len(run.times) - 1:
        frames.append(len(run.times) - 1)
    for k in frames:
        true, meas = run["true_palm"][k], run["measured_palm"][k]
        line = (f"{run.times[k]:6.3f} {true[0]:7.3f}{true[1]:7.3f}{true[2]:7.3f}"
                f"   {meas[0]:7.3f}{meas[1]:7.3f}{meas[2]:7.3f}  "
                f"{'y' if run['measurement_valid'][k] > 0.5 else 'n':>2} "
                f"{run['true_time_to_arrive'][k]:5.2f}")
        if has_estimate:
            item = int(run["predicted_item"][k])
            p = run["item_probabilities"][k]
            tta = run["time_to_arrive"][k]
            label = names[item] if item >= 0 else ("no item" if item == NO_ITEM else "none")
            tta_text = f"{tta:7.2f}" if tta >= 0 else f"{'-':>7}"  # -1: not estimated
            line += f" | {label:>9} {p[item] if item >= 0 else p.max():5.2f} {tta_text}"
        lines.append(line)
    intents = [int(k) for k in run["intended_item"].ravel()]
    truth = names[intents[-1]] if intents[-1] >= 0 else "none"
    changes = [f"{names[a] if a >= 0 else 'none'} -> {names[b] if b >= 0 else 'none'} at "
               f"{run.times[k]:.2f} s"
               for k, (a, b) in enumerate(zip(intents[:-1], intents[1:], strict=True), 1)
               if a != b]
    lines.append(f"intended item: {truth}"
                 + (f" (change of mind: {', '.join(changes)})" if changes else "")
                 + f"; reach duration {run.times[-1]:.2f} s, "
                 f"{len(run.times)} frames, "
                 f"{int(np.sum(run['measurement_valid'] < 0.5))} dropped")
    if has_estimate:
        final = int(run["predicted_item"][-1])
        said = names[final] if final >= 0 else ("no item" if final == NO_ITEM else "none")
        right = names[final] == truth if final >= 0 else (final == NO_ITEM and truth == "none")
        lines.append(f"final prediction: {said} ({'correct' if right else 'wrong'})")
    if "grip" in run.signals and intents[-1] >= 0:  # the hand at the last frame (arrival)
        item = intents[-1]
        grip = int(run["grip"][-1])
        lines.append(f"hand at the end: grip {GRASPS[grip] if grip >= 0 else 'none'} "
                     f"(the {truth} takes {scene.item_grasps[item]}), aperture "
                     f"{100 * run['aperture'][-1]:.1f} cm (object "
                     f"{100 * scene.item_widths[item]:.1f} cm)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.every < 1:
        raise ValueError(f"--every must be >= 1 (print every N-th frame), got {args.every}")
    meshcat_options.check(args)
    scenario = ps.load_prosthesis_scenario(args.scenario)
    seconds = scenario.duration or UNTIL_THE_END
    budget.check_estimator(f"estimator: {type(scenario.estimator).__name__} over {seconds:g} s",
                           scenario.estimator, seconds * scenario.tracker.frame_rate,
                           allowed=args.no_limits)
    scenario_dir = args.scenario.parent if args.scenario else None
    wanted = meshcat_options.wants_meshcat(args) or scenario.meshcat
    meshcat = meshcat_options.make(args) if wanted else None
    built = build_prosthesis_diagram(scenario, meshcat=meshcat, scenario_dir=scenario_dir)
    result = meshcat_options.run(
        args, meshcat, lambda simulator: simulate_prosthesis(built, simulator=simulator),
        built.diagram)
    print(format_run(result, built.scene, args.every))
    return 0
