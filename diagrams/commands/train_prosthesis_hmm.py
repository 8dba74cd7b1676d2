"""``intentsim train prosthesis-hmm``: grid, selection and the bank trained on all reaches.

Runs the feature set x N_M grid (:mod:`~intentsim.diagrams.prosthesis.hmm_grid`),
cross-validated with ``--cv item|subject`` folds and the first ``--warmup``
frames of each reach excluded (the same folds and warm-up as ``intentsim
evaluate prosthesis``), picks the configuration
(:mod:`~intentsim.diagrams.prosthesis.hmm_selection`) and saves the
bank trained on the whole dataset
(:func:`~intentsim.diagrams.prosthesis.hmm_fit.train_bank`).

The grid's cells run on ``--jobs`` local processes or on a Dask cluster
(``--cluster ADDRESS|local:N``, :mod:`~intentsim.diagrams.shared.compute`);
with ``--checkpoint DIR`` every finished cell is a file in DIR, written by the
worker that computed it, so on a cluster DIR must be a directory shared by the
workers (same path everywhere); a rerun skips the finished cells.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from intentsim.diagrams.commands.output_paths import (
    add_unchecked_argument,
    check_output_dir,
    check_output_file,
    make_parent,
)
from intentsim.diagrams.prosthesis.hmm_cv import ReachData
from intentsim.diagrams.prosthesis.hmm_fit import as_int, train_bank
from intentsim.diagrams.prosthesis.hmm_grid import GRIDS, run_grid, write_json
from intentsim.diagrams.prosthesis.hmm_scoring import DEFAULT_WARMUP
from intentsim.diagrams.prosthesis.hmm_selection import (
    format_cells,
    format_selection,
    plot_grid,
    select_configuration,
)
from intentsim.diagrams.shared import compute
from intentsim.diagrams.shared.folds import CV_MODES, make_folds
from intentsim.systems.prosthesis.reach_dataset import load_reach_dataset


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path, help="reach dataset .npz")
    parser.add_argument("--out", required=True, type=Path, help="output model file (.npz)")
    parser.add_argument("--grid", choices=sorted(GRIDS), default="quick",
                        help="quick: sets 1-5 x N_M {1,2,4,8}, N_B 2 (minutes); "
                             "paper: sets 1-4 x N_M 1..42, N_B 15 (default: quick)")
    parser.add_argument("--feature-sets", metavar="LIST",
                        help="only these of the grid's feature sets, e.g. 5 or 3,4 (O(5): "
                             "candidate-relative, runs on any scene)")
    parser.add_argument("--cv", choices=CV_MODES, default="item",
                        help="selection folds: stratified by item, or grouped by subject "
                             "(no subject in both a training and a test fold) (default: item)")
    parser.add_argument("--warmup", type=int, default=DEFAULT_WARMUP,
                        help="frames excluded at the start of each reach when scoring "
                             f"(default {DEFAULT_WARMUP}: the particle filter's T+Q)")
    parser.add_argument("--checkpoint", type=Path, metavar="DIR",
                        help="directory of per-cell results, written by the worker that "
                             "computes each cell (with --cluster: a directory every worker "
                             "sees at this path); a rerun skips the finished cells")
    parser.add_argument("--figures", type=Path, help="write Fig. 6-style PNGs here")
    add_unchecked_argument(parser)
    compute.add_arguments(parser, jobs_default=1, what="grid cells")
    parser.add_argument("--seed", type=int, default=0, help="seed of folds and training (0)")
    parser.add_argument("--folds", type=int, default=5, help="cross-validation folds (5)")
    parser.add_argument("--restarts", type=int, help="override the grid's N_B")
    parser.add_argument("--tolerance", type=float, default=0.01,
                        help="selection: smallest N_M within this test error of the best (0.01)")
    parser.add_argument("--json", type=Path, help="write the grid and the selection as JSON")


def run(args: argparse.Namespace) -> int:
    if args.folds < 2:
        raise ValueError("--folds must be >= 2")
    engine = compute.from_args(args)
    check_output_file(args.out, "--out", suffix=".npz")
    check_output_file(args.json, "--json")
    for path, flag in ((args.checkpoint, "--checkpoint"), (args.figures, "--figures")):
        check_output_dir(path, flag)
    warmup = as_int(args.warmup, "--warmup", minimum=0)
    grid = GRIDS[args.grid]
    if args.feature_sets is not None:
        grid = dataclasses.replace(grid, feature_sets=_feature_sets(args.feature_sets, grid))
    if args.restarts is not None:
        grid = dataclasses.replace(grid, n_restarts=as_int(args.restarts, "--restarts"))
    dataset = load_reach_dataset(args.dataset, checked=not args.unchecked)
    data = ReachData.from_dataset(dataset)
    try:  # every fold must be trainable before the grid starts
        make_folds(args.cv, data.labels, data.subjects, args.folds, args.seed,
                   num_items=dataset.scene.num_items)
    except ValueError as e:
        raise ValueError(f"{args.dataset}: --folds {args.folds} --cv {args.cv}: {e}") from None
    start = time.perf_counter()
    with engine:
        cells = run_grid(data, grid, checkpoint=args.checkpoint, cluster=engine,
                         seed=args.seed, n_folds=args.folds, warmup=warmup, cv=args.cv)
    chosen = select_configuration(cells, args.tolerance)
    print(f"{args.folds}-fold cross-validation (--cv {args.cv}), first {warmup} frames of each "
          "reach excluded")
    print(format_cells(cells))
    print(format_selection(chosen))
    if args.figures:
        for path in plot_grid(cells, args.figures, chosen):
            print(f"wrote {path}")
    bank = train_bank(data.t, data.z, data.labels, dataset.scene, chosen["feature_set"],
                      chosen["n_states"], chosen["n_restarts"], seed=args.seed)
    training = dict(bank.training)
    training.update({
        "dataset": args.dataset.name, "dataset_sha256": data.fingerprint, "grid": grid.name,
        "selection_tolerance": args.tolerance, "n_folds": args.folds, "cv": args.cv,
        "warmup": warmup,
        "cv_test_error": chosen["test_error"], "cv_train_error": chosen["train_error"],
        "cv_folds": chosen["folds"], "reach_fingerprints": dataset.reach_fingerprints(),
    })
    bank = bank.with_training(training)
    bank.save(make_parent(args.out))
    print(f"wrote {args.out} (grid {time.perf_counter() - start:.0f} s wall, "
          f"{sum(c['seconds'] for c in cells) / 3600:.3f} core-hours in cells)")
    if args.json:
        write_json(make_parent(args.json), {"grid": grid.name, "cv": args.cv,
                                            "warmup": warmup, "cells": cells,
                                            "selected": chosen})
        print(f"wrote {args.json}")
    return 0


def _feature_sets(text: str, grid) -> tuple[int, ...]:
    try:
        chosen = tuple(sorted({int(part) for part in text.split(",") if part.strip()}))
    except ValueError:
        chosen = ()
    if not chosen or not set(chosen) <= set(grid.feature_sets):
        raise ValueError(f"--feature-sets {text}: a comma-separated list of the {grid.name} "
                         f"grid's feature sets {list(grid.feature_sets)}")
    return chosen
