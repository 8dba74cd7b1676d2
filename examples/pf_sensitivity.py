"""How sensitive is the particle filter to its inputs and hyper-parameters?

Runs the paper's evaluation protocol (Sharif et al., section 3: accuracy and
time-to-arrive nRMSE on the 100 %, 75 % and 50 % bases, first T+Q = 25 frames
excluded) for a few named variants of the pipeline, on the same simulated
reaches, and prints one table:

* ``paper``: the defaults (moving average of 10, T = 20, the shipped PF settings);
* ``no-prefilter``, ``savitzky-golay``: other prefilters (less lag, more noise);
* ``T10``: curve fits over 10 points instead of 20 (less lag);
* ``ideal``: the same reaches seen by an ideal tracker (no latency, noise,
  calibration bias or dropouts) -- a diagnostic of how much the sensor costs;
  the dataset itself is never made easier for the default run.

Run:  python examples/pf_sensitivity.py [--reaches 160] [--variants paper,T10] [--jobs 2]
"""

import argparse
import dataclasses
import time

import numpy as np

from intentsim.diagrams.prosthesis import evaluation
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.shared import compute
from intentsim.systems.prosthesis.reach_dataset import validate
from intentsim.systems.prosthesis.tracker_model import TrackerParams

#: An ideal tracker: the true palm, every frame, at once.
IDEAL_TRACKER = TrackerParams(latency=0.0, bias_scatter=0.0, noise_std=[0.0, 0.0, 0.0],
                              max_speed=1e3, drop_probability=0.0)

#: name -> (prefilter, ParticleFilter overrides, use the ideal tracker)
VARIANTS = {
    "paper": (ps.MovingAverage(window=10), {}, False),
    "no-prefilter": (ps.NoPrefilter(), {}, False),
    "savitzky-golay": (ps.SavitzkyGolay(window=10, order=2), {}, False),
    "T10": (ps.MovingAverage(window=10), {"fit_points": 10}, False),
    "ideal": (ps.MovingAverage(window=10), {}, True),
}


def first_reaches(dataset, count: int):
    """The dataset cut to its first ``count`` reaches (spread over subjects by the protocol)."""
    if count >= dataset.num_reaches:
        return dataset
    arrays = dataset.arrays()
    end = int(dataset.offsets[count])
    cut = {name: arrays[name][:end] for name in ("t", "z", "true_position")}
    cut.update(offsets=dataset.offsets[:count + 1], label=dataset.label[:count],
               subject=dataset.subject[:count], t_arrive=dataset.t_arrive[:count],
               scene=arrays["scene"])
    return validate(cut, "<first reaches>")


def protocol_dataset(reaches: int, seed: int, ideal: bool):
    """The paper's protocol (10 subjects x 16 reaches), or fewer subjects for a short run."""
    subjects = min(10, max(1, -(-reaches // 16)))
    dataset = generate_prosthesis_dataset(num_subjects=subjects, seed=seed,
                                          tracker=IDEAL_TRACKER if ideal else None)
    return first_reaches(dataset, reaches)


def evaluate_variant(name: str, reaches: int, seed: int, jobs: int) -> dict:
    prefilter, overrides, ideal = VARIANTS[name]
    dataset = protocol_dataset(reaches, seed, ideal)
    estimator = dataclasses.replace(ps.ParticleFilter(), **overrides)
    scenario = ps.ProsthesisScenario(prefilter=prefilter, estimator=estimator)
    with compute.Engine(jobs) as engine:
        table, _ = evaluation.evaluate(
            evaluation.EvaluationRequest("pf", dataset, scenario, baselines=()), engine)
    return table


def format_row(name: str, table: dict) -> str:
    cells = [table["accuracy"][b] for b in ("100", "75", "50")]
    cells += [table["tta_nrmse"][b] for b in ("100", "75", "50")]
    return f"{name:<16}" + "".join(
        f"{v:>8.3f}" if v is not None and np.isfinite(v) else f"{'-':>8}" for v in cells)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reaches", type=int, default=160,
                        help="reaches of the protocol to run (160 = the paper's)")
    parser.add_argument("--variants", default=",".join(VARIANTS),
                        help=f"comma-separated subset of {', '.join(VARIANTS)}")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (0)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    args = parser.parse_args(argv)
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown or not names:
        parser.error(f"unknown variants {unknown}; choose from {', '.join(VARIANTS)}")
    if args.reaches < 1 or args.jobs < 1:
        parser.error("--reaches and --jobs must be >= 1")

    start = time.perf_counter()
    print(f"PF on {args.reaches} reaches (seed {args.seed}); first 25 frames excluded")
    print(f"{'variant':<16}{'acc100':>8}{'acc75':>8}{'acc50':>8}"
          f"{'err100':>8}{'err75':>8}{'err50':>8}")
    for name in names:
        print(format_row(name, evaluate_variant(name, args.reaches, args.seed, args.jobs)),
              flush=True)
    print(f"(acc: accuracy, err: time-to-arrive nRMSE; {time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
