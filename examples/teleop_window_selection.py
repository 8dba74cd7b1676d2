"""Choose the teleoperation classifier's windows on training seeds (issue 16).

    python examples/teleop_window_selection.py [--top 8] [--duration 60]

For the full (force + motion) and the motion-only symbolizer: one-minute runs at
the training seeds (1000-1002), every candidate ``(windows, min_symbols)``
replayed over their symbol streams
(:mod:`intentsim.diagrams.teleop.window_selection`), the best few
printed with the paper's (8, 10, 12) for comparison. The evaluation seeds
(1-3) are not looked at; ``intentsim evaluate teleop`` reports on them.
"""

import argparse

from intentsim.diagrams.teleop import window_selection as ws
from intentsim.diagrams.teleop.hmm_recording import load_cli_scenario
from intentsim.diagrams.teleop.replay import scenario_bank


def _row(r: dict) -> str:
    return (f"  windows {str(tuple(r['windows'])):<14} min_symbols {r['min_symbols']:>2}: "
            f"recognition {r['recognition_rate']:.3f}, latency mean "
            f"{r['mean_detection_latency_s']:.2f} s / median "
            f"{r['median_detection_latency_s']:.2f} s, missed {r['missed_changes']}"
            f"/{r['phase_changes']}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=8, help="candidates printed (8)")
    parser.add_argument("--duration", type=float, default=60.0,
                        help="seconds simulated per seed (60, as the evaluation's runs)")
    args = parser.parse_args(argv)
    if args.top < 1:
        parser.error(f"--top must be >= 1, got {args.top}")
    if not args.duration > 0:
        parser.error(f"--duration must be > 0, got {args.duration}")
    for name, motion_only in (("force + motion", False), ("motion only", True)):
        scenario = load_cli_scenario(None, motion_only=motion_only)
        scenario.duration = args.duration
        runs = ws.selection_runs(scenario)
        bank = scenario_bank(scenario)
        windows, min_symbols, table = ws.select_windows(runs, bank)
        paper = ws.score(runs, bank, (8, 10, 12), 8)
        print(f"{name}: {len(table)} candidates on seeds {list(ws.SELECTION_SEEDS)}; chosen "
              f"windows {windows}, min_symbols {min_symbols}")
        for r in table[:args.top]:
            print(_row(r))
        print("  paper:" + _row({"windows": [8, 10, 12], "min_symbols": 8, **paper})[1:])


if __name__ == "__main__":
    main()
