"""``intentsim dataset split``: a reach dataset split by subject into training and test files.

::

    intentsim dataset split D.npz --test-subjects 8-9 --train A.npz --test B.npz

Every reach of the listed subjects goes to ``--test``, every other reach to
``--train`` (or list the training side with ``--train-subjects``; the rest is
the test side). Reaches keep their order, arrays and scene
(:meth:`~intentsim.systems.prosthesis.reach_dataset.ReachDataset.subset`). A
subject list is comma-separated ids and inclusive ranges: ``8,9``, ``8-9``,
``0-3,7`` (ids >= 0). A listed subject that is not in the dataset, or a side
left with no reach, is an error.

The held-out protocol of issue 10 (train on subjects 0-7 of the default
protocol, test on subjects 8-9)::

    intentsim dataset prosthesis --out D.npz
    intentsim dataset split D.npz --test-subjects 8-9 --train A.npz --test B.npz
    intentsim evaluate prosthesis --estimator hmm --dataset A.npz --test B.npz
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from intentsim.diagrams.commands.output_paths import check_output_file, make_parent
from intentsim.systems.prosthesis.reach_dataset import ReachDataset, load_reach_dataset

_ITEM = re.compile(r"(\d+)(?:-(\d+))?")


def parse_subjects(text: str, option: str = "subjects") -> list[int]:
    """Sorted subject ids of a list like ``"0-3,7"`` (ids and inclusive ranges)."""
    ids: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        match = _ITEM.fullmatch(part)
        if match is None:
            raise ValueError(f"{option}: {part!r} is not a subject id or a range like 8-9 "
                             f"(in {text!r})")
        first = int(match[1])
        last = first if match[2] is None else int(match[2])
        if last < first:
            raise ValueError(f"{option}: range {part!r} runs backwards")
        ids.update(range(first, last + 1))
    return sorted(ids)


def format_subjects(ids) -> str:
    """``[0, 1, 2, 5]`` -> ``"0-2,5"`` (the form :func:`parse_subjects` reads)."""
    ids = sorted({int(i) for i in ids})
    runs: list[list[int]] = []
    for i in ids:
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ",".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


def split_by_subjects(dataset: ReachDataset, test_subjects, source: str = "the dataset",
                      option: str = "test subjects") -> tuple[ReachDataset, ReachDataset]:
    """(training, test): the reaches of subjects not in / in ``test_subjects``."""
    test_subjects = np.asarray(sorted(set(test_subjects)), dtype=np.int64)
    present = np.unique(dataset.subject)
    absent = np.setdiff1d(test_subjects, present)
    if absent.size:
        raise ValueError(f"{option}: {source} has no subject {format_subjects(absent)} "
                         f"(it has subjects {format_subjects(present)})")
    in_test = np.isin(dataset.subject, test_subjects)
    if in_test.all():
        raise ValueError(f"{option}: every subject of {source} is listed "
                         f"({format_subjects(present)}): the other side would be empty")
    if not in_test.any():
        raise ValueError(f"{option}: no subject listed (the side would be empty)")
    return dataset.subset(np.flatnonzero(~in_test)), dataset.subset(np.flatnonzero(in_test))


def _side(dataset: ReachDataset) -> str:
    people = np.unique(dataset.subject)
    return (f"{dataset.num_reaches} reaches, subject{'s' if people.size > 1 else ''} "
            f"{format_subjects(people)}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", type=Path, metavar="D.npz", help="reach dataset (.npz)")
    side = parser.add_mutually_exclusive_group(required=True)
    side.add_argument("--test-subjects", metavar="LIST",
                      help="subjects of the test side, e.g. 8-9 or 8,9 (the rest: training)")
    side.add_argument("--train-subjects", metavar="LIST",
                      help="subjects of the training side, e.g. 0-7 (the rest: test)")
    parser.add_argument("--train", required=True, type=Path, help="output training .npz")
    parser.add_argument("--test", required=True, type=Path, help="output test .npz")


def run(args: argparse.Namespace) -> int:
    paths = {"D.npz": args.dataset, "--train": args.train, "--test": args.test}
    resolved = {name: p.resolve() for name, p in paths.items()}
    for a, b in (("--train", "--test"), ("D.npz", "--train"), ("D.npz", "--test")):
        if resolved[a] == resolved[b]:
            raise ValueError(f"{a} and {b} are the same file ({paths[b]})")
    check_output_file(args.train, "--train", suffix=".npz")
    check_output_file(args.test, "--test", suffix=".npz")
    option = "--test-subjects" if args.test_subjects is not None else "--train-subjects"
    listed = parse_subjects(args.test_subjects if args.test_subjects is not None
                            else args.train_subjects, option)
    dataset = load_reach_dataset(args.dataset, checked=False)
    first, second = split_by_subjects(dataset, listed, str(args.dataset), option)
    train, test = (first, second) if option == "--test-subjects" else (second, first)
    train.save(make_parent(args.train))
    test.save(make_parent(args.test))
    print(f"wrote {args.train} ({_side(train)}) and {args.test} ({_side(test)})")
    return 0
