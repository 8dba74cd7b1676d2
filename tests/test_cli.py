import subprocess
import sys

import pytest

from intentsim.diagrams.commands import cli


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in ("dataset", "simulate", "evaluate"):
        assert command in out


def test_every_subcommand_has_help():
    parser = cli.build_parser()
    assert parser is not None
    for (group, name) in cli.COMMANDS:
        argv = [name, "--help"] if group is None else [group, name, "--help"]
        with pytest.raises(SystemExit) as info:
            cli.main(argv)
        assert info.value.code == 0


def test_dataset_command_writes_a_loadable_file(tmp_path):
    from intentsim.systems.prosthesis.reach_dataset import load_reach_dataset

    out = tmp_path / "d.npz"
    assert cli.main(["dataset", "prosthesis", "--out", str(out), "--subjects", "1",
                     "--reaches-per-subject", "4"]) == 0
    assert load_reach_dataset(out).num_reaches == 4


def test_bad_input_is_one_line_and_nonzero(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sed: 1\n")
    result = subprocess.run([sys.executable, "-m", "intentsim.diagrams.commands.cli", "simulate",
                             "prosthesis", "--scenario", str(bad)],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "sed" in result.stderr


def test_world_simulation_prints_a_table(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("estimator: !NoEstimator {}\nsource: !ReachingHuman {intended_item: 1}\n")
    assert cli.main(["simulate", "prosthesis", "--scenario", str(scenario)]) == 0
    out = capsys.readouterr().out
    assert "intended item: item2" in out and "true palm" in out


def test_grasp_loop_simulation_prints_the_hand(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("estimator: !Oracle {}\ncontroller: !GraspController {}\n"
                        "source: !ReachingHuman {intended_item: 2}\n")
    assert cli.main(["simulate", "prosthesis", "--scenario", str(scenario)]) == 0
    out = capsys.readouterr().out
    assert "final prediction: item3 (correct)" in out
    # The oracle pre-shapes item3's lateral grip; the line reports the hand's aperture at
    # the last frame against the object's 1 cm (whether it closed in time is grasp
    # evaluation's business: tests/test_grasp_evaluation.py).
    hand = next(line for line in out.splitlines() if line.startswith("hand at the end"))
    assert "grip lateral (the item3 takes lateral)" in hand and "object 1.0 cm" in hand
    assert 0.0 <= float(hand.split("aperture ")[1].split(" cm")[0]) <= 10.0


def test_library_info_logs_are_quiet_unless_verbose(monkeypatch):
    """Meshcat's "listening at" and the Dask scheduler's INFO lines are the libraries', not
    the user's output (the bench printed 56 of them); ``-v`` brings them back."""
    import logging

    for name in cli.LIBRARY_LOGGERS:  # restored after the test
        monkeypatch.setattr(logging.getLogger(name), "level", logging.getLogger(name).level)
    logging.getLogger("distributed.scheduler").setLevel(logging.NOTSET)
    cli.quiet_libraries(verbose=False)
    for name in ("drake", "distributed.scheduler", "tornado.access"):
        assert not logging.getLogger(name).isEnabledFor(logging.INFO)
        assert logging.getLogger(name).isEnabledFor(logging.WARNING)
    cli.quiet_libraries(verbose=True)
    assert logging.getLogger("distributed.scheduler").isEnabledFor(logging.INFO)
    assert cli.build_parser(["-v", "bench"]).parse_args(["-v", "bench"]).verbose
