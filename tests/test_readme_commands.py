"""The README's commands are commands: every one parses as written, and the cheap results
rows run as written on small stand-ins for their data files (issue 24: a row must
reproduce by copying the command shown beside it)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from intentsim.diagrams.commands import cli
from intentsim.diagrams.prosthesis.dataset import TRACKERS, generate_prosthesis_dataset

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[str]:
    """Every ``intentsim ...`` line of the README's code blocks and inline code, without
    its comment; the synopses with ``[optional]`` or ``{choice}`` parts are left out."""
    text = README.read_text()
    found = re.findall(r"^    (intentsim [^\n]*)", text, flags=re.M)
    found += re.findall(r"`(intentsim [^`]*)`", text)
    commands = []
    for line in found:
        line = " ".join(line.split("  #")[0].split("     (")[0].split())
        if not re.search(r"[\[\]{}|]|\.\.\.|&&", line) and line not in commands:
            commands.append(line)
    return commands


COMMANDS = readme_commands()
#: Data files the README names as the user's own (no stand-in is made for them).
PLACEHOLDERS = ("mine", "bank", "new_day")


def test_the_readme_has_its_commands():
    assert len(COMMANDS) >= 25
    assert "intentsim evaluate prosthesis --estimator pf --dataset D.npz" in COMMANDS


@pytest.mark.parametrize("command", COMMANDS)
def test_every_readme_command_parses(command):
    argv = shlex.split(command)[1:]
    args = cli.build_parser(argv).parse_args(argv)  # argparse exits 2 on an unknown flag
    assert callable(args._run)


def _cheap(command: str) -> bool:
    """An ``evaluate prosthesis`` row that trains nothing in folds (seconds on 12 reaches)."""
    words = shlex.split(command)
    if words[1:3] != ["evaluate", "prosthesis"] or "--folds" in words:
        return False
    if any(w.endswith(".npz") and Path(w).stem in PLACEHOLDERS for w in words):
        return False
    estimator = words[words.index("--estimator") + 1]
    return estimator not in ("hmm", "goal-filter") or "--trained-model" in words \
        or "--test" in words


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Small stand-ins for D, S, K and their subject splits (subjects 0-1 | 2)."""
    d = tmp_path_factory.mktemp("readme")
    worlds = {"D": dict(world="paper"), "S": dict(world="surround"),
              "K": dict(world="paper", tracker=TRACKERS["skeleton"]())}
    for name, kwargs in worlds.items():
        full = generate_prosthesis_dataset(num_subjects=3, reaches_per_subject=4, seed=0,
                                           **kwargs)
        full.save(d / f"{name}.npz")
        train = [r for r in range(full.num_reaches) if full.subject[r] < 2]
        test = [r for r in range(full.num_reaches) if full.subject[r] == 2]
        prefix = "" if name == "D" else name
        full.subset(train).save(d / f"{prefix}A.npz")
        full.subset(test).save(d / f"{prefix}B.npz")
    return d


@pytest.mark.parametrize("command", [c for c in COMMANDS if _cheap(c)])
def test_the_cheap_results_rows_run_as_written(command, data, monkeypatch, tmp_path):
    monkeypatch.chdir(data)
    argv = [w.replace("out.json", str(tmp_path / "out.json")) for w in shlex.split(command)[1:]]
    argv = [str(Path(cli.__file__).resolve().parents[2] / w) if w.startswith("models/") else w
            for w in argv]
    assert cli.main(argv + ["--jobs", "1"]) == 0
