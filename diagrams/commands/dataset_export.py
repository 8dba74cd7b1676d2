"""``intentsim dataset export``: a reach dataset as a reach CSV.

::

    intentsim dataset export D.npz --csv F.csv

Writes :mod:`~intentsim.diagrams.prosthesis.reach_csv`'s format: columns
``reach,subject,label,t,x,y,z,t_arrive``, ``label`` as the 0-based item index,
floats exact (``repr``), dropped frames as empty cells. ``dataset import
F.csv --scene ...`` with the dataset's scene gives the same arrays back.
``true_position`` (simulated datasets only) and the scene are not written:
keep the scene YAML next to the CSV.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from intentsim.diagrams.commands.output_paths import check_output_file, make_parent
from intentsim.diagrams.prosthesis.reach_csv import write_reach_csv
from intentsim.systems.prosthesis.reach_dataset import load_reach_dataset


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", type=Path, metavar="D.npz", help="reach dataset (.npz)")
    parser.add_argument("--csv", required=True, type=Path, help="output CSV file")


def run(args: argparse.Namespace) -> int:
    check_output_file(args.csv, "--csv")
    dataset = load_reach_dataset(args.dataset, checked=False)
    rows = write_reach_csv(dataset, make_parent(args.csv))
    note = "; true_position not exported" if dataset.true_position is not None else ""
    print(f"wrote {args.csv}: {rows} rows, {dataset.num_reaches} reaches, items "
          f"{', '.join(f'{k}={n}' for k, n in enumerate(dataset.scene.item_names))}{note}")
    return 0
