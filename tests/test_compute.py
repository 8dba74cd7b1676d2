"""Tests of the execution engine: joblib and Dask maps, progress, errors, the CLI flags."""

import argparse
import json
import math
import operator
import subprocess
import sys
import time

import pytest

from intentsim.diagrams.commands import cli
from intentsim.diagrams.shared import compute

distributed = pytest.importorskip("distributed")


@pytest.fixture
def client():
    """A 2-worker LocalCluster per test (no dashboard: nothing to look at). Not one for
    the module: with a second cluster or Client alive in the process (the tests that
    start their own), distributed 2026.11 races in its comms and now and then never
    delivers a finished task (about 1 module run in 15 hung or failed here)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


ITEMS = [(i, 3) for i in range(11)]
EXPECTED = [pow(i, 3) for i in range(11)]


def test_cluster_spec():
    assert compute.ClusterSpec.parse("local:3") == compute.ClusterSpec(local=3)
    assert compute.ClusterSpec.parse(" tcp://10.0.0.1:8786 ").address == "tcp://10.0.0.1:8786"
    for bad in ("local:0", "local:x", "local", "", "  "):
        with pytest.raises(ValueError, match="--cluster"):
            compute.ClusterSpec.parse(bad)


@pytest.mark.parametrize("jobs", [1, 2])
def test_local_map_keeps_the_order(jobs):
    with compute.Engine(jobs) as engine:
        assert not engine.distributed and engine.workers == jobs
        assert engine.map(pow, ITEMS, chunk=3) == EXPECTED
        assert sorted(engine.imap_unordered(operator.mul, [(i,) for i in range(5)],
                                            shared=(7,))) == [0, 7, 14, 21, 28]
        assert engine.map(pow, []) == []


def test_cluster_map_equals_the_local_one(client, capsys):
    engine = compute.Engine(cluster=client)
    with engine:
        assert engine.distributed and engine.workers == 2
        assert engine.map(pow, ITEMS, chunk=2, progress=True, desc="powers") == EXPECTED
        assert list(engine.imap(operator.mul, [(i,) for i in range(6)], shared=(2,))) == [
            0, 2, 4, 6, 8, 10]
        assert "dask" in engine.describe()
    assert client.status == "running"  # a client the engine was given is left open
    err = capsys.readouterr().err
    assert "powers" in err and "11/11" in err  # the bar counted every item, not every task


def test_a_failing_task_raises_here(client):
    with compute.Engine(cluster=client, retries=0) as engine, \
            pytest.raises(ValueError, match="math domain error"):
        engine.map(math.sqrt, [(4.0,), (-1.0,), (9.0,)])
    with compute.Engine(2) as engine, pytest.raises(ValueError, match="math domain error"):
        engine.map(math.sqrt, [(4.0,), (-1.0,), (9.0,)])


def _die():
    import os
    import signal
    os.kill(os.getpid(), signal.SIGKILL)


def test_a_task_that_kills_its_workers_is_one_clear_error():
    dask = pytest.importorskip("dask")
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                     host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c, compute.Engine(cluster=c) as engine, \
            pytest.raises(compute.WorkerLost, match="rerun to resume") as caught:
        engine.map(_die, [()])
    assert isinstance(caught.value, OSError)  # the command line's one-line errors


def test_a_local_cluster_is_started_announced_and_closed():
    said = []
    engine = compute.Engine(cluster="local:1", log=said.append, dashboard="127.0.0.1:0")
    with engine:
        assert engine.map(pow, ITEMS[:4]) == EXPECTED[:4]
        client = engine.client
        assert engine.workers == 1
    assert len(said) == 1 and "1 worker processes" in said[0]
    assert "dashboard http://127.0.0.1:" in said[0]
    assert client.status == "closed" and engine.client is None


def test_workers_that_never_start_are_one_error_not_a_hang(monkeypatch):
    def never(self, n_workers, timeout=None):
        raise TimeoutError(f"only 0/{n_workers} workers arrived after {timeout}")

    monkeypatch.setattr(distributed.Client, "wait_for_workers", never)
    engine = compute.Engine(cluster="local:1", log=lambda _: None, dashboard=None)
    with pytest.raises(compute.WorkerLost, match="did not start within"):
        engine.start()
    assert engine.client is None and engine._owned == []  # the cluster was closed


def test_engine_arguments():
    with pytest.raises(ValueError, match="jobs must be"):
        compute.Engine(0)
    with pytest.raises(ValueError, match="cluster must be"):
        compute.Engine(cluster=3)
    with compute.engine(cluster=None) as outer, compute.engine(4, cluster=outer) as inner:
        assert inner is outer  # nested calls share one engine
    with pytest.raises(ValueError, match="chunk must be"):
        compute.Engine().map(pow, ITEMS, chunk=0)


def parse(*argv, jobs_default=2):
    parser = argparse.ArgumentParser()
    compute.add_arguments(parser, jobs_default=jobs_default)
    return compute.from_args(parser.parse_args(list(argv)))


def test_jobs_and_cluster_flags():
    assert parse().jobs == 2 and parse("--jobs", "3").jobs == 3
    assert parse("--cluster", "local:2").distributed
    with pytest.raises(ValueError, match="not both"):
        parse("--jobs", "2", "--cluster", "local:2")
    with pytest.raises(ValueError, match="--jobs must be >= 1"):
        parse("--jobs", "0")
    with pytest.raises(ValueError, match="local:N needs"):
        parse("--cluster", "local:none")


def test_cluster_without_dask_is_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ValueError, match=r'pip install "intentsim\[dask\]"'):
        compute.Engine(cluster="local:2")
    for argv in (["train", "prosthesis-hmm", "--dataset", str(tmp_path / "d.npz"), "--out",
                  str(tmp_path / "m.npz")],
                 ["evaluate", "prosthesis", "--estimator", "nearest"],
                 ["train", "teleop-hmm", "--out", str(tmp_path / "t.npz")],
                 ["evaluate", "teleop"]):
        assert cli.main(argv + ["--cluster", "local:2"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0, err
        assert err == ('intentsim: error: --cluster needs Dask (dask.distributed), which is '
                       'not installed: pip install "intentsim[dask]"')


def test_evaluation_reaches_on_a_cluster_equal_the_local_runs(client, tmp_path):
    """The HMM bank file travels with the tasks: workers need not see the client's disk."""
    import numpy as np

    from intentsim.diagrams.prosthesis import evaluation as ev
    from intentsim.diagrams.prosthesis import scenario as ps
    from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
    from intentsim.diagrams.prosthesis.hmm_fit import train_bank

    dataset = generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=6, seed=1)
    reaches = range(dataset.num_reaches)
    bank = train_bank([dataset.reach(r)[0] for r in reaches],
                      [dataset.reach(r)[1] for r in reaches], dataset.label, dataset.scene,
                      1, 2, 1, seed=0)
    path = bank.save(tmp_path / "bank.npz")
    scenario = ev.method_scenario("hmm", ps.ProsthesisScenario(estimator=ps.HmmBank(
        model=str(path))))
    local = ev.run_reaches(scenario, dataset, [4, 0, 5])
    remote = ev.run_reaches(scenario, dataset, [4, 0, 5], compute.Engine(cluster=client))
    assert [r["reach"] for r in remote] == [4, 0, 5]
    for a, b in zip(local, remote, strict=True):
        np.testing.assert_array_equal(a["predicted"], b["predicted"])
        np.testing.assert_array_equal(a["probabilities"], b["probabilities"])


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A scheduler and two single-thread workers in their own processes, as a user's
    ``--cluster ADDRESS`` finds them."""
    file = tmp_path_factory.mktemp("dask") / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(file)], **quiet)]
    try:
        address, deadline = None, time.monotonic() + 60
        while address is None and time.monotonic() < deadline:
            try:  # the scheduler writes the file once it listens
                address = json.loads(file.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.1)
        assert address, "the scheduler did not start"
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                       "--nworkers", "2", "--nthreads", "1", "--no-dashboard",
                                       "--scheduler-file", str(file)], **quiet))
        yield address, file, procs
    finally:
        for proc in reversed(procs):
            proc.terminate()
            proc.wait(timeout=30)


#: The Engine on an existing scheduler, in a process of its own as in a user's command:
#: one Client per process. (With a second Client alive in the test process,
#: distributed 2026.11's comms race: about 1 run in 10 failed inside tornado's
#: IOStream, no intentsim code on the stack.)
_ENGINE_ON = """
import sys
from intentsim.diagrams.shared import compute
said = []
with compute.Engine(cluster=sys.argv[1], log=said.append) as engine:
    engine.client.wait_for_workers(2, timeout=60)
    assert engine.map(pow, [(i, 3) for i in range(11)]) == [i ** 3 for i in range(11)]
    print(engine.workers, engine.describe())
print(said[0])
"""


@pytest.mark.parametrize("by", ["address", "file"])
def test_an_existing_scheduler(scheduler, by):
    address, file, procs = scheduler
    ran = subprocess.run([sys.executable, "-c", _ENGINE_ON,
                          address if by == "address" else str(file)],
                         capture_output=True, text=True, timeout=120)
    assert ran.returncode == 0, ran.stderr
    workers, said = ran.stdout.strip().splitlines()
    assert workers.startswith("2 dask " + address)
    assert address in said
    assert all(proc.poll() is None for proc in procs)  # not the Engine's to stop


def test_an_unreachable_scheduler_is_one_line(capsys):
    assert cli.main(["evaluate", "prosthesis", "--estimator", "nearest", "--cluster",
                     "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("intentsim: error: --cluster tcp://127.0.0.1:1: cannot connect")
    assert "\n" not in err
