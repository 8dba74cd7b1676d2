"""Re-check the particle filter's two tuned defaults (Σ_r, the t_a cap) on held-out subjects.

The shipped defaults were chosen by looking at results (subjects 0-4 of the
paper-protocol dataset, confirmed on 5-9; see ``ParticleFilterParams``). This
script asks how much of that is optimism: for every leave-one-subject-out fold
it picks, on the nine training subjects only, the grid point with the best
100 %-basis accuracy (ties: lower t_a nRMSE), scores it on the held-out
subject, and pools the held-out scores. Beside it: the shipped defaults, scored
on every reach (nothing is fitted to a fold for them), and the grid's best
point in hindsight (tuned on the test data: the optimistic bound).

    python examples/pf_tuning_heldout.py [--dataset D.npz] [--jobs 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import numpy as np

from intentsim.diagrams.prosthesis import evaluation
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.shared import compute
from intentsim.diagrams.shared.folds import make_folds
from intentsim.systems.prosthesis.reach_dataset import load_reach_dataset

REGION_STDS = (0.04, 0.08, 0.12)  # Σ_r [m]; shipped 0.08
CAPS = (3.0, 3.5, 5.0)  # t_a cap [s]; shipped 3.5
WARMUP = 25


def grid_runs(dataset, jobs: int) -> dict[tuple[float, float], list[dict]]:
    runs = {}
    with compute.Engine(jobs) as engine:
        for sigma, cap in itertools.product(REGION_STDS, CAPS):
            estimator = dataclasses.replace(ps.ParticleFilter(), trajectory_std=[sigma, sigma],
                                            max_time_to_arrive=cap)
            scenario = ps.ProsthesisScenario(estimator=estimator)
            runs[sigma, cap] = evaluation.run_reaches(scenario, dataset,
                                                      range(dataset.num_reaches), engine)
            print(f"  ran Σ_r {sigma:.2f} m, cap {cap:.1f} s", flush=True)
    return runs


def score(runs, dataset, reaches) -> tuple[float, float]:
    chosen = [runs[r] for r in reaches]
    table = evaluation.score_runs(chosen, dataset, skip=WARMUP, has_tta=True)
    return table["accuracy"]["100"], table["tta_nrmse"]["100"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", help="reach dataset (default: the protocol, seed 0)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    dataset = (load_reach_dataset(args.dataset) if args.dataset else
               generate_prosthesis_dataset(seed=0))
    print(f"{len(REGION_STDS) * len(CAPS)} configurations x {dataset.num_reaches} reaches")
    runs = grid_runs(dataset, args.jobs)
    everything = np.arange(dataset.num_reaches)
    folds = make_folds("subject", dataset.label, dataset.subject, 10**6, 0,
                       dataset.scene.num_items)
    held_out_runs, picks = [], []
    for test in folds:
        train = np.setdiff1d(everything, test)
        best = max(runs, key=lambda key: (score(runs[key], dataset, train)[0],
                                          -score(runs[key], dataset, train)[1]))
        picks.append(best)
        held_out_runs += [runs[best][r] for r in test]
    held_out_runs.sort(key=lambda run: run["reach"])
    pooled = evaluation.score_runs(held_out_runs, dataset, skip=WARMUP, has_tta=True)
    shipped = score(runs[0.08, 3.5], dataset, everything)
    hindsight = max(runs, key=lambda key: score(runs[key], dataset, everything))
    print(f"\nleave-one-subject-out, first {WARMUP} frames excluded, 100 % basis:")
    print(f"  shipped defaults (Σ_r 0.08, cap 3.5):      accuracy {shipped[0]:.3f}, "
          f"t_a nRMSE {shipped[1]:.3f}")
    print(f"  tuned on the training subjects of each fold: accuracy "
          f"{pooled['accuracy']['100']:.3f}, t_a nRMSE {pooled['tta_nrmse']['100']:.3f}")
    best = score(runs[hindsight], dataset, everything)
    print(f"  best grid point in hindsight {hindsight}:  accuracy {best[0]:.3f}, "
          f"t_a nRMSE {best[1]:.3f}")
    counts = {key: picks.count(key) for key in sorted(set(picks))}
    print("  picked per fold: " + ", ".join(f"{k}: {n}" for k, n in counts.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
