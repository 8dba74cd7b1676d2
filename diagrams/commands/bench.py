"""``intentsim bench``: speed of the hot paths, as medians and ratios measured in one run."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from intentsim.diagrams.commands.output_paths import check_output_file, make_parent
from intentsim.diagrams.experiments.bench import format_results, run_all


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, help="write the results as JSON")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, same cases")


def run(args: argparse.Namespace) -> int:
    check_output_file(args.json, "--json")
    results = run_all(args.quick)
    print(format_results(results))
    if args.json:
        make_parent(args.json).write_text(json.dumps(results, indent=2, default=_jsonable))
        print(f"wrote {args.json}")
    return 0


def _jsonable(value):
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
