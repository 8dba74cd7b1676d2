"""``intentsim simulate teleop``: run the teleoperation diagram and print its phases."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from intentsim.diagrams.commands import meshcat_options
from intentsim.diagrams.shared import budget
from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import (
    TeleopRun,
    build_teleop_diagram,
    phase_segments,
    simulate_teleop,
)
from intentsim.diagrams.teleop.evaluation import online_metrics
from intentsim.models import model_path
from intentsim.systems.teleop.operator_planning import PHASE_NAMES

#: Seconds per character of the printed timeline, and characters per line.
TIMELINE_STEP = 0.5
TIMELINE_WIDTH = 60
_LETTERS = {-1: "?", 0: "T", 1: "P"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, help="scenario YAML (default: the shipped one)")
    meshcat_options.add_arguments(parser)
    budget.add_argument(parser)


def _timeline(times: np.ndarray, phase: np.ndarray, end: float) -> str:
    """One letter per TIMELINE_STEP: the phase holding most of that interval."""
    letters = []
    for start in np.arange(0.0, end - 1e-9, TIMELINE_STEP):
        inside = phase[(times >= start) & (times < start + TIMELINE_STEP)]
        if inside.size == 0:
            letters.append(" ")
            continue
        values, counts = np.unique(inside.astype(int), return_counts=True)
        letters.append(_LETTERS.get(int(values[np.argmax(counts)]), "?"))
    return "".join(letters)


def format_run(run: TeleopRun) -> str:
    """A readable report: timeline, segment table, summary."""
    end = run.scenario.duration
    lines = [f"teleop: {end:.1f} s simulated in {run.wall_time:.2f} s "
             f"({run.realtime_factor:.1f}x real time), {run.symbols.size} symbols"]
    if "true_phase" not in run.signals:
        return "\n".join(lines + ["no signals logged (log_period: 0)"])
    times, true = run.times, run["true_phase"]
    predicted = run.signals.get("predicted_phase")
    lines.append(f"phases (one letter per {TIMELINE_STEP} s; T transport, P positioning, "
                 f"? undecided):")
    true_line, predicted_line = _timeline(times, true, end), None
    if predicted is not None:
        predicted_line = _timeline(times, predicted, end)
    step = TIMELINE_WIDTH
    for i in range(0, len(true_line), step):
        lines.append(f"{i * TIMELINE_STEP:5.0f} s  true        {true_line[i:i + step]}")
        if predicted_line is not None:
            lines.append(f"         recognised  {predicted_line[i:i + step]}")
    header = f"{'start':>7} {'end':>7}  {'true phase':<12}"
    if predicted is not None:
        header += f" {'recognised (share of time)':<28} {'detected after':>14}"
    lines += ["segments:", header]
    for start, stop, phase in phase_segments(times, true):
        line = f"{start:7.2f} {stop:7.2f}  {PHASE_NAMES[phase]:<12}"
        if predicted is not None:
            inside = (times >= start) & (times < stop) if stop > start else times >= start
            share = float(np.mean(predicted[inside] == phase)) if inside.any() else 0.0
            hits = np.flatnonzero(inside & (predicted == phase))
            after = f"{times[hits[0]] - start:.2f} s" if hits.size else "never"
            line += f" {share:4.0%} {PHASE_NAMES[phase]:<23} {after:>14}"
        lines.append(line)
    if predicted is not None:
        m = online_metrics(run)
        latency = m["mean_detection_latency_s"]
        latency = (f"mean detection latency {latency:.2f} s over {m['phase_changes']} phase "
                   f"changes ({m['missed_changes']} missed)" if np.isfinite(latency) else
                   f"no detected phase change to time ({m['phase_changes']} changes, "
                   f"{m['missed_changes']} missed)")
        lines.append(
            f"recognition rate {m['recognition_rate']:.1%} of the time "
            f"({m['symbol_recognition_rate']:.1%} of symbols); {latency}")
    else:
        lines.append("no classifier in this scenario: true phases only")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    meshcat_options.check(args)
    scenario = ts.load_teleop_scenario(args.scenario or model_path("teleop_scenario.yaml"))
    budget.check_teleop(f"duration: {scenario.duration:g} s", scenario.duration,
                        allowed=args.no_limits)
    scenario_dir = args.scenario.parent if args.scenario else None
    meshcat = meshcat_options.make(args) if meshcat_options.wants_meshcat(args) else None
    built = build_teleop_diagram(scenario, meshcat=meshcat, scenario_dir=scenario_dir)
    result = meshcat_options.run(
        args, meshcat, lambda simulator: simulate_teleop(built, simulator=simulator),
        built.diagram)
    print(format_run(result))
    return 0
