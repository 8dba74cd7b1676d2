"""The prosthesis HMM training grid: feature sets x N_M, cross-validated, checkpointed.

:func:`run_grid` cross-validates every cell of a :class:`GridSpec`
(:func:`~intentsim.diagrams.prosthesis.hmm_cv.cross_validate`) on
an :class:`~intentsim.diagrams.shared.compute.Engine`: ``jobs`` local
processes (joblib's active backend), or a Dask cluster (``cluster="local:N"``,
a scheduler address or a ``distributed.Client``), the most expensive cells
(largest N_M) first.

Checkpoints: each cell is one JSON file in the checkpoint directory, named by
its feature set, N_M and N_B and stamped with a fingerprint of the dataset and
settings (seed, folds, cv, warm-up, Baum-Welch options; an O(5) cell also its
features' version and the forgetting γ it scores with, :func:`cell_fingerprint`);
cells of another fingerprint are refused, not mixed in. The process that computes a cell -- a
worker, wherever it runs -- writes it there atomically (a temporary file, then
a rename) as soon as it is done, before it returns, and a worker about to
compute a cell whose file already exists returns that file instead; the
calling process writes any cell it receives that it does not find there. So
**on a cluster the directory must be shared by the workers** (the same path on
every worker, e.g. NFS) for the cells a worker finished to survive an
interruption of the client; an unshared directory still gets every cell the
client received. A rerun skips the finished cells. A worker killed mid-cell
loses only that cell, which the Dask scheduler reschedules on another worker.
Seeds are a function of (seed, feature set, N_M, fold) only, so a resumed or
rescheduled grid equals an uninterrupted one, on any engine.

Cost (default dataset of 160 reaches, 5 folds, on a shared 2-core machine;
:mod:`~intentsim.diagrams.prosthesis.hmm_fit` "Cost" has the
per-cell measurements): ``quick`` (N_B = 2) takes about 1.5 core-minutes with
the default batched E-step (4.5 with hmmlearn's); ``paper`` extrapolates to
about 12 core-hours (81 with hmmlearn's): about 6 h on 2 free cores, and about
12 minutes on 64 workers, where its largest cells (N_M = 42, about 8 minutes
each) set the pace. It has been run once: ``models/paper_grid`` (Fig. 6, the cells,
the selected bank).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from collections.abc import Callable
from pathlib import Path

from intentsim.diagrams.prosthesis.hmm_cv import ReachData, cross_validate
from intentsim.diagrams.prosthesis.hmm_fit import (
    DEFAULT_OPTIONS,
    TrainingOptions,
    as_int,
)
from intentsim.diagrams.prosthesis.hmm_scoring import DEFAULT_WARMUP
from intentsim.diagrams.shared import compute
from intentsim.diagrams.shared.folds import CV_MODES
from intentsim.systems.prosthesis.hmm_features import CANDIDATE_FEATURE_SET
from intentsim.systems.shared.output_files import write_text

#: Version of the checkpoint cell files (part of every cell's fingerprint).
CHECKPOINT_VERSION = 1
#: Version of O(5)'s features (part of an O(5) cell's fingerprint): 2 since the alignment.
CANDIDATE_FEATURES_VERSION = 2


@dataclasses.dataclass(frozen=True)
class GridSpec:
    name: str
    feature_sets: tuple[int, ...]
    n_states: tuple[int, ...]
    n_restarts: int

    @property
    def cells(self) -> list[tuple[int, int]]:
        return [(f, n) for f in self.feature_sets for n in self.n_states]


GRIDS = {
    # Small enough for a few minutes on two cores; brackets the paper's choice (O3, N_M = 4),
    # with the candidate-relative O(5) beside the paper's four sets.
    "quick": GridSpec("quick", (1, 2, 3, 4, 5), (1, 2, 4, 8), 2),
    # Section 3: N_M in 1..42, N_B = 15, every feature set.
    "paper": GridSpec("paper", (1, 2, 3, 4), tuple(range(1, 43)), 15),
}


def fingerprint(data: ReachData, seed, n_folds, options, warmup, cv: str = "item") -> str:
    """What a checkpoint cell must match: dataset, seed, folds, options, warm-up and cv.

    Cells written before the scaler, cv and estep options existed used the class
    scaler, item folds and hmmlearn's E-step: those settings leave the key as it
    was, so those cells stay valid (the batched E-step's cells are another key:
    equal to rounding, not bit for bit). Subject folds add the cv mode and the
    subjects. (The warm-up has always been in the key, as ``skip``.)
    """
    opts = dataclasses.asdict(options)
    del opts["forgetting"]  # O(5)'s scoring only: in its cells' key (cell_fingerprint)
    if opts["scaler"] == "class":
        del opts["scaler"]
    if opts["estep"] == "log":  # hmmlearn's E-step: what every cell used before the option
        del opts["estep"]
    key = {"dataset": data.fingerprint, "seed": int(seed), "n_folds": int(n_folds),
           "options": opts, "skip": int(warmup), "version": CHECKPOINT_VERSION}
    if cv != "item":
        key["cv"] = cv
        key["subjects"] = [int(s) for s in data.subjects]
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


def cell_fingerprint(expected: str, feature_set: int, options: TrainingOptions) -> str:
    """A cell's key: the grid's :func:`fingerprint`; for the candidate-relative O(5), with its
    features' version and its forgetting γ (which no other feature set reads)."""
    if feature_set != CANDIDATE_FEATURE_SET:
        return expected
    key = {"grid": expected, "features": CANDIDATE_FEATURES_VERSION,
           "forgetting": float(options.forgetting)}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


def cell_path(directory: Path, feature_set: int, n_states: int, n_restarts: int) -> Path:
    return Path(directory) / f"O{feature_set}_N{n_states:02d}_B{n_restarts:02d}.json"


def _read_cell(path: Path, expected: str) -> dict:
    try:
        cell = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: unreadable checkpoint cell ({e}); delete it to recompute") \
            from None
    if not isinstance(cell, dict) or cell.get("fingerprint") != expected:
        raise ValueError(f"{path}: checkpoint cell from another dataset or other settings; "
                         "use another --checkpoint directory")
    return cell


def write_json(path: Path, payload: dict) -> None:
    """Write ``payload`` to ``path`` (:func:`~intentsim.systems.shared.output_files.write_text`)."""
    write_text(path, json.dumps(payload, indent=1))


def _cell_task(data, n_restarts, seed, n_folds, options, warmup, cv, checkpoint, expected,
               feature_set, n_states):
    """One cell, on whichever worker runs it: reused from ``checkpoint`` if it is there,
    else computed and written there (atomically) before it is returned."""
    path = None if checkpoint is None else cell_path(checkpoint, feature_set, n_states,
                                                     n_restarts)
    expected = cell_fingerprint(expected, feature_set, options)
    if path is not None and path.is_file():
        return _read_cell(path, expected)
    logging.getLogger("hmmlearn").setLevel(logging.ERROR)  # "not converging" chatter
    cell = cross_validate(data, feature_set, n_states, n_restarts, seed, n_folds, options,
                          warmup, cv)
    cell["fingerprint"] = expected
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, cell)
    return cell


def run_grid(data: ReachData, grid: GridSpec, *, checkpoint: Path | None = None, jobs: int = 1,
             cluster=None, seed: int = 0, n_folds: int = 5,
             options: TrainingOptions = DEFAULT_OPTIONS, warmup: int = DEFAULT_WARMUP,
             cv: str = "item", progress: bool = True,
             on_cell_done: Callable[[dict], None] | None = None) -> list[dict]:
    """Cross-validate every cell of ``grid``; returns the cells in grid order.

    Cells already in ``checkpoint`` (same fingerprint) are reused; every new
    cell is written there by the worker that computed it (module docstring:
    on a cluster the directory must be shared by the workers) and by this
    process if it is not there yet, then ``on_cell_done(cell)`` is called.
    ``jobs`` local processes, or ``cluster``
    (:class:`~intentsim.diagrams.shared.compute.Engine`) runs the cells.
    """
    jobs = as_int(jobs, "jobs")
    warmup = as_int(warmup, "warmup", minimum=0)
    if cv not in CV_MODES:
        raise ValueError(f"cv must be one of {CV_MODES}, got {cv!r}")
    expected = fingerprint(data, seed, n_folds, options, warmup, cv)
    done: dict[tuple[int, int], dict] = {}
    if checkpoint is not None:
        checkpoint = Path(checkpoint).absolute()
        checkpoint.mkdir(parents=True, exist_ok=True)
        for f, n in grid.cells:
            path = cell_path(checkpoint, f, n, grid.n_restarts)
            if path.is_file():
                done[(f, n)] = _read_cell(path, cell_fingerprint(expected, f, options))
    todo = [c for c in grid.cells if c not in done]
    # The most expensive cells first, so the last worker is not left alone with one.
    todo.sort(key=lambda c: -c[1])
    shared = (data, grid.n_restarts, seed, n_folds, options, warmup, cv, checkpoint, expected)
    if todo:
        with compute.engine(jobs, cluster) as engine:
            for cell in engine.imap_unordered(_cell_task, todo, shared=shared,
                                              progress=progress, initial=len(done),
                                              desc=f"HMM grid ({grid.name})", unit="cell"):
                if checkpoint is not None:
                    path = cell_path(checkpoint, cell["feature_set"], cell["n_states"],
                                     cell["n_restarts"])
                    if not path.is_file():  # a worker without the shared directory
                        write_json(path, cell)
                done[(cell["feature_set"], cell["n_states"])] = cell
                if on_cell_done is not None:
                    on_cell_done(cell)
    return [done[c] for c in grid.cells]
