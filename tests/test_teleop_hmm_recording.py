"""Recording the phase sequences: tasks of a run, the recording scenario."""

import dataclasses

import numpy as np
import pytest

from intentsim.diagrams.teleop import hmm_recording as tr
from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import TeleopRun


def test_task_sequences():
    times = np.arange(10) * 0.1
    signals = {"task_index": np.array([0, 0, 0, 1, 1, 2, 2, 2, 3, 3.0]),
               "true_phase": np.array([0, 0, 0, 1, 1, 1, 1, 1, 0, 0.0])}
    run = TeleopRun(ts.TeleopScenario(), times, signals, np.array([0.0, 0.15, 0.35, 0.55,
                                                                   0.65, 0.85]),
                    np.array([1, 2, 3, 4, 5, 6]), 1.0, 1.0)
    out = tr.task_sequences(run)
    assert [(p, s.tolist()) for p, s, _, _ in out] == [(0, [1, 2]), (1, [3]), (1, [4, 5])]
    assert out[1][2:] == pytest.approx((0.3, 0.5))  # the last task (cut) is dropped


def test_recording_scenario_has_no_classifier():
    s = tr.recording_scenario(dataclasses.replace(ts.TeleopScenario(), seed=1), 7)
    assert isinstance(s.classifier, ts.NoClassifier) and s.seed == 7 and s.log_period == 1e-3


def test_load_cli_scenario(tmp_path):
    assert isinstance(tr.load_cli_scenario(None).classifier, ts.HmmBank)
    path = tmp_path / "s.yaml"
    path.write_text("duration: 20.0\n")
    motion = tr.load_cli_scenario(str(path), motion_only=True)
    assert motion.duration == 20.0 and "force" not in motion.symbolizer.signals
