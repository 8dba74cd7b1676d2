"""The prosthesis paper's bench cases (:mod:`intentsim.diagrams.shared.bench` runs them):

1. particle-filter time step at the paper's M = 100, N = 10, and its headroom
   on the 33 ms camera frame; cost per particle-iteration at M = 1k, 10k, 100k;
   the plane-free filter's (pf3d) step at M = 100, N = 10 on the six-object
   surround scene (target <= 1 ms); the grasp controller's minimum-jerk fit of a
   90-frame palm window (the default timing, run on every frame inside the gate);
2. online HMM scoring: one incremental forward step of the 4-class bank against
   hmmlearn's ``score`` of the whole prefix, at lengths 100, 1,000, 10,000;
3. the real-time factor of one reach of the prosthesis diagram (PF), headless
   and while recording Meshcat;
4. the paper protocol end to end: ``evaluate prosthesis --estimator pf`` on the
   160 reaches with 1 and 2 worker processes;
5. HMM grid cells per second on a Dask LocalCluster of 1 and 2 workers, on a
   fixed small grid (:data:`BENCH_GRID`, after the workers have imported
   what a cell needs), and their ratio (skipped without the ``dask`` extra).
"""

import importlib
import statistics
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram, simulate_prosthesis
from intentsim.diagrams.prosthesis.evaluation import EvaluationRequest, evaluate
from intentsim.diagrams.prosthesis.hmm_cv import ReachData
from intentsim.diagrams.prosthesis.hmm_grid import GridSpec, run_grid
from intentsim.diagrams.shared import compute
from intentsim.diagrams.shared.bench import Case, median_time
from intentsim.diagrams.shared.meshcat_playback import make_meshcat, start_recording
from intentsim.models import model_path
from intentsim.systems.prosthesis import fir_prefilter_core as fir
from intentsim.systems.prosthesis import grasp_controller_core as controller_core
from intentsim.systems.prosthesis import item_hmm_bank as hb
from intentsim.systems.prosthesis.hmm_features import batch_features
from intentsim.systems.prosthesis.particle_filter_3d_core import (
    Filter3DCore,
    ParticleFilter3DParams,
)
from intentsim.systems.prosthesis.particle_filter_core import (
    IntentFilterCore,
    ParticleFilterParams,
)


def _reach(seed: int = 0):
    dataset = generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=4, seed=seed)
    return dataset


def bench_particle_filter(quick: bool) -> dict:
    """Per-step time of the pure filter core on a recorded reach (moving-averaged)."""
    dataset = _reach()
    t, z = dataset.reach(1)
    # The moving average the diagram applies, so the cues see what they see in a run.
    smoothed, buffer, count = [], np.zeros((10, 3)), 0
    for zk in z:
        if np.all(np.isfinite(zk)):
            buffer, count = fir.push(buffer, count, zk)
        smoothed.append(fir.filter_output(buffer, count, "moving_average") if count else zk)
    smoothed = np.array(smoothed)

    def step_times(num_particles: int, first: int, steps: int) -> float:
        params = ParticleFilterParams(num_particles=num_particles)
        core = IntentFilterCore(dataset.scene, params)
        state = core.initial_state(seed=0)
        for k in range(first):  # into the regime where every cue is active
            state = core.step(state, float(t[k]), smoothed[k], True)
        samples = []
        for k in range(first, first + steps):
            start = time.perf_counter()
            state = core.step(state, float(t[k]), smoothed[k], True)
            samples.append(time.perf_counter() - start)
        return statistics.median(samples), params.iterations

    frame = 1.0 / 30.0
    step_100, _ = step_times(100, 26, min(len(t) - 26, 30 if quick else 60))
    per_particle = {}
    for m in (1000, 10000, 100000):
        steps = 3 if quick or m == 100000 else 8
        seconds, iterations = step_times(m, 26, steps)
        per_particle[str(m)] = seconds / (m * iterations) * 1e6
    return {"pf_step_ms": step_100 * 1e3, "pf_frame_headroom": frame / step_100,
            "pf_us_per_particle_iteration": per_particle}


def bench_particle_filter_3d(quick: bool) -> dict:
    """Per-step time of the plane-free filter core (M = 100, N = 10, K = 6) on recorded
    surround-world reaches, raw tracker output as pf3d reads it; every step is timed
    from the first frame on (its warm-up steps cost the same: the cues run from T frames)."""
    dataset = generate_prosthesis_dataset(world="surround", num_subjects=1,
                                          reaches_per_subject=6, seed=0)
    params = ParticleFilter3DParams(num_particles=100, iterations=10)
    core = Filter3DCore(dataset.scene, params)
    samples = []
    for r in range(dataset.num_reaches if not quick else 2):
        t, z = dataset.reach(r)
        state = core.initial_state(seed=r)
        for k in range(len(t)):
            valid = bool(np.all(np.isfinite(z[k])))
            start = time.perf_counter()
            state = core.step(state, float(t[k]), z[k], valid)
            if k >= params.fit_points:  # the regime where every cue is active
                samples.append(time.perf_counter() - start)
    step = statistics.median(samples)
    return {"pf3d_step_ms": step * 1e3, "pf3d_frame_headroom": (1.0 / 30.0) / step,
            "pf3d_num_items": int(dataset.scene.num_items)}


def bench_grasp_fit(quick: bool) -> dict:
    """Per-frame time of the grasp controller's minimum-jerk fit over the default window
    of measured palms, on the frames of the reach's last second (where the approach
    gate lets it run), toward the intended item."""
    dataset = _reach()
    window = controller_core.GraspControllerParams().fit_window
    samples = []
    for r in range(dataset.num_reaches if not quick else 1):
        t, z = dataset.reach(r)
        target = dataset.scene.item_positions[int(dataset.label[r])]
        for k in np.flatnonzero(dataset.t_arrive[r] - t <= 1.0):
            palms = z[max(0, k - window + 1):k + 1]
            start = time.perf_counter()
            controller_core.minimum_jerk_time_to_arrive(palms, target, t[1] - t[0])
            samples.append(time.perf_counter() - start)
    step = statistics.median(samples)
    return {"grasp_fit_ms": step * 1e3, "grasp_fit_frame_headroom": (1.0 / 30.0) / step,
            "grasp_fit_window": int(window)}


def bench_hmm(quick: bool) -> dict:
    """Incremental forward step vs hmmlearn rescoring of the prefix (4-class bank)."""
    bank = hb.load_item_bank(model_path("prosthesis_hmm.npz"))
    dataset = _reach()
    z = np.concatenate([dataset.z[np.isfinite(dataset.z).all(axis=1)]] * 40)
    items = bank.item_positions
    feats = batch_features(z, items, bank.feature_set, bank.moving_average_window)
    models = [bank.to_hmmlearn(k) for k in range(bank.n_classes)]
    repeats = 3 if quick else 7
    result = {}
    for length in (100, 1000, 10000):
        state = hb.initial_online_state(bank)
        for zk in z[:length]:
            state = hb.prosthesis_step(bank, items, state, zk)
        z_next = z[length]
        ours = median_time(lambda s=state, zn=z_next: hb.prosthesis_step(bank, items, s, zn),
                           repeats * 20)
        prefixes = [bank.scale(k, feats[k][:length + 1]) for k in range(bank.n_classes)]
        theirs = median_time(lambda p=prefixes: [m.score(x) for m, x in
                                                 zip(models, p, strict=True)], repeats)
        result[str(length)] = {"online_step_us": ours * 1e6, "rescore_prefix_ms": theirs * 1e3,
                               "speedup": theirs / ours}
    return {"hmm_online": result,
            "hmm_online_speedup": {k: v["speedup"] for k, v in result.items()},
            "hmm_bank": {"feature_set": bank.feature_set,
                         "n_states": [int(n) for n in bank.n_states]}}


def bench_prosthesis_rtf(quick: bool, recording: bool) -> float:
    meshcat = None
    if recording:
        meshcat = make_meshcat(port=0)
    built = build_prosthesis_diagram(ps.ProsthesisScenario(), meshcat=meshcat)

    def once():
        if meshcat is not None:
            start_recording(meshcat)
        simulate_prosthesis(built, simulator=Simulator(built.diagram))

    seconds = median_time(once, 3 if quick else 7)
    return built.end_time / seconds


def bench_eval160(quick: bool) -> dict:
    dataset = generate_prosthesis_dataset(seed=0)
    out = {}
    for workers in (1, 2):
        start = time.perf_counter()
        with compute.Engine(workers) as engine:
            evaluate(EvaluationRequest("pf", dataset, baselines=()), engine)
        out[str(workers)] = time.perf_counter() - start
    return out


#: The fixed grid of ``grid_cells_per_s``: 8 cells of similar cost (3 folds, N_B 1) on
#: 40 simulated reaches (5 subjects x 8), so 2 workers can share them evenly.
BENCH_GRID = GridSpec("bench", (1, 2, 3, 4), (2, 4), 1)
#: Modules a grid cell imports, loaded on every worker before the clock starts.
CELL_MODULES = ("hmmlearn.hmm", "sklearn.cluster",
                "intentsim.diagrams.prosthesis.hmm_grid")


def _import_all(names) -> None:
    for name in names:
        importlib.import_module(name)


def bench_grid_cluster(quick: bool) -> dict:
    """HMM grid cells per second on a LocalCluster of 1 and 2 workers (``quick``: same)."""
    try:
        compute.require_dask()
    except ValueError as e:
        return {"grid_cells_per_s": None, "grid_cluster_skipped": str(e)}
    data = ReachData.from_dataset(generate_prosthesis_dataset(num_subjects=5,
                                                              reaches_per_subject=8, seed=0))
    rates = {}
    for workers in (1, 2):
        with compute.Engine(cluster=f"local:{workers}", dashboard=None,
                            log=lambda _: None) as engine:
            engine.client.run(_import_all, CELL_MODULES)
            start = time.perf_counter()
            run_grid(data, BENCH_GRID, cluster=engine, n_folds=3, progress=False)
            rates[str(workers)] = len(BENCH_GRID.cells) / (time.perf_counter() - start)
    return {"grid_cells_per_s": rates, "grid_cluster_speedup": rates["2"] / rates["1"]}


def bench_prosthesis_rtfs(quick: bool) -> dict:
    return {"rtf_prosthesis": bench_prosthesis_rtf(quick, recording=False),
            "rtf_prosthesis_recording": bench_prosthesis_rtf(quick, recording=True)}


def bench_eval160_wall(quick: bool) -> dict:
    return {"eval160_wall_s": bench_eval160(quick)}


CASES: tuple[Case, ...] = (
    ("particle filter", bench_particle_filter),
    ("plane-free particle filter", bench_particle_filter_3d),
    ("grasp controller's minimum-jerk fit", bench_grasp_fit),
    ("online HMM", bench_hmm),
    ("prosthesis real-time factors", bench_prosthesis_rtfs),
    ("paper protocol (160 reaches) with 1 and 2 workers", bench_eval160_wall),
    ("HMM grid cells on a LocalCluster of 1 and 2 workers", bench_grid_cluster),
)


def rows(r: dict) -> list[tuple[str, str, str]]:
    """The table's rows of this paper's cases."""
    rows = []
    rows.append(("PF step, M=100 N=10", f"{r['pf_step_ms']:.3f} ms",
                 f"{r['pf_frame_headroom']:.0f}x headroom on a 33 ms frame"))
    for m, us in r["pf_us_per_particle_iteration"].items():
        rows.append((f"PF per particle-iteration, M={int(m):,}", f"{us:.3f} us", ""))
    if "pf3d_step_ms" in r:  # results of a run before pf3d existed lack it
        rows.append((f"pf3d step, M=100 N=10 K={r['pf3d_num_items']}",
                     f"{r['pf3d_step_ms']:.3f} ms",
                     f"{r['pf3d_frame_headroom']:.0f}x headroom on a 33 ms frame"))
    if "grasp_fit_ms" in r:  # results of a run before the fit existed lack it
        rows.append((f"grasp minimum-jerk fit, {r['grasp_fit_window']} frames",
                     f"{r['grasp_fit_ms']:.3f} ms",
                     f"{r['grasp_fit_frame_headroom']:.0f}x headroom on a 33 ms frame"))
    for n, v in r["hmm_online"].items():
        rows.append((f"HMM online step vs rescoring, length {int(n):,}",
                     f"{v['online_step_us']:.1f} us vs {v['rescore_prefix_ms']:.2f} ms",
                     f"{v['speedup']:.0f}x"))
    for key, label in [("rtf_prosthesis", "prosthesis diagram, one reach"),
                       ("rtf_prosthesis_recording", "prosthesis diagram + Meshcat recording")]:
        rows.append((label, "", f"{r[key]:.1f}x real time"))
    e = r["eval160_wall_s"]
    rows.append(("evaluate PF, 160 reaches", f"{e['1']:.1f} s (1) / {e['2']:.1f} s (2)",
                 f"{e['1'] / e['2']:.2f}x with 2 workers"))
    if "grid_cells_per_s" in r:
        label = f"HMM grid, {len(BENCH_GRID.cells)} cells, Dask LocalCluster"
        g = r["grid_cells_per_s"]
        if g is None:
            rows.append((label, "skipped", r.get("grid_cluster_skipped", "")))
        else:
            rows.append((label, f"{g['1']:.2f} / {g['2']:.2f} cells/s (1 / 2 workers)",
                         f"{r['grid_cluster_speedup']:.2f}x with 2 workers"))
    return rows
