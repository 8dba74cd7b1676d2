"""examples/pf_sensitivity.py runs on the public API (a tiny configuration)."""

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "pf_sensitivity.py"


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=300)


def test_prints_one_row_per_variant_with_six_metrics():
    result = _run("--reaches", "8", "--variants", "paper,ideal", "--jobs", "1")
    assert result.returncode == 0, result.stderr
    rows = {line.split()[0]: line.split()[1:] for line in result.stdout.splitlines()
            if line.split() and line.split()[0] in ("paper", "ideal")}
    assert set(rows) == {"paper", "ideal"}
    for name, cells in rows.items():
        values = [float(c) for c in cells]
        assert len(values) == 6, name
        assert all(0.0 <= v <= 1.0 for v in values[:3]), name  # accuracies
        assert all(v > 0.0 for v in values[3:]), name  # nRMSE of a real estimate
        assert values[2] >= values[0] - 0.1, name  # the last half is not much worse
    # The ideal tracker sees other measurements of the same reaches: a different result.
    assert rows["paper"] != rows["ideal"]


def test_unknown_variant_is_an_error():
    result = _run("--reaches", "1", "--variants", "paper,bogus")
    assert result.returncode != 0
    assert "bogus" in result.stderr
