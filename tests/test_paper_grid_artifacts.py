"""The paper grid shipped in models/paper_grid: whole, of one dataset and settings, and the
selection and bank beside it are the ones its cells give.

Whether the cells are those of *today's* default dataset is checked where it
matters, bit for bit, by ``train prosthesis-hmm --checkpoint`` itself (a cell of
another fingerprint is refused): not here, where a CPU whose vector maths rounds
otherwise would fail a test of files that are right.
"""

import json
import statistics
from pathlib import Path

import pytest

from intentsim.diagrams.prosthesis.hmm_grid import GRIDS, cell_path
from intentsim.diagrams.prosthesis.hmm_selection import select_configuration
from intentsim.systems.shared.hmm_bank import load_bank

PAPER_GRID = Path(__file__).resolve().parents[1] / "models" / "paper_grid"
CELLS = sorted((PAPER_GRID / "cells").glob("*.json"))


def test_every_shipped_cell_is_a_paper_cell_of_one_dataset():
    assert CELLS, "models/paper_grid/cells is empty"
    grid = GRIDS["paper"]
    fingerprints = set()
    for path in CELLS:
        cell = json.loads(path.read_text())
        fingerprints.add(cell["fingerprint"])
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
    assert len(fingerprints) == 1, "cells of more than one dataset or setting"


def test_the_shipped_grid_is_whole_and_its_selection_and_bank_are_its_own():
    payload = json.loads((PAPER_GRID / "grid.json").read_text())
    cells = payload["cells"]
    assert payload["grid"] == "paper" and payload["cv"] == "item"
    assert sorted((c["feature_set"], c["n_states"]) for c in cells) == sorted(GRIDS["paper"].cells)
    on_disk = {path.name: json.loads(path.read_text()) for path in CELLS}
    assert len(on_disk) == len(cells)
    for cell in cells:
        mine = on_disk[cell_path(Path(), cell["feature_set"], cell["n_states"],
                                 cell["n_restarts"]).name]
        assert mine["folds"] == cell["folds"] and mine["fingerprint"] == cell["fingerprint"]
    bank = load_bank(PAPER_GRID / "prosthesis_hmm_paper.npz")
    training = bank.training
    chosen = select_configuration(cells, training["selection_tolerance"])
    assert chosen == payload["selected"]
    assert training["grid"] == "paper" and training["feature_set"] == chosen["feature_set"]
    assert training["n_states"] == [chosen["n_states"]] * bank.n_classes
    assert training["cv_test_error"] == chosen["test_error"]
    for fs in GRIDS["paper"].feature_sets:
        assert (PAPER_GRID / "figures" / f"hmm_grid_O{fs}.png").is_file()
