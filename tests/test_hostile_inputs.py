"""Hostile input across every command and file type: one line, exit 2, nothing half-written.

Each row is (id, argv builder, needle): the command must exit with code 2, print
exactly one line on stderr containing ``needle`` (the file, key, row or option
at fault), raise no traceback, and leave no output file behind. Commands run
in-process through ``cli.main`` (a traceback would fail the test as an
uncaught exception).
"""

from __future__ import annotations

import pickle
import zipfile

import numpy as np
import pytest

from intentsim.diagrams.commands import cli
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.prosthesis.reach_csv import write_reach_csv
from intentsim.models import model_path

SCENE = model_path("prosthesis_scene.yaml").read_text()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Every hostile file, built once: name -> path."""
    d = tmp_path_factory.mktemp("hostile")
    good = generate_prosthesis_dataset(num_subjects=2, reaches_per_subject=4, seed=0)
    out = {"dir": d}

    def dataset(name, **changes):
        arrays = {k: np.array(v, copy=True) for k, v in good.arrays().items()}
        for key, value in changes.items():
            if value is None:
                arrays.pop(key)
            else:
                arrays[key] = value(arrays[key]) if callable(value) else value
        path = d / name
        np.savez(path, **arrays)
        out[name] = path

    def text(name, content, mode="w"):
        path = d / name
        if mode == "w":
            path.write_text(content)
        else:
            path.write_bytes(content)
        out[name] = path

    good.save(d / "good.npz")
    out["good.npz"] = d / "good.npz"
    # corrupt a member's compressed bytes, keeping the zip directory intact
    raw = bytearray((d / "good.npz").read_bytes())
    with zipfile.ZipFile(d / "good.npz") as z:
        info = z.getinfo("z.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 40
    raw[start:start + 64] = bytes(64)
    text("corrupt.npz", bytes(raw), "wb")
    text("truncated.npz", bytes(raw[: len(raw) // 2]), "wb")
    np.save(d / "array.npy", np.zeros(3))
    out["array.npy"] = d / "array.npy"
    text("random.npz", bytes(range(256)) * 4, "wb")
    text("empty.npz", b"", "wb")
    text("pickled.npz", pickle.dumps({"t": 1}), "wb")
    np.savez(d / "object.npz", t=np.array([{"a": 1}], dtype=object))
    out["object.npz"] = d / "object.npz"
    dataset("no_label.npz", label=None)
    dataset("inf.npz", z=lambda z: np.where(np.arange(z.shape[0])[:, None] == 3, np.inf, z))
    dataset("partial_nan.npz", z=lambda z: np.where(
        (np.arange(z.shape[0])[:, None] == 3) & (np.arange(3) == 0), np.nan, z))
    dataset("bad_label.npz", label=lambda v: np.where(np.arange(v.size) == 2, 9, v))
    dataset("bad_scene.npz", scene=np.array("items: [{name: a, position: [0, 0]}]"))
    dataset("bad_offsets.npz", offsets=lambda o: o[:-1])
    dataset("backwards_t.npz", t=lambda t: t[::-1].copy())
    other_scene = SCENE.replace("item4", "cup")
    dataset("other_scene.npz", scene=np.array(other_scene))
    # scenarios
    for name, content in {
        "misspelt.yaml": "sed: 1\n",
        "wrong_type.yaml": "seed: abc\n",
        "malformed.yaml": "seed: [1\n",
        "frame_rate0.yaml": "tracker: {frame_rate: 0}\n",
        "frame_rate_neg.yaml": "tracker: {frame_rate: -30}\n",
        "replay999.yaml": f"source: !Replay {{dataset: {d / 'good.npz'}, reach: 999}}\n",
        "replay_neg.yaml": f"source: !Replay {{dataset: {d / 'good.npz'}, reach: -1}}\n",
        "replay_empty.yaml": "source: !Replay {}\n",
        "replay_missing.yaml": "source: !Replay {dataset: nowhere.npz}\n",
        "sg.yaml": "prefilter: !SavitzkyGolay {window: 2, order: 5}\n",
        "duration.yaml": "duration: -1\n",
        "window0.yaml": "prefilter: !MovingAverage {window: 0}\n",
        "unknown_tag.yaml": "estimator: !Kalman {}\n",
        "scene_missing.yaml": "scene: no_such_scene.yaml\n",
        "hmm_missing.yaml": "estimator: !HmmBank {model: no_model.npz}\n",
        "hmm_garbage.yaml": f"estimator: !HmmBank {{model: {d / 'random.npz'}}}\n",
        "particles0.yaml": "estimator: !ParticleFilter {num_particles: 0}\n",
        "heading0.yaml": "estimator: !Heading {frames: 0}\n",
        "beta_neg.yaml": "estimator: !GoalInference {beta: -1}\n",
        "config_hmm.yaml": "estimator: !HmmBank {}\n",
        "teleop_misspelt.yaml": "durration: 5\n",
        "teleop_malformed.yaml": "duration: [\n",
        "teleop_negative.yaml": "duration: -5\n",
        "teleop_bad_source.yaml": "assistance: !PhaseAssistance {source: allways}\n",
        "teleop_reordered.yaml": "symbolizer: {signals: [velocity, position, acceleration, "
                                 "force]}\n",
        "coincident.yaml": "items:\n  - {name: a, position: [0, 0.06, -0.1]}\n"
                           "  - {name: b, position: [0, 0.06, -0.1]}\nregion_radius: 0.05\n",
        "one_item.yaml": "items:\n  - {name: a, position: [0, 0.06, -0.1]}\n",
        "zero_normal.yaml": SCENE.split("plane:")[0] + "plane: {origin: [0, 0, 0], "
                            "normal: [0, 0, 0]}\nregion_radius: 0.05\n",
        "scene_malformed.yaml": "items: [\n",
        "bad_timing.yaml": "controller: !GraspController {timing: psychic}\n",
        "clearance_cm.yaml": "controller: !GraspController {preclose_clearance: 5}\n",
    }.items():
        text(name, content)
    text("nonutf8.yaml", b"seed: 1 \xff\n", "wb")
    for scene in ("coincident", "one_item", "zero_normal", "scene_malformed"):
        text(f"uses_{scene}.yaml", f"scene: {d / (scene + '.yaml')}\n")
    # CSV
    text("no_header.csv", "0,0,item1,0.0,0,0,0\n")
    text("bad_cell.csv", "reach,subject,label,t,x,y,z\n0,0,item1,0.0,0,0,0\n"
                         "0,0,item1,zero,0,0,0\n")
    text("figures_file", "not a folder")
    # wrong data that looks right (issue 24): other units, other clocks, another scene
    write_reach_csv(good, d / "good.csv")
    out["good.csv"] = d / "good.csv"
    header, *rows = (d / "good.csv").read_text().splitlines()
    columns = header.split(",")

    def transformed(name, change):
        cells = [dict(zip(columns, row.split(","), strict=True)) for row in rows]
        for cell in cells:
            change(cell)
        text(name, "\n".join([header] + [",".join(c[k] for k in columns) for c in cells]))

    def scaled(keys, factor, shift=0.0):
        def change(cell):
            for key in keys:
                if cell[key]:
                    cell[key] = repr(float(cell[key]) * factor + shift)
        return change

    transformed("mm.csv", scaled("xyz", 1000.0))
    transformed("ms.csv", scaled(("t", "t_arrive"), 1000.0))
    transformed("epoch.csv", scaled(("t", "t_arrive"), 1.0, 1.7e9))
    dataset("mm.npz", z=lambda z: z * 1000.0)
    dataset("half_subject.npz", subject=lambda s: s + 0.5)
    text("replay_mm.yaml", f"source: !Replay {{dataset: {d / 'mm.npz'}}}\n")
    text("replay_other_scene.yaml", f"scene: surround_scene.yaml\nsource: !Replay "
                                    f"{{dataset: {d / 'good.npz'}}}\n")
    text("duplicate.yaml", "seed: 1\nduration: 2\nseed: 2\n")
    text("fast_camera.yaml", "tracker: {frame_rate: 100000}\n")
    text("far_item.yaml", "items:\n  - {name: a, position: [1.0e300, 0.06, -0.1]}\n"
                          "  - {name: b, position: [0, 0.3, -0.1]}\nregion_radius: 0.05\n")
    text("uses_far_item.yaml", f"scene: {d / 'far_item.yaml'}\n")
    text("particles1e9.yaml", "estimator: !ParticleFilter {num_particles: 1000000000}\n")
    text("particles1e7.yaml", "estimator: !ParticleFilter {num_particles: 10000000}\n")
    text("teleop_forever.yaml", "duration: 1.0e9\n")
    return out


def _cases():
    def ev(*extra, estimator="nearest"):
        return lambda f: ["evaluate", "prosthesis", "--estimator", estimator, "--jobs", "1",
                          *[str(f[x]) if x in f else x for x in extra]]

    def sim(name, target="prosthesis"):
        return lambda f: ["simulate", target, "--scenario", str(f[name])]

    datasets = [("corrupt.npz", "corrupt"), ("truncated.npz", "truncated.npz"),
                ("array.npy", "single .npy"), ("random.npz", "not a zip"),
                ("empty.npz", "empty.npz"), ("pickled.npz", "pickled.npz"),
                ("object.npz", "pickled data"), ("no_label.npz", "missing arrays"),
                ("inf.npz", "infinite"), ("partial_nan.npz", "partly NaN"),
                ("bad_label.npz", "label of reach 2"), ("bad_scene.npz", "bad scene"),
                ("bad_offsets.npz", "offsets"), ("backwards_t.npz", "not strictly increasing"),
                ("dir", "directory"), ("missing.npz", "no such dataset file")]
    cases = [(f"dataset:{name}", ev("--dataset", name), needle) for name, needle in datasets]
    cases += [(f"train-dataset:{name}",
               lambda f, n=name: ["train", "prosthesis-hmm", "--dataset", str(f[n]), "--out",
                                  str(f["dir"] / "bank.npz")], needle)
              for name, needle in datasets[:4]]
    scenarios = [("misspelt.yaml", "sed"), ("wrong_type.yaml", "seed"),
                 ("malformed.yaml", "malformed YAML"), ("nonutf8.yaml", "nonutf8.yaml"),
                 ("frame_rate0.yaml", "frame_rate"), ("frame_rate_neg.yaml", "frame_rate"),
                 ("replay999.yaml", "source.reach"), ("replay_neg.yaml", "source.reach"),
                 ("replay_empty.yaml", "needs a dataset"),
                 ("replay_missing.yaml", "nowhere.npz"),
                 ("sg.yaml", "prefilter.order"), ("duration.yaml", "duration"),
                 ("window0.yaml", "prefilter.window"), ("unknown_tag.yaml", "Kalman"),
                 ("scene_missing.yaml", "no_such_scene"), ("hmm_missing.yaml", "no_model.npz"),
                 ("hmm_garbage.yaml", "random.npz"), ("particles0.yaml", "num_particles"),
                 ("heading0.yaml", "frames"), ("beta_neg.yaml", "beta"),
                 ("uses_coincident.yaml", "coincident"), ("uses_one_item.yaml", "item"),
                 ("uses_zero_normal.yaml", "normal"),
                 ("uses_scene_malformed.yaml", "scene_malformed.yaml")]
    cases += [(f"scenario:{name}", sim(name), needle) for name, needle in scenarios]
    cases += [(f"config:{name}", ev("--config", name), needle) for name, needle in
              [("frame_rate0.yaml", "frame_rate"), ("misspelt.yaml", "sed")]]
    cases += [(f"teleop:{name}", sim(name, "teleop"), needle) for name, needle in
              [("teleop_misspelt.yaml", "durration"), ("teleop_malformed.yaml", "malformed"),
               ("teleop_negative.yaml", "duration"), ("nonutf8.yaml", "nonutf8.yaml"),
               ("teleop_reordered.yaml", "trained on symbols of the signals")]]
    good = ("--dataset", "good.npz")
    cases += [
        ("cli:estimator", ev(*good, estimator="kalman"), "invalid choice"),
        ("cli:folds0", ev(*good, "--folds", "0", estimator="hmm"), "--folds"),
        ("cli:folds1", ev(*good, "--folds", "1", estimator="hmm"), "--folds"),
        ("cli:folds500", ev(*good, "--folds", "500", estimator="hmm"), "at most"),
        ("cli:warmup", ev(*good, "--warmup", "-1"), "--warmup"),
        ("cli:jobs", ev(*good, "--jobs", "0"), "--jobs"),
        ("cli:cv-with-test", ev(*good, "--test", "good.npz", "--cv", "subject"), "--cv"),
        ("cli:model-with-pf", ev(*good, "--model", "good.npz", estimator="pf"), "HMM bank"),
        ("cli:trained-missing", ev(*good, "--trained-model", "nowhere.npz", estimator="hmm"),
         "nowhere.npz"),
        ("cli:figures-file", ev(*good, "--figures", "figures_file"), "not a directory"),
        ("cli:config-other", ev(*good, "--config", "config_hmm.yaml", estimator="pf"),
         "HmmBank"),
        ("cli:other-scene", ev(*good, "--test", "other_scene.npz"), "another scene"),
        ("cli:every0", lambda f: ["simulate", "prosthesis", "--every", "0"], "--every"),
        ("cli:every-neg", lambda f: ["simulate", "prosthesis", "--every", "-2"], "--every"),
        ("cli:hold", lambda f: ["simulate", "prosthesis", "--hold", "1"], "--realtime"),
        ("cli:hold-neg", lambda f: ["simulate", "prosthesis", "--realtime", "--hold", "-1"],
         "--hold"),
        ("dataset:out-suffix", lambda f: ["dataset", "prosthesis", "--out",
                                          str(f["dir"] / "d.txt")], ".npz"),
        ("dataset:out-under-file", lambda f: ["dataset", "prosthesis", "--out",
                                              str(f["figures_file"] / "d.npz")],
         "not a directory"),
        ("dataset:subjects0", lambda f: ["dataset", "prosthesis", "--out",
                                         str(f["dir"] / "zero.npz"), "--subjects", "0"],
         "subject"),
        ("csv:no-header", lambda f: ["dataset", "import", str(f["no_header.csv"]), "--scene",
                                     "prosthesis_scene.yaml", "--out",
                                     str(f["dir"] / "imp.npz")], "header"),
        ("csv:bad-cell", lambda f: ["dataset", "import", str(f["bad_cell.csv"]), "--scene",
                                    "prosthesis_scene.yaml", "--out",
                                    str(f["dir"] / "imp.npz")], "row 3"),
        ("csv:missing", lambda f: ["dataset", "import", str(f["dir"] / "none.csv"), "--scene",
                                   "prosthesis_scene.yaml", "--out",
                                   str(f["dir"] / "imp.npz")], "none.csv"),
        ("split:unknown-subject", lambda f: ["dataset", "split", str(f["good.npz"]),
                                             "--test-subjects", "7", "--train",
                                             str(f["dir"] / "a.npz"), "--test",
                                             str(f["dir"] / "b.npz")], "7"),
        ("export:missing", lambda f: ["dataset", "export", str(f["dir"] / "none.npz"), "--csv",
                                      str(f["dir"] / "out.csv")], "none.npz"),
        ("train:folds1", lambda f: ["train", "prosthesis-hmm", "--dataset", str(f["good.npz"]),
                                    "--out", str(f["dir"] / "bank.npz"), "--folds", "1"],
         "--folds"),
        ("train:warmup", lambda f: ["train", "prosthesis-hmm", "--dataset", str(f["good.npz"]),
                                    "--out", str(f["dir"] / "bank.npz"), "--warmup", "-1"],
         "--warmup"),
        ("train-teleop:sequences", lambda f: ["train", "teleop-hmm", "--out",
                                              str(f["dir"] / "t.npz"), "--sequences", "1"],
         "--sequences"),
        ("train-teleop:out-under-file", lambda f: ["train", "teleop-hmm", "--out",
                                                   str(f["figures_file"] / "t.npz")],
         "not a directory"),
        ("train-teleop:json-dir", lambda f: ["train", "teleop-hmm", "--out",
                                             str(f["dir"] / "t.npz"), "--json", str(f["dir"])],
         "--json"),
        ("train:checkpoint-file", lambda f: ["train", "prosthesis-hmm", "--dataset",
                                             str(f["good.npz"]), "--out",
                                             str(f["dir"] / "bank.npz"), "--checkpoint",
                                             str(f["figures_file"])], "--checkpoint"),
        ("train:figures-file", lambda f: ["train", "prosthesis-hmm", "--dataset",
                                          str(f["good.npz"]), "--out",
                                          str(f["dir"] / "bank.npz"), "--figures",
                                          str(f["figures_file"])], "--figures"),
        ("train:out-dir", lambda f: ["train", "prosthesis-hmm", "--dataset", str(f["good.npz"]),
                                     "--out", str(f["dir"])], "--out"),
        ("teleop-eval:json-under-file", lambda f: ["evaluate", "teleop", "--json",
                                                   str(f["figures_file"] / "r.json")],
         "not a directory"),
        ("teleop-eval:figures-file", lambda f: ["evaluate", "teleop", "--figures",
                                                str(f["figures_file"])], "--figures"),
        ("bench:json-dir", lambda f: ["bench", "--json", str(f["dir"])], "--json"),
        ("export:csv-under-file", lambda f: ["dataset", "export", str(f["good.npz"]), "--csv",
                                             str(f["figures_file"] / "out.csv")],
         "not a directory"),
        ("import:out-dir", lambda f: ["dataset", "import", str(f["bad_cell.csv"]), "--scene",
                                      "prosthesis_scene.yaml", "--out", str(f["dir"])],
         "--out"),
        ("split:train-under-file", lambda f: ["dataset", "split", str(f["good.npz"]),
                                              "--test-subjects", "1", "--train",
                                              str(f["figures_file"] / "a.npz"), "--test",
                                              str(f["dir"] / "b.npz")], "--train"),
        ("cli:html-under-file", lambda f: ["simulate", "prosthesis", "--html",
                                           str(f["figures_file"] / "p.html")],
         "not a directory"),
        ("teleop-eval:model-missing", lambda f: ["evaluate", "teleop", "--model",
                                                 str(f["dir"] / "nomodel.npz")], "nomodel.npz"),
        ("teleop-eval:model-garbage", lambda f: ["evaluate", "teleop", "--model",
                                                 str(f["random.npz"])], "random.npz"),
        ("teleop-eval:scenario", lambda f: ["evaluate", "teleop", "--scenario",
                                            str(f["teleop_misspelt.yaml"])], "durration"),
        ("teleop-eval:gaussian-scenario", lambda f: [
            "evaluate", "teleop", "--scenario",
            str(model_path("teleop_gaussian_scenario.yaml"))], "would be ignored"),
        ("grasp:estimator", lambda f: ["evaluate", "grasp", "--dataset", str(f["good.npz"]),
                                       "--estimator", "pf,psychic"], "psychic"),
        ("grasp:dataset-missing", lambda f: ["evaluate", "grasp", "--dataset",
                                             str(f["dir"] / "none.npz")], "none.npz"),
        ("grasp:reach", lambda f: ["evaluate", "grasp", "--dataset", str(f["good.npz"]),
                                   "--estimator", "oracle", "--reach", "99"], "--reach"),
        ("grasp:folds", lambda f: ["evaluate", "grasp", "--dataset", str(f["good.npz"]),
                                   "--folds", "1"], "--folds"),
        ("grasp:json-dir", lambda f: ["evaluate", "grasp", "--dataset", str(f["good.npz"]),
                                      "--json", str(f["dir"])], "--json"),
        ("assistance:duration", lambda f: ["evaluate", "assistance", "--duration", "-1"],
         "--duration"),
        ("assistance:seeds", lambda f: ["evaluate", "assistance", "--seeds", "1,x"], "--seeds"),
        ("assistance:too-short", lambda f: ["evaluate", "assistance", "--duration", "2",
                                            "--seeds", "1"], "longer --duration"),
        ("assistance:json-under-file", lambda f: ["evaluate", "assistance", "--json",
                                                  str(f["figures_file"] / "r.json")],
         "not a directory"),
        ("assistance:figures-file", lambda f: ["evaluate", "assistance", "--figures",
                                               str(f["figures_file"])], "--figures"),
        ("assistance:scenario", lambda f: ["evaluate", "assistance", "--scenario",
                                           str(f["teleop_misspelt.yaml"])], "durration"),
        ("assistance:source", lambda f: ["evaluate", "assistance", "--scenario",
                                         str(f["teleop_bad_source.yaml"])], "allways"),
        ("grasp:timing", lambda f: ["evaluate", "grasp", "--dataset", str(f["good.npz"]),
                                    "--config", str(f["bad_timing.yaml"])],
         "controller.timing"),
        ("grasp:clearance-in-cm", lambda f: ["evaluate", "grasp", "--dataset", str(f["good.npz"]),
                                             "--config", str(f["clearance_cm.yaml"])],
         "metres, not centimetres?"),
    ]

    def imported(name, *extra, scene="prosthesis_scene.yaml", out="imp.npz"):
        return lambda f: ["dataset", "import", str(f[name]), "--scene", scene, "--out",
                          str(f["dir"] / out), *extra]

    cases += [  # issue 24: wrong data that looks right, and early, named errors
        ("import:millimetres", imported("mm.csv"), "positions in millimetres? x0.001"),
        ("import:milliseconds", imported("ms.csv"), "times in milliseconds? x0.001"),
        ("import:epoch", imported("epoch.csv"), "--rebase-time"),
        ("import:other-scene", imported("good.csv", scene="surround_scene.yaml"),
         "does not fit the scene"),
        ("import:out-suffix", imported("good.csv", out="imp.txt"), "ends in .npz"),
        ("dataset:millimetres", ev("--dataset", "mm.npz"), "mm.npz: the hands are"),
        ("test:millimetres", ev(*good, "--test", "mm.npz"), "mm.npz: the hands are"),
        ("dataset:float-subject", ev("--dataset", "half_subject.npz"), "integer ids"),
        ("scenario:replay-millimetres", sim("replay_mm.yaml"), "unchecked: true"),
        ("scenario:replay-other-scene", sim("replay_other_scene.yaml"),
         "is not the scene source: !Replay"),
        ("scenario:duplicate-key", sim("duplicate.yaml"), "'seed' appears twice"),
        ("scenario:fast-camera", sim("fast_camera.yaml"), "tracker: frame_rate: 100000 Hz"),
        ("scenario:far-item", sim("uses_far_item.yaml"), "within 100 m"),
        ("cli:warmup-everything", ev(*good, "--warmup", "100000"), "--warmup: 100000 frames"),
        ("limits:memory", sim("particles1e9.yaml"), "559 GiB"),
        ("limits:time", sim("particles1e7.yaml"), "--no-limits"),
        ("limits:evaluate", ev(*good, "--config", "particles1e7.yaml", estimator="pf"),
         "pf on"),
        ("limits:grasp", lambda f: ["evaluate", "grasp", "--dataset", str(f["good.npz"]),
                                    "--config", str(f["particles1e7.yaml"])], "--no-limits"),
        ("limits:teleop", sim("teleop_forever.yaml", "teleop"), "duration: 1e+09 s"),
        ("limits:assistance", lambda f: ["evaluate", "assistance", "--duration", "1e6"],
         "--no-limits"),
        ("train-teleop:out-suffix", lambda f: ["train", "teleop-hmm", "--out",
                                               str(f["dir"] / "t.txt")], "ends in .npz"),
    ]
    return cases


CASES = _cases()
#: Files a failed command must not leave behind.
OUTPUTS = ("bank.npz", "d.txt", "zero.npz", "imp.npz", "imp.txt", "a.npz", "b.npz", "out.csv",
           "t.npz", "t.txt")


def test_the_table_is_large():
    assert len(CASES) >= 50


@pytest.mark.parametrize("name, argv, needle", CASES, ids=[c[0] for c in CASES])
def test_hostile_input_is_one_line_and_exit_2(files, capsys, name, argv, needle):
    try:
        code = cli.main(argv(files))
    except SystemExit as e:  # argparse's own errors
        code = e.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.count("\n") == 0, err
    assert needle in err, err
    assert "Traceback" not in err
    left = [o for o in OUTPUTS if (files["dir"] / o).exists()]
    assert left == [], f"{name} left {left}"


def test_a_missing_output_folder_is_made(files, tmp_path):
    """Outputs may go into folders that do not exist yet (made after the work, where
    the checks before it allowed them), never over a file or into one."""
    csv = tmp_path / "new" / "deeper" / "out.csv"
    train, test = tmp_path / "split" / "a.npz", tmp_path / "split" / "b" / "c.npz"
    assert cli.main(["dataset", "export", str(files["good.npz"]), "--csv", str(csv)]) == 0
    assert cli.main(["dataset", "split", str(files["good.npz"]), "--test-subjects", "1",
                     "--train", str(train), "--test", str(test)]) == 0
    assert csv.is_file() and train.is_file() and test.is_file()


def test_a_refused_command_makes_no_output_folder(tmp_path, capsys):
    """The folder of an output is made when the output is written, not before the work."""
    out = tmp_path / "new" / "d.npz"
    assert cli.main(["dataset", "prosthesis", "--out", str(out), "--scene", "no_such_scene"]) == 2
    assert "no_such_scene" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
