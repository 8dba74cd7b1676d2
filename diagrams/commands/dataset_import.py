"""``intentsim dataset import``: a reach CSV (a lab's recording) into a reach dataset.

::

    intentsim dataset import FILE.csv --scene SCENE.yaml --out D.npz

The CSV format (columns ``reach,subject,label,t,x,y,z`` and an optional
``t_arrive``) is in :mod:`~intentsim.diagrams.prosthesis.reach_csv`. The scene
is a path or the name of a scene shipped in ``intentsim.models``
(``prosthesis_scene.yaml``); its items are what ``label`` names, and its text
(as :meth:`~intentsim.systems.prosthesis.scene.Scene.to_yaml` writes it) is
stored in the dataset.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from intentsim.diagrams.commands.output_paths import (
    add_unchecked_argument,
    check_output_file,
    make_parent,
)
from intentsim.diagrams.prosthesis.reach_csv import read_reach_csv
from intentsim.diagrams.prosthesis.scenario import resolve_scene
from intentsim.systems.prosthesis.recording_checks import check_recording


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("csv", type=Path, metavar="FILE.csv",
                        help="one row per frame: reach,subject,label,t,x,y,z[,t_arrive]")
    parser.add_argument("--scene", required=True,
                        help="scene YAML the reaches were recorded in (a path or a shipped "
                             "scene name, e.g. prosthesis_scene.yaml)")
    parser.add_argument("--out", required=True, type=Path, help="output .npz file")
    parser.add_argument("--rebase-time", action="store_true",
                        help="count each reach's times (and t_arrive) from its first frame "
                             "(for times stamped by a clock)")
    add_unchecked_argument(parser)


def run(args: argparse.Namespace) -> int:
    check_output_file(args.out, "--out", suffix=".npz")
    scene = resolve_scene(args.scene)
    dataset = read_reach_csv(args.csv, scene)
    if args.rebase_time:
        dataset = dataset.rebased()
    if not args.unchecked:
        check_recording(dataset, str(args.csv))
    dataset.save(make_parent(args.out))
    dropped = int((~np.isfinite(dataset.z).all(axis=1)).sum())
    print(f"wrote {args.out}: {dataset.num_reaches} reaches from "
          f"{np.unique(dataset.subject).size} subjects, {dataset.t.size} frames "
          f"({dropped} dropped), {dataset.scene.num_items} items")
    return 0
