"""Tests of ``intentsim train prosthesis-hmm``: grid, selection, --cv, --warmup, the saved bank."""

import json

import numpy as np
import pytest
from test_prosthesis_hmm_fit import default_scene, synthetic_data

from intentsim.diagrams.commands import cli
from intentsim.diagrams.prosthesis import hmm_grid as gr
from intentsim.systems.prosthesis.item_hmm_bank import CandidateHmmBank, load_item_bank
from intentsim.systems.prosthesis.reach_dataset import validate


@pytest.fixture(scope="module")
def scene():
    return default_scene()


@pytest.fixture(scope="module")
def data(scene):
    return synthetic_data(scene)


def write_dataset(path, data, scene):
    lengths = [len(t) for t in data.t]
    arrays = {"t": np.concatenate(data.t), "z": np.concatenate(data.z),
              "offsets": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
              "label": data.labels.astype(np.int64),
              "subject": data.subjects.astype(np.int64),
              "t_arrive": np.array([t[-1] + 1 / 30 for t in data.t]),
              "scene": np.array(scene.to_yaml())}
    validate(arrays).save(path)
    return path


def test_command_trains_selects_and_saves(data, scene, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(gr.GRIDS, "quick", gr.GridSpec("quick", (3,), (1, 2), 1))
    dataset = write_dataset(tmp_path / "reaches.npz", data, scene)
    out = tmp_path / "model" / "bank.npz"
    code = cli.main(["train", "prosthesis-hmm", "--dataset", str(dataset), "--out", str(out),
                     "--checkpoint", str(tmp_path / "ckpt"), "--figures", str(tmp_path / "fig"),
                     "--json", str(tmp_path / "grid.json"), "--folds", "3"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "selected O(3)" in printed and "held-out accuracy" in printed
    assert "test error 100/75/50" in printed and "--cv item" in printed
    assert "first 25 frames" in printed
    bank = load_item_bank(out, scene=scene)
    summary = json.loads((tmp_path / "grid.json").read_text())
    assert summary["cv"] == "item" and summary["warmup"] == 25
    assert bank.feature_set == summary["selected"]["feature_set"] == 3
    assert bank.n_states[0] == summary["selected"]["n_states"]
    assert bank.training["cv_test_error"] == summary["selected"]["test_error"]
    assert bank.training["cv"] == "item" and bank.training["warmup"] == 25
    assert (tmp_path / "fig" / "hmm_grid_O3.png").is_file()
    assert len(list((tmp_path / "ckpt").glob("*.json"))) == 2


def test_command_selects_with_subject_folds_and_a_warmup(data, scene, tmp_path, monkeypatch,
                                                         capsys):
    monkeypatch.setitem(gr.GRIDS, "quick", gr.GridSpec("quick", (3,), (1,), 1))
    dataset = write_dataset(tmp_path / "reaches.npz", data, scene)
    args = ["train", "prosthesis-hmm", "--dataset", str(dataset), "--out",
            str(tmp_path / "bank.npz"), "--checkpoint", str(tmp_path / "ckpt"), "--folds", "3",
            "--json", str(tmp_path / "grid.json")]
    assert cli.main(args + ["--cv", "subject", "--warmup", "5"]) == 0
    assert "--cv subject" in capsys.readouterr().out
    summary = json.loads((tmp_path / "grid.json").read_text())
    assert summary["cv"] == "subject" and summary["warmup"] == 5
    # The checkpoint holds subject-fold cells: item folds may not reuse them.
    assert cli.main(args + ["--cv", "item", "--warmup", "5"]) == 2
    assert "other settings" in capsys.readouterr().err
    # A negative warm-up is refused before any training.
    assert cli.main(args + ["--cv", "subject", "--warmup", "-1"]) == 2
    assert "--warmup" in capsys.readouterr().err


def test_command_rejects_bad_input(data, scene, tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a dataset")
    code = cli.main(["train", "prosthesis-hmm", "--dataset", str(bad), "--out",
                     str(tmp_path / "m.npz")])
    assert code == 2
    assert "bad.npz" in capsys.readouterr().err
    dataset = write_dataset(tmp_path / "reaches.npz", data, scene)
    code = cli.main(["train", "prosthesis-hmm", "--dataset", str(dataset), "--out",
                     str(tmp_path / "m.npz"), "--folds", "6"])  # 5 reaches per item
    assert code == 2
    assert "reaches.npz" in capsys.readouterr().err


def test_command_on_a_local_dask_cluster(data, scene, tmp_path, monkeypatch, capsys):
    pytest.importorskip("distributed")
    monkeypatch.setitem(gr.GRIDS, "quick", gr.GridSpec("quick", (1, 3), (1,), 1))
    dataset = write_dataset(tmp_path / "reaches.npz", data, scene)
    runs = {}
    for name, flags in (("joblib", ["--jobs", "1"]), ("dask", ["--cluster", "local:2"])):
        args = ["train", "prosthesis-hmm", "--dataset", str(dataset), "--out",
                str(tmp_path / f"{name}.npz"), "--folds", "3", "--json",
                str(tmp_path / f"{name}.json"), "--checkpoint", str(tmp_path / name)]
        assert cli.main(args + flags) == 0
        runs[name] = json.loads((tmp_path / f"{name}.json").read_text())
        assert len(list((tmp_path / name).glob("*.json"))) == 2
    err = capsys.readouterr().err
    assert "Dask LocalCluster: 2 worker processes" in err and "dashboard" in err

    def cells(run):
        return [{k: v for k, v in c.items() if k != "seconds"} for c in run["cells"]]

    assert cells(runs["dask"]) == cells(runs["joblib"])
    assert runs["dask"]["selected"]["feature_set"] == runs["joblib"]["selected"]["feature_set"]
    assert cli.main(["train", "prosthesis-hmm", "--dataset", str(dataset), "--out",
                     str(tmp_path / "x.npz"), "--jobs", "2", "--cluster", "local:2"]) == 2
    assert "not both" in capsys.readouterr().err


def test_feature_sets_restrict_the_grid_and_o5_saves_a_candidate_bank(data, scene, tmp_path,
                                                                     monkeypatch, capsys):
    monkeypatch.setitem(gr.GRIDS, "quick", gr.GridSpec("quick", (3, 5), (1,), 1))
    dataset = write_dataset(tmp_path / "reaches.npz", data, scene)
    out = tmp_path / "bank.npz"
    args = ["train", "prosthesis-hmm", "--dataset", str(dataset), "--out", str(out),
            "--folds", "3", "--feature-sets"]
    assert cli.main(args + ["5"]) == 0
    printed = capsys.readouterr().out
    assert "O(5)" in printed and "O(3)" not in printed and "selected O(5)" in printed
    bank = load_item_bank(out)
    assert isinstance(bank, CandidateHmmBank) and bank.classes == ("target", "other")
    for bad in ("4", "x", ""):
        assert cli.main(args + [bad]) == 2
        assert "--feature-sets" in capsys.readouterr().err
