"""The benchmark's plumbing (its timings are never asserted)."""

import json

import pytest

from intentsim.diagrams.commands import bench as bench_command
from intentsim.diagrams.prosthesis import bench as prosthesis_bench
from intentsim.diagrams.shared import bench

REQUIRED = {"pf_step_ms", "pf_us_per_particle_iteration", "hmm_online_speedup",
            "rtf_prosthesis", "rtf_teleop", "rtf_teleop_recording", "eval160_wall_s"}


def fake_results():
    return {
        "pf_step_ms": 0.4, "pf_frame_headroom": 83.0,
        "pf_us_per_particle_iteration": {"1000": 0.2, "10000": 0.15, "100000": 0.15},
        "hmm_online": {n: {"online_step_us": 30.0, "rescore_prefix_ms": 1.0 * int(n) / 100,
                           "speedup": 33.0 * int(n) / 100} for n in ("100", "1000", "10000")},
        "hmm_online_speedup": {"100": 33.0, "1000": 330.0, "10000": 3300.0},
        "rtf_prosthesis": 20.0, "rtf_prosthesis_recording": 5.0, "rtf_teleop": 36.0,
        "rtf_teleop_recording": 30.0, "eval160_wall_s": {"1": 20.0, "2": 11.0},
        "grasp_fit_ms": 2.5, "grasp_fit_frame_headroom": 13.3, "grasp_fit_window": 90,
    }


def test_median_time_counts_calls():
    calls = []
    seconds = bench.median_time(lambda: calls.append(1), repeats=5, warmup=2)
    assert len(calls) == 7 and seconds >= 0


def test_table_has_every_case():
    text = bench_command.format_results(fake_results())
    for needle in ("PF step", "M=100,000", "length 10,000", "teleop diagram", "160 reaches"):
        assert needle in text
    # the printed values are the results' own, and the ratios are computed from them
    for needle in ("0.400 ms", "83x headroom", "30.0 us vs 100.00 ms", "3300x",
                   "36.0x real time", "20.0 s (1) / 11.0 s (2)", "1.82x with 2 workers",
                   "grasp minimum-jerk fit, 90 frames", "2.500 ms", "13x headroom"):
        assert needle in text, needle
    json.dumps(fake_results(), default=bench_command._jsonable)


@pytest.mark.slow
def test_full_quick_bench_writes_the_contract_keys(tmp_path):
    results = bench_command.run_all(quick=True, progress=lambda _: None)
    assert REQUIRED <= set(results)
    assert set(results["hmm_online_speedup"]) == {"100", "1000", "10000"}


def test_grid_cells_per_second_row():
    results = {**fake_results(), "grid_cells_per_s": {"1": 0.5, "2": 0.95},
               "grid_cluster_speedup": 1.9}
    text = bench_command.format_results(results)
    assert "HMM grid, 8 cells, Dask LocalCluster" in text
    assert "0.50 / 0.95 cells/s (1 / 2 workers)" in text and "1.90x with 2 workers" in text
    skipped = {**fake_results(), "grid_cells_per_s": None,
               "grid_cluster_skipped": "--cluster needs Dask"}
    assert "skipped" in bench_command.format_results(skipped)
    json.dumps(results, default=bench_command._jsonable)


def test_grid_bench_without_dask_is_skipped(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)
    result = prosthesis_bench.bench_grid_cluster(quick=True)
    assert result["grid_cells_per_s"] is None and "intentsim[dask]" in result[
        "grid_cluster_skipped"]


@pytest.mark.slow
def test_grid_bench_measures_one_and_two_workers():
    pytest.importorskip("distributed")
    result = prosthesis_bench.bench_grid_cluster(quick=True)
    assert set(result["grid_cells_per_s"]) == {"1", "2"}
    assert result["grid_cluster_speedup"] > 0
