"""``intentsim simulate teleop``."""

import numpy as np

from intentsim.diagrams.commands.cli import main
from intentsim.diagrams.commands.simulate_teleop import format_run
from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import TeleopRun


def test_format_run():
    times = np.arange(0, 2.0, 0.01)
    true = (times >= 1.0).astype(float)
    predicted = np.where(times < 0.3, -1.0, (times >= 1.3).astype(float))
    run = TeleopRun(ts.TeleopScenario(duration=2.0), times,
                    {"true_phase": true, "predicted_phase": predicted},
                    np.array([0.1, 0.5]), np.array([0, 64]), 0.1, 20.0)
    text = format_run(run)
    assert "true        TTPP" in text
    assert "recognised  ?TTP" in text
    assert "0.30 s" in text  # the positioning phase was detected 0.3 s after it began
    assert "recognition rate 70.0% of the time" in text
    run.signals.pop("predicted_phase")
    assert "true phases only" in format_run(run)
    run.signals.clear()
    assert "no signals logged" in format_run(run)


def test_simulate_command(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("duration: 3.0\nseed: 2\n")
    assert main(["simulate", "teleop", "--scenario", str(scenario)]) == 0
    out = capsys.readouterr().out
    assert "recognition rate" in out and "segments:" in out
    scenario.write_text("durations: 3.0\n")
    assert main(["simulate", "teleop", "--scenario", str(scenario)]) == 2
    assert "durations" in capsys.readouterr().err
