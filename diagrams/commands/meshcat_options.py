"""The Meshcat options both ``simulate`` commands share: ``--html``, ``--realtime``, ``--hold``."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from intentsim.diagrams.commands.output_paths import check_output_file
from intentsim.diagrams.shared import meshcat_playback


def _seconds(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 seconds, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--html", type=Path, help="record Meshcat and write a playback HTML file")
    parser.add_argument("--realtime", action="store_true",
                        help="serve Meshcat live, run at real-time rate, then keep serving")
    parser.add_argument("--hold", type=_seconds,
                        help="with --realtime: seconds to keep serving after the run "
                             "(default: until Ctrl-C)")


def check(args: argparse.Namespace) -> None:
    """Bad combinations fail before anything is built."""
    if args.hold is not None and not args.realtime:
        raise ValueError("--hold keeps a live Meshcat open: it needs --realtime")
    check_output_file(args.html, "--html")


def wants_meshcat(args: argparse.Namespace) -> bool:
    return args.html is not None or args.realtime


def make(args: argparse.Namespace):
    """The Meshcat to build the diagram with; announced only when someone is to open it."""
    return meshcat_playback.make_meshcat(announce=args.realtime)


def run(args: argparse.Namespace, meshcat, simulate: Callable, diagram):
    """``simulate(simulator)`` with the options; ``simulate(None)`` without Meshcat."""
    if meshcat is None:
        return simulate(None)
    return meshcat_playback.run_with_meshcat(meshcat, simulate, diagram, html=args.html,
                                             realtime=args.realtime, hold=args.hold)
