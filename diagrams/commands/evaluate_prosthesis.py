"""``intentsim evaluate prosthesis``: score an intent estimator and the baselines.

See :mod:`~intentsim.diagrams.prosthesis.evaluation` for the protocol.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from intentsim.diagrams.commands.output_paths import (
    add_unchecked_argument,
    check_output_dir,
    check_output_file,
    make_parent,
)
from intentsim.diagrams.prosthesis import evaluation
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.shared import budget, compute
from intentsim.systems.prosthesis.reach_dataset import load_reach_dataset
from intentsim.systems.shared.output_files import write_text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--estimator", choices=list(evaluation.METHODS), required=True)
    parser.add_argument("--dataset", type=Path,
                        help="reach dataset .npz (default: the paper protocol, generated "
                             "with seed 0); the HMM trains on it")
    parser.add_argument("--test", type=Path,
                        help="score on this dataset only (the HMM trains on all of --dataset)")
    parser.add_argument("--config", type=Path,
                        help="scenario YAML whose tracker/prefilter/estimator settings apply")
    parser.add_argument("--model", help="HMM model file whose configuration (feature set, "
                                        "N_M, N_B) is trained (default: the shipped model)")
    parser.add_argument("--trained-model", type=Path,
                        help="HMM bank to score as it is (no training)")
    parser.add_argument("--cv", choices=["item", "subject"],
                        help="HMM cross-validation folds: stratified by item (default) or "
                             "grouped by subject (--folds >= subjects: leave-one-subject-out)")
    parser.add_argument("--folds", type=int, default=5, help="HMM cross-validation folds (5)")
    parser.add_argument("--warmup", type=int,
                        help="frames excluded at the start of each reach, for every method "
                             "(default: the largest warm-up the compared methods declare)")
    parser.add_argument("--no-baselines", action="store_true",
                        help="score the estimator alone (default: with the nearest, heading "
                             "and goal-inference baselines on the same reaches)")
    parser.add_argument("--json", type=Path, help="write the table as JSON")
    parser.add_argument("--figures", type=Path, help="write PNG figures into this directory")
    add_unchecked_argument(parser)
    compute.add_arguments(parser, jobs_default=2, what="reaches")
    budget.add_argument(parser)
    parser.add_argument("--seed", type=int, default=0, help="fold shuffling / training seed")


def run(args: argparse.Namespace) -> int:
    engine = compute.from_args(args, progress=True)
    check_output_file(args.json, "--json")
    check_output_dir(args.figures, "--figures")
    scenario = ps.load_prosthesis_scenario(args.config)
    dataset = (load_reach_dataset(args.dataset, checked=not args.unchecked) if args.dataset else
               generate_prosthesis_dataset(seed=0, progress=True))
    test = load_reach_dataset(args.test, checked=not args.unchecked) if args.test else None
    if args.trained_model is not None and not args.trained_model.is_file():
        raise ValueError(f"--trained-model {args.trained_model}: no such model file")
    try:
        request = evaluation.EvaluationRequest(
            args.estimator, dataset, scenario, test=test, model=args.model,
            trained_model=args.trained_model, cv=args.cv, folds=args.folds, warmup=args.warmup,
            baselines=() if args.no_baselines else evaluation.BASELINES, seed=args.seed,
            limits=not args.no_limits)
        with engine:
            result, runs = evaluation.evaluate(request, engine)
    except evaluation.RequestError as e:
        raise ValueError(e.as_option()) from None
    result["dataset"] = str(args.dataset) if args.dataset else "generated (seed 0)"
    result["test_dataset"] = str(args.test) if args.test else None
    print(evaluation.format_table(result))
    if args.json:
        write_text(make_parent(args.json), json.dumps(result, indent=2))
        print(f"wrote {args.json}")
    if args.figures:
        for path in evaluation.write_figures(args.figures, result, runs[args.estimator],
                                             request.scored,
                                             args.estimator, result["warmup"]):
            print(f"wrote {path}")
        print(f"wrote {evaluation.write_early_figure(args.figures, result)}")
    return 0
