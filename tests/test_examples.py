"""The examples run on the public API (short runs)."""

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_custom_gaze_cue_example_runs():
    result = subprocess.run([sys.executable, str(EXAMPLES / "custom_gaze_cue.py"), "--reaches",
                             "4"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if "accuracy" in line]
    assert len(lines) == 2 and "gaze" in lines[1]
    for line in lines:
        assert 0.0 <= float(line.split("accuracy")[1].split()[0]) <= 1.0
