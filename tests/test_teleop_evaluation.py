"""Online metrics of the teleoperation evaluation (and the whole protocol, slow)."""

import json

import numpy as np
import pytest

from intentsim.diagrams.commands.cli import main
from intentsim.diagrams.teleop import evaluation as te
from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import TeleopRun


def make_run(true, predicted, symbol_times=(), dt=0.1):
    times = np.arange(len(true)) * dt
    signals = {"true_phase": np.asarray(true, float),
               "predicted_phase": np.asarray(predicted, float)}
    return TeleopRun(ts.TeleopScenario(), times, signals, np.asarray(symbol_times, float),
                     np.zeros(len(symbol_times), int), 1.0, 1.0)


def test_detection_latencies():
    t = np.arange(12) * 0.1
    true = np.array([0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 1, 1])
    pred = np.array([-1, 0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0])
    latencies, missed = te.detection_latencies(t, true, pred)
    # change to 1 at 0.3 found at 0.5; to 0 at 0.7 found at 0.8; to 1 at 1.0 never.
    assert latencies == pytest.approx([0.2, 0.1])
    assert missed == 1
    # Already right at the change: latency 0.
    assert te.detection_latencies(t[:4], [0, 0, 1, 1], [1, 1, 1, 1])[0] == [0.0]


def test_online_metrics_and_pooling():
    run = make_run([0, 0, 0, 1, 1, 1, 1, 1, 1, 1], [-1, 0, 0, 0, 0, 1, 1, 1, 1, 0],
                   symbol_times=[0.05, 0.45, 0.85])
    m = te.online_metrics(run)
    assert m["recognition_rate"] == pytest.approx(0.6)  # undecided counts as wrong
    assert m["undecided_fraction"] == pytest.approx(0.1)
    assert m["latencies_s"] == pytest.approx([0.2])
    assert m["mean_detection_latency_s"] == pytest.approx(0.2)
    # Decisions after the symbols: rows 1 (0, right), 5 (1, right), 9 (0, wrong).
    assert m["symbol_recognition_rate"] == pytest.approx(2 / 3)
    other = te.online_metrics(make_run([1] * 10, [1] * 10, symbol_times=[0.0]))
    pooled = te.pooled([m, other], [10, 30])
    assert pooled["recognition_rate"] == pytest.approx((0.6 * 10 + 30) / 40)
    assert pooled["mean_detection_latency_s"] == pytest.approx(0.2)
    assert pooled["phase_changes"] == 1 and pooled["missed_changes"] == 0


def test_steady_state_hysteresis_is_1_5_sigma_of_the_sensors():
    scenario = ts.TeleopScenario()
    eps = te.steady_state_hysteresis(scenario, duration=1.0)
    sensors = scenario.interface.sensors
    assert eps[0] == 0.0 and eps[1] == 0.0  # at rest the encoder does not move
    assert eps[2] == pytest.approx(1.5 * sensors.accelerometer_noise, rel=0.1)
    assert eps[3] == pytest.approx(1.5 * sensors.force_noise, rel=0.1)


@pytest.mark.slow
def test_evaluate_command(tmp_path):
    out = tmp_path / "report.json"
    assert main(["evaluate", "teleop", "--json", str(out), "--figures", str(tmp_path)]) == 0
    report = json.loads(out.read_text())
    for key in ("offline_cv_accuracy", "online_recognition_rate", "motion_only_online_rate",
                "motion_only_offline_cv_accuracy"):
        assert 0 <= report[key] <= 1, key
    # The paper: ~100 % offline, 89 % online with force, 75 % with motion only, and force
    # recognises a phase earlier. Here (issue 16 operator, shipped models, 3 minutes):
    # offline 0.97 vs 0.87, online 0.80 vs 0.60, 3 of 28 changes missed vs 9, mean
    # latency of the detected changes 1.1 s vs 1.4 s (the windows of 8-12 symbols span
    # about one phase). A regression breaks these.
    assert report["offline_cv_accuracy"] >= 0.9
    variants = report["variants"]
    assert variants["paper_windows"]["online_recognition_rate"] == pytest.approx(
        report["online_recognition_rate"])  # the shipped scenario runs the paper's windows
    assert variants["tuned_windows"]["windows"] == [2, 3, 4]
    assert report["online_recognition_rate"] >= 0.65
    assert report["motion_only_online_rate"] < report["online_recognition_rate"] - 0.1
    assert report["motion_only_offline_cv_accuracy"] < report["offline_cv_accuracy"]
    assert 0 < report["mean_detection_latency_s"] < 2.5
    full, motion = report["full"]["online"], report["motion_only"]["online"]
    assert full["phase_changes"] == motion["phase_changes"] >= 20
    assert full["missed_changes"] <= 5 and full["missed_changes"] < motion["missed_changes"]
    # Section III.C's symbol statistics, and a Table II-like log.
    for phase, (lo, hi) in te.PAPER_SYMBOL_LENGTHS.items():
        stats = report["symbol_lengths"][phase]
        assert lo <= stats["median"] <= hi and stats["max"] < 4 * stats["median"], phase
    log = report["event_log"]
    assert log[0]["feature_vector"] == "00 00 00 00" and 8 <= len(log) - 1 <= 16
    assert {row["signal"] for row in log[1:]} >= {"force", "acceleration"}
    assert len(list(tmp_path.glob("*.png"))) == 6
    assert (tmp_path / "teleop_positioning_event_log.txt").read_text().startswith("Number")
