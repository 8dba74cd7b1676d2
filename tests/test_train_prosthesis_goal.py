"""``intentsim train prosthesis-goal`` end to end on a tiny dataset, and its refusals."""

import numpy as np
import pytest
from test_goal_filter_fit import THREE, synthetic_dataset

from intentsim.diagrams.commands import cli
from intentsim.systems.prosthesis.goal_filter_core import load_goal_filter


@pytest.fixture(scope="module")
def dataset_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "reaches.npz"
    synthetic_dataset(THREE, num_subjects=2, reaches_per_subject=4, seed=2).save(path)
    return path


def test_trains_on_every_reach_and_saves(dataset_file, tmp_path, capsys):
    out = tmp_path / "new" / "goal.npz"
    code = cli.main(["train", "prosthesis-goal", "--dataset", str(dataset_file),
                     "--out", str(out), "--seed", "4"])
    assert code == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert len(printed) == 1 and printed[0].startswith(f"wrote {out}: goal filter fitted on 8 ")
    assert "2 subjects, 3 items" in printed[0]
    model = load_goal_filter(out)
    assert model.training["n_reaches"] == 8 and model.training["seed"] == 4
    assert model.training["dataset"] == "reaches.npz"
    assert model.training["command"] == ("intentsim train prosthesis-goal --dataset "
                                         "reaches.npz --out goal.npz --seed 4")
    assert model.training["objective"] > model.training["objective_at_zero"]
    assert np.all(np.isfinite(model.weights))


@pytest.mark.parametrize("args, message", [
    (["--out", "{tmp}/goal.json"], "ends in .npz"),
    (["--out", "{tmp}/folder.npz"], "is a directory"),
    (["--dataset", "{tmp}/missing.npz"], "no such dataset"),
    (["--dataset", "{tmp}/junk.npz"], "not an .npz"),
    (["--seed", "-1"], "--seed"),
])
def test_bad_input_is_one_line_and_exit_2(dataset_file, tmp_path, capsys, args, message):
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    (tmp_path / "folder.npz").mkdir()
    given = {"--dataset": str(dataset_file), "--out": str(tmp_path / "goal.npz")}
    for flag, value in zip(args[::2], args[1::2], strict=True):
        given[flag] = value.format(tmp=tmp_path)
    argv = ["train", "prosthesis-goal"] + [x for kv in given.items() for x in kv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not (tmp_path / "goal.npz").exists()
