"""Tests of choosing the configuration from a grid, its printout and its figures."""

import pytest

from intentsim.diagrams.prosthesis import hmm_selection as sel


def grid_cell(fs, n, test, train=0.1):
    errors = {"100": test, "75": test, "50": None if test is None else test / 2}
    return {"feature_set": fs, "n_states": n, "n_restarts": 1, "seconds": 1.5,
            "test_error": errors, "train_error": {"100": train, "75": train, "50": train}}


def test_select_configuration_prefers_the_simplest_within_tolerance():
    def cell(fs, n, err):
        return {"feature_set": fs, "n_states": n, "test_error": {"100": err}}

    cells = [cell(1, 2, 0.30), cell(3, 4, 0.185), cell(3, 12, 0.18), cell(1, 4, 0.19),
             cell(4, 1, 0.5)]
    assert sel.select_configuration(cells, 0.01) == cells[1]
    assert sel.select_configuration(cells, 0.0) == cells[2]
    assert sel.select_configuration(cells, 0.2) == cells[0]
    with pytest.raises(ValueError):
        sel.select_configuration([], 0.01)
    with pytest.raises(ValueError, match="warm-up"):
        sel.select_configuration([cell(1, 1, None)], 0.01)


def test_the_printout_says_error_and_accuracy():
    cells = [grid_cell(1, 1, 0.25), grid_cell(3, 2, None)]
    table = sel.format_cells(cells).splitlines()
    assert "test error 100/75/50" in table[0] and "train error 100/75/50" in table[0]
    assert "0.250" in table[1] and "-" in table[2]  # no counted frame: no number
    line = sel.format_selection(cells[0])
    assert line.startswith("selected O(1), N_M = 1, N_B = 1: held-out accuracy")
    assert "100% 0.750" in line and "50% 0.875" in line  # 1 − error
    assert "50% -" in sel.format_selection(grid_cell(2, 1, None))


def test_plot_grid_writes_one_png_per_feature_set(tmp_path):
    cells = [grid_cell(fs, n, 0.3 / n) for fs in (1, 3) for n in (1, 2)]
    paths = sel.plot_grid(cells, tmp_path / "fig", cells[0])
    assert [p.name for p in paths] == ["hmm_grid_O1.png", "hmm_grid_O3.png"]
    assert all(p.stat().st_size > 1000 and p.read_bytes()[:4] == b"\x89PNG" for p in paths)
