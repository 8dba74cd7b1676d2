"""Choosing the prosthesis HMM configuration from a cross-validated grid, and showing the grid.

Selection (:func:`select_configuration`): the smallest N_M whose mean test
error on the 100 % basis is within ``tolerance`` (default 0.01, one
percentage point) of the best cell's; among those, the lowest test error, then
the lowest feature-set number ("among models with similar performance the
simpler one is preferred", section 3). The errors are those of the grid's folds
(``--cv item`` or ``subject``) and warm-up, so the configuration is chosen on
training data only and reported on the held-out folds.

:func:`format_cells` prints the grid (test and train *error* per basis) and
:func:`plot_grid` draws Fig. 6: error vs N_M, one PNG per feature set.
"""

from __future__ import annotations

import math
from pathlib import Path

from intentsim.diagrams.prosthesis import metrics
from intentsim.diagrams.shared.figures import pyplot, save_figure
from intentsim.systems.prosthesis.hmm_features import FEATURE_SETS


def select_configuration(cells: list[dict], tolerance: float = 0.01,
                         basis: str = "100") -> dict:
    """The simplest cell within ``tolerance`` of the best mean test error (module docstring)."""
    if not cells:
        raise ValueError("no grid cells to select from")
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance must be >= 0, got {tolerance!r}")
    scored = [c for c in cells if c["test_error"][basis] is not None]
    if not scored:
        raise ValueError(f"no grid cell has a test error on the {basis}% basis (reaches "
                         "shorter than the warm-up frames?)")
    best = min(c["test_error"][basis] for c in scored)
    near = [c for c in scored if c["test_error"][basis] <= best + tolerance]
    return min(near, key=lambda c: (c["n_states"], c["test_error"][basis], c["feature_set"]))


def _value(x) -> str:
    return f"{x:6.3f}" if x is not None else f"{'-':>6}"


def format_cells(cells: list[dict]) -> str:
    """The grid as a table: mean test and train error on each basis, and seconds per cell."""
    bases = "/".join(metrics.BASES)
    lines = [f"{'set':>4} {'N_M':>4} {'N_B':>4} {'test error ' + bases:>20} "
             f"{'train error ' + bases:>21} {'s':>7}"]
    for c in cells:
        te, tr = c["test_error"], c["train_error"]
        lines.append(
            f"O({c['feature_set']}) {c['n_states']:4d} {c['n_restarts']:4d} "
            + " ".join(_value(te[b]) for b in metrics.BASES) + "  "
            + " ".join(_value(tr[b]) for b in metrics.BASES) + f" {c['seconds']:7.1f}")
    return "\n".join(lines)


def format_selection(chosen: dict) -> str:
    """One line: the chosen configuration and its held-out accuracy (1 − test error)."""
    test = chosen["test_error"]
    return (f"selected O({chosen['feature_set']}), N_M = {chosen['n_states']}, "
            f"N_B = {chosen['n_restarts']}: held-out accuracy "
            + ", ".join(f"{b}% " + ("-" if test[b] is None else f"{1 - test[b]:.3f}")
                        for b in metrics.BASES))


def plot_grid(cells: list[dict], directory: Path, selected: dict | None = None) -> list[Path]:
    """Fig. 6: train and test error vs N_M on the three bases, one PNG per feature set."""
    plt = pyplot()
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    colours = dict(zip(metrics.BASES, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for fs in sorted({c["feature_set"] for c in cells}):
        mine = sorted((c for c in cells if c["feature_set"] == fs), key=lambda c: c["n_states"])
        n = [c["n_states"] for c in mine]
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for basis, colour in colours.items():
            ax.plot(n, [c["test_error"][basis] for c in mine], "-o", color=colour, ms=3,
                    label=f"test {basis}%")
            ax.plot(n, [c["train_error"][basis] for c in mine], "--", color=colour,
                    label=f"train {basis}%")
        if selected is not None and selected["feature_set"] == fs:
            ax.axvline(selected["n_states"], color="k", lw=0.8, ls=":", label="selected")
        ax.set_xlabel("number of Markov states $N_M$")
        ax.set_ylabel("classification error")
        ax.set_title(f"Feature set O({fs}): {FEATURE_SETS[fs]}", fontsize=9)
        ax.set_ylim(0, max(0.8, ax.get_ylim()[1]))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        written.append(save_figure(fig, directory / f"hmm_grid_O{fs}.png"))
    return written
