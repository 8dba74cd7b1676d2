"""The paper grid shipped in models/paper_grid is the grid of today's default dataset.

A change to the simulated world, the folds or the training options changes the
cells' fingerprint: this test then fails, and the shipped Fig. 6 must be rerun
(models/paper_grid/README.md says how) rather than left describing another world.
"""

import json
import statistics
from pathlib import Path

import pytest

from intentsim.diagrams.experiments.prosthesis_dataset import generate_prosthesis_dataset
from intentsim.diagrams.experiments.prosthesis_hmm_cv import ReachData
from intentsim.diagrams.experiments.prosthesis_hmm_fit import DEFAULT_OPTIONS
from intentsim.diagrams.experiments.prosthesis_hmm_grid import GRIDS, cell_path, fingerprint
from intentsim.diagrams.experiments.prosthesis_hmm_scoring import DEFAULT_WARMUP

PAPER_GRID = Path(__file__).resolve().parents[1] / "models" / "paper_grid"
CELLS = sorted((PAPER_GRID / "cells").glob("*.json"))


@pytest.fixture(scope="module")
def expected_fingerprint(scene):
    data = ReachData.from_dataset(generate_prosthesis_dataset(scene, seed=0))
    return fingerprint(data, seed=0, n_folds=5, options=DEFAULT_OPTIONS, warmup=DEFAULT_WARMUP)


def test_every_shipped_cell_is_a_paper_cell_of_todays_dataset(expected_fingerprint):
    assert CELLS, "models/paper_grid/cells is empty"
    grid = GRIDS["paper"]
    for path in CELLS:
        cell = json.loads(path.read_text())
        assert cell["fingerprint"] == expected_fingerprint, f"{path.name} is from another world"
        assert (cell["feature_set"], cell["n_states"]) in grid.cells
        assert cell["n_restarts"] == grid.n_restarts
        assert path == cell_path(path.parent, cell["feature_set"], cell["n_states"],
                                 cell["n_restarts"])
        assert len(cell["folds"]) == 5
        for split in ("train", "test"):
            for basis, mean in cell[f"{split}_error"].items():
                folds = [f[split][basis] for f in cell["folds"]]
                assert all(0.0 <= e <= 1.0 for e in folds)
                assert mean == pytest.approx(statistics.fmean(folds), abs=1e-12)
