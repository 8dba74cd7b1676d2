"""The dataset command shells: import, export, split (each module's add_arguments + run)."""

import argparse

import numpy as np
import pytest

from intentsim.diagrams.commands import (
    dataset_export,
    dataset_import,
    dataset_prosthesis,
    dataset_split,
)
from intentsim.diagrams.prosthesis import dataset as pd
from intentsim.diagrams.prosthesis.reach_csv import write_reach_csv
from intentsim.systems.prosthesis.reach_dataset import DatasetError, load_reach_dataset

ROUND_TRIP_ARRAYS = ("t", "z", "offsets", "label", "subject", "t_arrive", "scene")


@pytest.fixture(scope="module")
def small():
    return pd.generate_prosthesis_dataset(num_subjects=2, reaches_per_subject=4, seed=0)


@pytest.fixture(scope="module")
def files(small, tmp_path_factory):
    folder = tmp_path_factory.mktemp("datasets")
    small.save(folder / "d.npz")
    write_reach_csv(small, folder / "d.csv")
    return folder


def run(module, argv):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return module.run(parser.parse_args([str(a) for a in argv]))


def test_export_then_import_gives_the_same_arrays(small, files, tmp_path, capsys):
    csv = tmp_path / "out.csv"
    assert run(dataset_export, [files / "d.npz", "--csv", csv]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    assert f"wrote {csv}: {small.t.size} rows, 8 reaches" in out
    assert "true_position not exported" in out
    npz = tmp_path / "again.npz"
    assert run(dataset_import, [csv, "--scene", "prosthesis_scene.yaml", "--out", npz]) == 0
    out = capsys.readouterr().out
    dropped = int(np.isnan(small.z).any(axis=1).sum())
    assert out == (f"wrote {npz}: 8 reaches from 2 subjects, {small.t.size} frames "
                   f"({dropped} dropped), 4 items\n")
    again = load_reach_dataset(npz)
    for key in ROUND_TRIP_ARRAYS:
        np.testing.assert_array_equal(again.arrays()[key], small.arrays()[key], err_msg=key)


def test_import_takes_a_scene_path(files, tmp_path, scene):
    path = tmp_path / "scene.yaml"
    path.write_text(scene.to_yaml())
    run(dataset_import, [files / "d.csv", "--scene", path, "--out", tmp_path / "d.npz"])
    assert load_reach_dataset(tmp_path / "d.npz").scene.item_names == scene.item_names


def test_import_errors_are_value_or_os_errors(files, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("reach,subject,label,t,x,y,z\n0,0,mug,0.0,0.1,0.2,0.3\n")
    with pytest.raises(ValueError, match=r"bad.csv: row 2, column 'label': 'mug'"):
        run(dataset_import, [bad, "--scene", "prosthesis_scene.yaml", "--out", tmp_path / "x.npz"])
    with pytest.raises(OSError, match="no such file"):
        run(dataset_import, [files / "d.csv", "--scene", "nowhere.yaml", "--out",
                             tmp_path / "x.npz"])
    with pytest.raises(OSError):
        run(dataset_import, [tmp_path / "missing.csv", "--scene", "prosthesis_scene.yaml",
                             "--out", tmp_path / "x.npz"])
    assert not (tmp_path / "x.npz").exists()
    with pytest.raises(SystemExit):  # --scene is required: no silent default scene
        run(dataset_import, [files / "d.csv", "--out", tmp_path / "x.npz"])


def test_export_rejects_a_bad_dataset(tmp_path):
    with pytest.raises(DatasetError, match="no such dataset file"):
        run(dataset_export, [tmp_path / "missing.npz", "--csv", tmp_path / "x.csv"])
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("option, listed", [("--test-subjects", "1"),
                                            ("--test-subjects", "1-1"),
                                            ("--train-subjects", "0")])
def test_split_by_subject(small, files, tmp_path, capsys, option, listed):
    train, test = tmp_path / "a.npz", tmp_path / "b.npz"
    assert run(dataset_split, [files / "d.npz", option, listed, "--train", train,
                               "--test", test]) == 0
    assert capsys.readouterr().out == (f"wrote {train} (4 reaches, subject 0) and {test} "
                                       "(4 reaches, subject 1)\n")
    a, b = load_reach_dataset(train), load_reach_dataset(test)
    assert a.subject.tolist() == [0] * 4 and b.subject.tolist() == [1] * 4
    for part, reaches in ((a, range(4)), (b, range(4, 8))):
        expected = small.subset(list(reaches))
        for key, value in expected.arrays().items():
            np.testing.assert_array_equal(part.arrays()[key], value, err_msg=key)


@pytest.mark.parametrize("listed, message", [
    ("2", r"--test-subjects: .*d.npz has no subject 2 \(it has subjects 0-1\)"),
    ("1,5-6", r"has no subject 5-6 "),
    ("0-1", r"every subject of .*d.npz is listed \(0-1\): the other side would be empty"),
    ("0,1", r"the other side would be empty"),
    ("one", r"--test-subjects: 'one' is not a subject id or a range like 8-9"),
    ("1,", r"'' is not a subject id"),
    ("-1", r"'-1' is not a subject id"),
    ("3-1", r"range '3-1' runs backwards"),
])
def test_split_errors(files, tmp_path, listed, message):
    with pytest.raises(ValueError, match=message):
        run(dataset_split, [files / "d.npz", "--test-subjects", listed,
                            "--train", tmp_path / "a.npz", "--test", tmp_path / "b.npz"])
    assert not list(tmp_path.iterdir())  # nothing written


def test_split_refuses_to_overwrite_its_input_or_one_side_with_the_other(files, tmp_path):
    same = tmp_path / "a.npz"
    with pytest.raises(ValueError, match="--train and --test are the same file"):
        run(dataset_split, [files / "d.npz", "--test-subjects", "1", "--train", same,
                            "--test", same])
    with pytest.raises(ValueError, match="D.npz and --test are the same file"):
        run(dataset_split, [files / "d.npz", "--test-subjects", "1", "--train", same,
                            "--test", files / "d.npz"])
    with pytest.raises(SystemExit):  # exactly one of --test-subjects / --train-subjects
        run(dataset_split, [files / "d.npz", "--test-subjects", "1", "--train-subjects", "0",
                            "--train", same, "--test", tmp_path / "b.npz"])


def test_subject_lists():
    assert dataset_split.parse_subjects("8,9") == [8, 9]
    assert dataset_split.parse_subjects(" 8-9 ") == [8, 9]
    assert dataset_split.parse_subjects("0-3,7,2") == [0, 1, 2, 3, 7]
    assert dataset_split.format_subjects([9, 0, 1, 2, 3, 5, 8]) == "0-3,5,8-9"
    assert dataset_split.format_subjects(np.array([4])) == "4"
    for text in ("0-7", "0-3,5,8-9", "4"):
        assert dataset_split.format_subjects(dataset_split.parse_subjects(text)) == text


def test_the_paper_layout_seen_by_the_skeleton_tracker(tmp_path, capsys):
    """--tracker skeleton changes the sensing only: the same people make the same true
    paths, seen with the skeleton tracker's latency, correlated noise and offset."""
    paths = {}
    for tracker in ("depth", "skeleton"):
        paths[tracker] = tmp_path / f"{tracker}.npz"
        assert run(dataset_prosthesis, ["--out", paths[tracker], "--subjects", 1,
                                        "--reaches-per-subject", 2, "--tracker", tracker]) == 0
        assert f"{tracker} tracker" in capsys.readouterr().out
    depth, skeleton = (load_reach_dataset(paths[k]) for k in ("depth", "skeleton"))
    assert skeleton.scene.item_names == depth.scene.item_names  # the paper's layout
    np.testing.assert_array_equal(skeleton.true_position, depth.true_position)
    np.testing.assert_array_equal(skeleton.label, depth.label)
    # The depth camera's white noise makes a path much longer than the skeleton's
    # low-pass noise does (README: measured straightness 2.28 against about 1.2).
    table = {k: pd.kinematics_table(d)["measured"]["straightness"]
             for k, d in (("depth", depth), ("skeleton", skeleton))}
    assert np.all(table["skeleton"] < table["depth"])
