"""The prosthesis evaluation: held-out modes, shared warm-up, baselines, bad input."""

import dataclasses
import json

import numpy as np
import pytest

from intentsim.diagrams.commands import cli
from intentsim.diagrams.prosthesis import evaluation as ev
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.prosthesis.hmm_fit import train_bank
from intentsim.diagrams.shared import compute


def evaluate(dataset, estimator, scenario=None, **options):
    request = ev.EvaluationRequest(estimator, dataset, scenario or ps.ProsthesisScenario(),
                                   **options)
    return ev.evaluate(request)


@pytest.fixture(scope="module")
def dataset():
    return generate_prosthesis_dataset(num_subjects=3, reaches_per_subject=4, seed=0)


@pytest.fixture(scope="module")
def small_model(dataset, tmp_path_factory):
    """A cheap bank configuration (O(1), 2 states, 1 restart) to train in folds."""
    reaches = range(dataset.num_reaches)
    bank = train_bank([dataset.reach(r)[0] for r in reaches],
                      [dataset.reach(r)[1] for r in reaches], dataset.label, dataset.scene,
                      1, 2, 1, seed=0)
    path = tmp_path_factory.mktemp("model") / "small.npz"
    bank.save(path)
    return path


def test_pf_table_carries_the_baselines_on_the_same_reaches(dataset):
    result, runs = evaluate(dataset, "pf")
    assert set(result["baselines"]) == {"nearest", "heading", "goal-inference"}
    # the evaluated method's warm-up (the PF's T+Q) is every method's
    assert result["warmup"] == 25 == result["declared_warmup"]["pf"]
    for name in ("pf", *ev.BASELINES):
        assert [r["reach"] for r in runs[name]] == list(range(dataset.num_reaches))
    # Hand-counted from the runs: per reach, the share of frames from the basis's start
    # (0, S // 4, S // 2), but not before frame 25, that name the intended item; then
    # the mean over reaches.
    for name, table in (("pf", result), *result["baselines"].items()):
        for basis, quarters in (("100", 0), ("75", 1), ("50", 2)):
            shares = []
            for run in runs[name]:
                predicted = np.asarray(run["predicted"], dtype=int)
                first = max(quarters * len(predicted) // 4, 25)
                shares.append(np.mean(predicted[first:] == dataset.label[run["reach"]]))
            assert table["accuracy"][basis] == pytest.approx(np.mean(shares), abs=1e-12)
    assert result["accuracy"]["50"] > 0.5  # the PF is right on most of a reach's end
    assert result["baselines"]["nearest"]["tta_nrmse"]["100"] is None
    assert result["baselines"]["heading"]["tta_nrmse"]["100"] is not None
    assert result["cv"] == "item" and result["n_excluded"] == 0


def test_warmup_excludes_short_reaches_and_names_them(dataset):
    lengths = np.diff(dataset.offsets)
    warmup = int(np.sort(lengths)[1])  # the two shortest reaches have no frame left
    result, _ = evaluate(dataset, "nearest", warmup=warmup, baselines=())
    excluded = [int(r) for r in np.flatnonzero(lengths <= warmup)]
    assert result["excluded_reaches"] == excluded and result["n_excluded"] >= 2
    assert result["reaches_counted"]["100"] == dataset.num_reaches - len(excluded)
    assert "excluded" in ev.format_table(result)


def test_early_prediction_reads_each_reach_at_its_fraction(dataset):
    result, runs = evaluate(dataset, "nearest", baselines=())
    labels = dataset.label
    for key, frame in (("1.0", lambda s: s - 1), ("0.5", lambda s: -(-s // 2) - 1)):
        right = [run["predicted"][frame(len(run["predicted"]))] == labels[run["reach"]]
                 for run in runs["nearest"]]
        assert result["observed"][key]["accuracy"] == pytest.approx(np.mean(right))
    # the nearest item is right at the end of every reach and wrong at its start
    assert result["observed"]["1.0"]["accuracy"] == 1.0
    assert result["decision_time"]["never_settled"] == 0.0
    assert 0.0 < result["decision_time"]["median_fraction"] < 1.0


def test_a_baseline_alone_uses_its_own_warmup(dataset):
    result, _ = evaluate(dataset, "nearest", baselines=())
    assert result["warmup"] == result["declared_warmup"]["nearest"] < 25


def test_the_baselines_beside_a_method_do_not_change_its_number(dataset):
    """The default warm-up is the evaluated method's own, not the largest of the table's
    (nearest declares 0 frames, heading 5: with heading beside it nearest was scored from
    frame 5)."""
    alone, _ = evaluate(dataset, "nearest", baselines=())
    beside, _ = evaluate(dataset, "nearest")
    assert beside["declared_warmup"]["heading"] > beside["warmup"] == alone["warmup"]
    assert beside["accuracy"] == alone["accuracy"]
    heading, _ = evaluate(dataset, "heading", baselines=())
    assert heading["accuracy"] != beside["baselines"]["heading"]["accuracy"]  # from frame 0


def test_a_warmup_that_leaves_nothing_to_score_is_refused(dataset):
    longest = int(np.diff(dataset.offsets).max())
    with pytest.raises(ev.RequestError, match=f"longest reach has {longest}"):
        evaluate(dataset, "nearest", warmup=longest, baselines=())


def test_subject_cv_tests_every_reach_once_on_banks_that_never_saw_its_subject(
        dataset, small_model, monkeypatch):
    trained_subjects = []
    original = ev.TRAINERS["hmm"].train

    def spy(data, reaches, config, seed, path, note=None):
        trained_subjects.append(set(data.subject[np.asarray(reaches)].tolist()))
        return original(data, reaches, config, seed, path, note)

    monkeypatch.setitem(ev.TRAINERS, "hmm", dataclasses.replace(ev.TRAINERS["hmm"], train=spy))
    result, runs = evaluate(dataset, "hmm", model=small_model, cv="subject", folds=3,
                            baselines=())
    assert result["cv"] == "subject" and result["hmm_config"]["folds"] == 3
    assert [r["reach"] for r in runs["hmm"]] == list(range(dataset.num_reaches))
    # three folds, each trained on two subjects: every subject held out exactly once
    assert sorted(tuple(sorted({0, 1, 2} - s)) for s in trained_subjects) == [(0,), (1,), (2,)]


def test_trained_model_is_scored_without_training(dataset, small_model, monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("--trained-model must not train")

    monkeypatch.setitem(ev.TRAINERS, "hmm", dataclasses.replace(ev.TRAINERS["hmm"], train=fail))
    monkeypatch.setattr(ev, "train_bank", fail)
    result, runs = evaluate(dataset, "hmm", trained_model=small_model, baselines=())
    assert result["hmm_config"] == {"trained_model": str(small_model)}
    assert len(runs["hmm"]) == dataset.num_reaches


def test_test_file_trains_on_the_dataset_and_scores_the_test_set(dataset, small_model):
    train, test = dataset.subset(range(8)), dataset.subset(range(8, 12))
    result, runs = evaluate(train, "hmm", model=small_model, test=test, warmup=5)
    assert result["n_reaches"] == 4 and result["warmup"] == 5
    assert all(len(r) == 4 for r in runs.values())
    assert result["trained_on_test"] is False and result["reaches_in_training"] == 0
    assert "warning" not in ev.format_table(result)


def test_scoring_a_model_on_reaches_it_was_trained_on_is_said(dataset, small_model, tmp_path):
    """By the reach fingerprints the training commands record: the same file, a split of
    it, or the training file given again as --test."""
    train = dataset.subset(range(8))
    train.save(tmp_path / "train.npz")
    dataset.save(tmp_path / "all.npz")
    model = tmp_path / "goal.npz"
    assert cli.main(["train", "prosthesis-goal", "--dataset", str(tmp_path / "train.npz"),
                     "--out", str(model)]) == 0
    result, _ = evaluate(dataset, "goal-filter", trained_model=model, baselines=())
    assert result["trained_on_test"] is True and result["reaches_in_training"] == 8
    assert ev.format_table(result).startswith("warning: 8 of 12 scored reaches are in the "
                                              "model's training set")
    held_out, _ = evaluate(dataset.subset(range(8, 12)), "goal-filter", trained_model=model,
                           baselines=())
    assert held_out["trained_on_test"] is False
    again, _ = evaluate(train, "goal-filter", test=train, baselines=())
    assert again["trained_on_test"] is True and again["reaches_in_training"] == 8
    untracked, _ = evaluate(dataset, "hmm", trained_model=small_model, baselines=())
    assert untracked["trained_on_test"] is None  # a bank that recorded no fingerprints


@pytest.mark.parametrize("kwargs, field, message", [
    ({"estimator": "hmm", "cv": "item", "trained_model": "x.npz"}, "cv", "held-out"),
    ({"estimator": "pf", "model": "x.npz"}, "model", "HMM bank"),
    ({"estimator": "pf", "trained_model": "x.npz"}, "trained_model", "HMM bank"),
    ({"estimator": "hmm", "model": "a.npz", "trained_model": "b.npz"}, "model", "not both"),
    ({"estimator": "pf", "warmup": -1}, "warmup", ">= 0"),
    ({"estimator": "hmm", "folds": 0}, "folds", ">= 2"),
    ({"estimator": "hmm", "folds": 500}, "folds", "at most"),
    ({"estimator": "kalman"}, "estimator", "unknown estimator"),
    ({"estimator": "pf", "baselines": ("kalman",)}, "baselines", "kalman"),
])
def test_bad_requests_are_refused_when_made(dataset, kwargs, field, message, monkeypatch):
    monkeypatch.setattr(ev, "run_reaches", None)  # nothing may run
    estimator = kwargs.pop("estimator")
    kwargs.setdefault("baselines", ())
    with pytest.raises(ev.RequestError, match=message) as error:
        ev.EvaluationRequest(estimator, dataset, **kwargs)
    assert error.value.field == field
    # the library names its fields, a command its flags
    assert str(error.value).startswith(f"{field}: ")
    assert error.value.as_option().startswith(f"--{field.replace('_', '-')}: ")


def test_a_config_naming_another_estimator_is_an_error(dataset):
    scenario = ps.ProsthesisScenario(estimator=ps.HmmBank())
    with pytest.raises(ev.RequestError, match="HmmBank.*'pf'"):
        ev.EvaluationRequest("pf", dataset, scenario, baselines=())


def test_one_engine_runs_every_method(dataset, monkeypatch):
    """The engine given is the one every method's reaches run on (none is made inside)."""
    engine = compute.Engine(1)
    used = []
    original = ev.run_reaches

    def spy(scenario, data, reaches, eng=None, **kwargs):
        used.append(eng)
        return original(scenario, data, reaches, eng, **kwargs)

    monkeypatch.setattr(ev, "run_reaches", spy)
    evaluate_request = ev.EvaluationRequest("nearest", dataset, baselines=("heading",))
    ev.evaluate(evaluate_request, engine)
    assert used == [engine, engine]


def test_cli_writes_the_json_keys(dataset, tmp_path, capsys):
    path = tmp_path / "d.npz"
    dataset.save(path)
    out = tmp_path / "out.json"
    assert cli.main(["evaluate", "prosthesis", "--estimator", "heading", "--dataset",
                     str(path), "--jobs", "1", "--warmup", "25", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    for key in ("estimator", "n_reaches", "accuracy", "tta_nrmse", "confusion", "warmup", "cv",
                "test_dataset", "n_excluded", "baselines"):
        assert key in report
    assert set(report["accuracy"]) == {"100", "75", "50"}
    assert report["warmup"] == 25 and report["test_dataset"] is None
    for table in (report, *report["baselines"].values()):  # early prediction, every method
        assert list(table["observed"]) == [f"{k / 10:.1f}" for k in range(1, 11)]
        assert set(table["observed"]["0.3"]) == {"accuracy", "tta_nrmse"}
        assert set(table["decision_time"]) == {"median_fraction", "never_settled"}

    printed = capsys.readouterr().out
    assert "heading" in printed and "goal-inference" in printed
    assert "fraction of the reach observed" in printed


def test_cli_rejects_a_figures_file_before_evaluating(tmp_path, capsys):
    blocker = tmp_path / "figs"
    blocker.write_text("")
    assert cli.main(["evaluate", "prosthesis", "--estimator", "pf", "--figures",
                     str(blocker)]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_a_configuration_trains_on_a_scene_of_any_number_of_items(small_model):
    """--model names a configuration (feature set, N_M, N_B), not a bank's classes: the
    four-item bank's configuration trains a six-item bank on the surround world."""
    six = generate_prosthesis_dataset(world="surround", num_subjects=2, reaches_per_subject=6,
                                      seed=0)
    train, test = (six.subset(np.flatnonzero(six.subject == s)) for s in (0, 1))
    result, runs = evaluate(train, "hmm", model=small_model, test=test, warmup=5,
                            baselines=())
    assert six.scene.num_items == 6 and result["n_reaches"] == test.num_reaches
    assert result["hmm_config"]["feature_set"] == 1 and result["hmm_config"]["n_states"] == 2
    assert np.array(runs["hmm"][0]["probabilities"]).shape[1] == 6
    assert max(int(np.max(run["predicted"])) for run in runs["hmm"]) <= 5


def test_the_goal_filter_is_fitted_per_fold_on_other_subjects_only(dataset, monkeypatch):
    """--estimator goal-filter --cv subject: every reach is scored by a filter fitted on the
    other subjects' reaches (none of its own subject's), from frame 1 on."""
    fitted = []
    original = ev.TRAINERS["goal-filter"].train

    def spy(data, reaches, config, seed, path, note=None):
        fitted.append(set(data.subject[np.asarray(reaches)].tolist()))
        return original(data, reaches, config, seed, path, note)

    monkeypatch.setitem(ev.TRAINERS, "goal-filter",
                        dataclasses.replace(ev.TRAINERS["goal-filter"], train=spy))
    result, runs = evaluate(dataset, "goal-filter", cv="subject", folds=3, warmup=1)
    assert result["goal_filter_config"]["folds"] == 3 and result["cv"] == "subject"
    assert [r["reach"] for r in runs["goal-filter"]] == list(range(dataset.num_reaches))
    held_out = [{0, 1, 2} - s for s in fitted]
    assert sorted(held_out, key=min) == [{0}, {1}, {2}]
    assert result["declared_warmup"]["goal-filter"] == 1
    assert result["tta_nrmse"]["100"] is not None


def test_a_layout_free_method_trains_on_one_table_and_is_scored_on_another(dataset):
    """--test of another scene: refused for a per-item method, accepted for the goal filter
    (fitted on the four-item paper table, scored on the six-item surround world)."""
    six = generate_prosthesis_dataset(world="surround", num_subjects=1, reaches_per_subject=6,
                                      seed=0)
    with pytest.raises(ev.RequestError, match="another scene"):
        ev.EvaluationRequest("hmm", dataset, test=six, baselines=())
    result, runs = evaluate(dataset, "goal-filter", test=six, warmup=1, baselines=())
    assert result["n_reaches"] == six.num_reaches and result["cv"] is None
    assert np.array(runs["goal-filter"][0]["probabilities"]).shape[1] == 6
