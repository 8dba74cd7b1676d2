"""Tests of the checkpointed training grid: cells, fingerprints, resuming, workers, Dask."""

import os
import signal

import numpy as np
import pytest
from test_prosthesis_hmm_fit import FAST, default_scene, synthetic_data, synthetic_reaches

from intentsim.diagrams.prosthesis import hmm_grid as gr
from intentsim.diagrams.prosthesis.hmm_cv import ReachData
from intentsim.diagrams.prosthesis.hmm_fit import TrainingOptions
from intentsim.diagrams.prosthesis.hmm_selection import select_configuration

TINY = gr.GridSpec("tiny", (1, 3), (1, 2), 1)


def strip_time(cells):
    return [{k: v for k, v in c.items() if k != "seconds"} for c in cells]


@pytest.fixture(scope="module")
def data():
    return synthetic_data(default_scene())


@pytest.fixture(scope="module")
def uninterrupted(data, tmp_path_factory):
    directory = tmp_path_factory.mktemp("full")
    cells = gr.run_grid(data, TINY, checkpoint=directory, n_folds=3, options=FAST,
                        warmup=5, progress=False)
    return cells, directory


def test_fingerprint_covers_the_settings(data):
    default = gr.fingerprint(data, 0, 5, TrainingOptions(), 25)
    assert gr.fingerprint(data, 0, 5, TrainingOptions(scaler="class"), 25) == default
    assert gr.fingerprint(data, 0, 5, TrainingOptions(scaler="pooled"), 25) != default
    # Item folds and warm-up 25 keep the key cells had before the cv option existed.
    assert gr.fingerprint(data, 0, 5, TrainingOptions(), 25, cv="item") == default
    assert gr.fingerprint(data, 0, 5, TrainingOptions(), 5) != default
    subject = gr.fingerprint(data, 0, 5, TrainingOptions(), 25, cv="subject")
    assert subject != default
    moved = type(data)(data.t, data.z, data.labels, (data.subjects + 1) % 3, data.scene,
                       data.fingerprint)
    assert gr.fingerprint(moved, 0, 5, TrainingOptions(), 25, cv="subject") != subject
    assert gr.fingerprint(moved, 0, 5, TrainingOptions(), 25) == default


def test_only_o5_cells_are_keyed_by_the_forgetting():
    """gamma scores O(5) only: the paper's four sets keep their key (models/paper_grid stays
    valid), an O(5) cell's key holds gamma and its features' version."""
    key = "0" * 64
    options, other = TrainingOptions(), TrainingOptions(forgetting=0.9)
    for fs in (1, 2, 3, 4):
        assert gr.cell_fingerprint(key, fs, options) == gr.cell_fingerprint(key, fs, other) \
            == key
    o5 = gr.cell_fingerprint(key, 5, options)
    assert o5 != key and o5 != gr.cell_fingerprint(key, 5, other)
    assert o5 == gr.cell_fingerprint(key, 5, TrainingOptions())
    with pytest.raises(ValueError, match="forgetting"):
        TrainingOptions(forgetting=0.0)


def test_grid_cells_and_checkpoint_files(uninterrupted):
    cells, directory = uninterrupted
    assert [(c["feature_set"], c["n_states"]) for c in cells] == TINY.cells
    assert sorted(p.name for p in directory.iterdir()) == [
        "O1_N01_B01.json", "O1_N02_B01.json", "O3_N01_B01.json", "O3_N02_B01.json"]
    for c in cells:
        assert len(c["folds"]) == 3
        for split in ("train_error", "test_error"):
            assert set(c[split]) == {"100", "75", "50"}
            assert all(0.0 <= v <= 1.0 for v in c[split].values())


def test_interrupted_grid_resumes_to_the_same_result(data, uninterrupted, tmp_path):
    cells, _ = uninterrupted
    finished = []

    def stop_after_two(cell):
        finished.append(cell)
        if len(finished) == 2:
            raise KeyboardInterrupt("simulated interruption")

    with pytest.raises(KeyboardInterrupt):
        gr.run_grid(data, TINY, checkpoint=tmp_path, n_folds=3, options=FAST, warmup=5,
                    progress=False, on_cell_done=stop_after_two)
    assert len(list(tmp_path.glob("*.json"))) == 2
    recomputed = []
    resumed = gr.run_grid(data, TINY, checkpoint=tmp_path, n_folds=3, options=FAST, warmup=5,
                          progress=False, on_cell_done=recomputed.append)
    assert len(recomputed) == 2  # only the missing cells ran
    assert strip_time(resumed) == strip_time(cells)
    # Another seed, warm-up or cv mode is another experiment: its cells may not be mixed in.
    for other in ({"seed": 1}, {"warmup": 6}, {"cv": "subject"}):
        settings = {"warmup": 5, **other}
        with pytest.raises(ValueError, match="another dataset or other settings"):
            gr.run_grid(data, TINY, checkpoint=tmp_path, n_folds=3, options=FAST,
                        progress=False, **settings)
    with pytest.raises(ValueError, match="cv must be one of"):
        gr.run_grid(data, TINY, checkpoint=tmp_path, n_folds=3, cv="day", progress=False)
    (tmp_path / "O1_N01_B01.json").write_text("{broken")
    with pytest.raises(ValueError, match="O1_N01_B01.json: unreadable"):
        gr.run_grid(data, TINY, checkpoint=tmp_path, n_folds=3, options=FAST, warmup=5,
                    progress=False)


@pytest.mark.parametrize("backend", ["loky", "multiprocessing"])
def test_grid_results_do_not_depend_on_workers(data, uninterrupted, backend):
    from joblib import parallel_config

    cells, _ = uninterrupted
    with parallel_config(backend=backend):  # multiprocessing has no result generator
        parallel = gr.run_grid(data, TINY, jobs=2, n_folds=3, options=FAST, warmup=5,
                               progress=False)
    assert strip_time(parallel) == strip_time(cells)


def test_paper_grid_matches_section_3():
    paper = gr.GRIDS["paper"]
    assert paper.feature_sets == (1, 2, 3, 4)
    assert paper.n_states == tuple(range(1, 43)) and paper.n_restarts == 15


# ---------------------------------------------------------------- on a Dask cluster

#: The issue's small grid: 2 feature sets x N_M {1, 2} x N_B 2, 3 folds, 40 reaches.
SMALL = gr.GridSpec("small", (1, 3), (1, 2), 2)
SMALL_SETTINGS = {"n_folds": 3, "options": FAST, "warmup": 5, "progress": False}


@pytest.fixture(scope="module")
def data40():
    scene = default_scene()
    t, z, labels = synthetic_reaches(scene, per_item=10)
    return ReachData(t, z, labels, np.arange(len(labels)) % 3, scene, "synthetic-40")


@pytest.fixture(scope="module")
def joblib_cells(data40):
    return gr.run_grid(data40, SMALL, jobs=2, **SMALL_SETTINGS)  # loky


@pytest.fixture
def client():
    """A 2-worker LocalCluster (1 thread each) per test: never two clusters alive in one
    process (see tests/test_compute.py's fixture)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


def assert_same_grid(cells, reference):
    """Same cells, same selection, every fold error equal to 1e-12."""
    assert [(c["feature_set"], c["n_states"]) for c in cells] == SMALL.cells
    def chosen(c):
        return {k: select_configuration(c)[k] for k in ("feature_set", "n_states", "n_restarts")}

    assert chosen(cells) == chosen(reference)
    for got, want in zip(cells, reference, strict=True):
        assert len(got["folds"]) == len(want["folds"]) == 3
        for fold_got, fold_want in zip(got["folds"], want["folds"], strict=True):
            for split in ("train", "test"):
                for basis, value in fold_want[split].items():
                    assert fold_got[split][basis] == pytest.approx(value, abs=1e-12)
    assert strip_time(cells) == strip_time(reference)


def test_grid_on_a_cluster_equals_the_joblib_grid(data40, joblib_cells, client, tmp_path):
    cells = gr.run_grid(data40, SMALL, cluster=client, checkpoint=tmp_path, **SMALL_SETTINGS)
    assert_same_grid(cells, joblib_cells)
    # Every cell was written (by the worker that computed it) to the shared directory.
    assert len(list(tmp_path.glob("O*_N*_B02.json"))) == len(SMALL.cells)
    assert not list(tmp_path.glob("*.tmp"))


def test_a_worker_killed_mid_cell_is_rescheduled(data40, joblib_cells, client, tmp_path):
    pids = client.run(os.getpid)
    killed = []

    def kill_a_busy_worker(cell):
        if killed:
            return
        busy = [worker for worker, keys in client.processing().items() if keys]
        assert busy, "no cell running when the first one finished"
        os.kill(pids[busy[0]], signal.SIGKILL)
        killed.append(busy[0])

    cells = gr.run_grid(data40, SMALL, cluster=client, checkpoint=tmp_path,
                        on_cell_done=kill_a_busy_worker, **SMALL_SETTINGS)
    assert killed
    assert_same_grid(cells, joblib_cells)
    assert len(list(tmp_path.glob("*.json"))) == len(SMALL.cells)
    client.wait_for_workers(2, timeout=120)  # the nanny restarts the killed worker
    assert set(client.run(os.getpid).values()) != set(pids.values())


def test_an_interrupted_client_resumes_from_the_checkpoints(data40, joblib_cells, tmp_path):
    from intentsim.diagrams.shared.compute import Engine

    def interrupt(cell):
        raise KeyboardInterrupt("simulated Ctrl-C")

    # The client's own LocalCluster, closed (workers stopped) by the interruption.
    with pytest.raises(KeyboardInterrupt), Engine(cluster="local:2", dashboard="127.0.0.1:0",
                                                  log=lambda _: None) as engine:
        gr.run_grid(data40, SMALL, cluster=engine, checkpoint=tmp_path, on_cell_done=interrupt,
                    **SMALL_SETTINGS)
    finished = {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.json")}
    # The first cell; cells running when it arrived may have finished too.
    assert 1 <= len(finished) < len(SMALL.cells)
    recomputed = []
    with Engine(cluster="local:2", dashboard=None, log=lambda _: None) as engine:
        cells = gr.run_grid(data40, SMALL, cluster=engine, checkpoint=tmp_path,
                            on_cell_done=recomputed.append, **SMALL_SETTINGS)
    assert len(recomputed) == len(SMALL.cells) - len(finished)
    assert not {gr.cell_path(tmp_path, c["feature_set"], c["n_states"], 2).name
                for c in recomputed} & set(finished)
    # Finished cells were read, not rewritten.
    assert {p: (tmp_path / p).stat().st_mtime_ns for p in finished} == finished
    assert_same_grid(cells, joblib_cells)
