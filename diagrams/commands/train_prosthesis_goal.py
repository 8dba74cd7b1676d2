"""``intentsim train prosthesis-goal``: fit the learned goal filter on every reach of a dataset.

Fits the cue weights, the switching prior and the time-to-arrive regression of
the goal filter (:func:`~intentsim.diagrams.prosthesis.goal_filter_fit.train_goal_filter`,
maximum likelihood, deterministic) on all reaches of ``--dataset`` and writes
the model (``.npz``, :mod:`~intentsim.systems.prosthesis.goal_filter_core`'s
format) to ``--out``. Split a dataset by subject first (``intentsim dataset
split``) to keep test subjects out of the fit.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from intentsim.diagrams.commands.output_paths import (
    add_unchecked_argument,
    check_output_file,
    make_parent,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path,
                        help="reach dataset .npz (every reach is a training reach)")
    parser.add_argument("--out", required=True, type=Path, help="output model file (.npz)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed recorded with the model (the fit is deterministic) (0)")
    add_unchecked_argument(parser)


def run(args: argparse.Namespace) -> int:
    from intentsim.diagrams.prosthesis.goal_filter_fit import train_goal_filter
    from intentsim.systems.prosthesis.reach_dataset import load_reach_dataset

    check_output_file(args.out, "--out", suffix=".npz")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    dataset = load_reach_dataset(args.dataset, checked=not args.unchecked)
    print(f"fitting the goal filter on {dataset.num_reaches} reaches (L-BFGS-B, seconds to a "
          "minute) ...", file=sys.stderr, flush=True)
    model = train_goal_filter(dataset, np.arange(dataset.num_reaches), seed=args.seed)
    training = dict(model.training)
    training["dataset"] = args.dataset.name
    training["reach_fingerprints"] = dataset.reach_fingerprints()
    training["command"] = (f"intentsim train prosthesis-goal --dataset {args.dataset.name} "
                           f"--out {args.out.name} --seed {args.seed}")
    model = dataclasses.replace(model, training=training)
    model.save(make_parent(args.out))
    subjects = training["subjects"]
    print(f"wrote {args.out}: goal filter fitted on {dataset.num_reaches} reaches "
          f"({len(subjects)} subjects, {dataset.scene.num_items} items), mean log b(label) "
          f"{training['mean_log_posterior']:.3f} (w = 0: {training['objective_at_zero']:.3f}), "
          f"switch probability {model.switch_probability:.2g}, "
          f"{training['seconds']:.1f} s")
    return 0
