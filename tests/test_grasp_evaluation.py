"""The grasp evaluation: per-reach metrics, the replay of the loop, the command."""

import dataclasses
import json

import numpy as np
import pytest

from intentsim.diagrams.commands import cli
from intentsim.diagrams.prosthesis import evaluation
from intentsim.diagrams.prosthesis import grasp_evaluation as grasp
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram
from intentsim.systems.prosthesis import grasp_controller_core as controller_core
from intentsim.systems.prosthesis.scene import make_scene, scene_from_yaml

SCENE = make_scene(["cup", "card"], [[-0.1, 0.0, -0.1], [0.1, 0.0, -0.1]],
                   grasps=["power", "lateral"], widths=[0.07, 0.01])


@pytest.fixture(scope="module")
def tiny():
    return generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=2, seed=0)


def test_reach_scores_by_hand():
    times = np.arange(6) * 0.1
    aperture = np.array([0.1, 0.1, 0.08, 0.06, 0.02, 0.01])
    grip = np.array([-1, 2, 2, 2, 2, 2])
    s = grasp.reach_scores(times, grip, aperture, 0.35, 1, SCENE)
    # closed at aperture <= 0.015: between 0.4 (0.02) and 0.5 (0.01), at 0.45
    assert s["closing_time_error_s"] == pytest.approx(0.10)
    assert s["aperture_error_m"] == pytest.approx(0.04 - 0.01)
    assert s["right_grip"] and s["success"]
    late = grasp.reach_scores(times, grip, aperture, 0.25, 1, SCENE)
    assert late["closing_time_error_s"] == pytest.approx(0.2) and not late["success"]
    wrong = grasp.reach_scores(times, np.zeros(6, int), aperture, 0.35, 1, SCENE)
    assert not wrong["right_grip"] and not wrong["success"]
    cup = grasp.reach_scores(times, grip, aperture, 0.35, 0, SCENE)  # 0.07: closed at 0.075
    assert cup["closing_time_error_s"] == pytest.approx(0.225 - 0.35)  # 0.2 + 0.1 * 5/20
    open_hand = grasp.reach_scores(times, grip, np.full(6, 0.1), 0.35, 0, SCENE)
    assert open_hand["closing_time_error_s"] is None and not open_hand["success"]
    table = grasp.aggregate([s, late, open_hand])
    assert table["success_rate"] == pytest.approx(1 / 3) and table["never_closed"] == 1
    assert table["closing_time_error_s"] == pytest.approx(0.15)


def test_parse_methods():
    assert grasp.parse_methods(None) == list(grasp.METHODS)
    assert grasp.parse_methods(["oracle,pf", "hmm"]) == ["pf", "hmm", "oracle"]
    with pytest.raises(ValueError, match="psychic"):
        grasp.parse_methods(["psychic"])


@pytest.mark.parametrize("name", ["oracle", "nearest", "pf"])
def test_replay_of_the_cores_is_the_diagram(tiny, name):
    assert_replay_is_the_diagram(grasp.method_scenario(name, ps.ProsthesisScenario()),
                                 tiny, 0)


def assert_replay_is_the_diagram(scenario, dataset, reach):
    """The replay of the cores logs what the diagram logs; returns the diagram's run."""
    run = evaluation.run_reach(scenario, dataset, reach, post_time=grasp.POST_ARRIVAL_S)
    config = scenario.controller
    plan = controller_core.GraspPlan.of(dataset.scene, config.hand,
                                        period=scenario.tracker.period)
    grip, aperture = grasp.replay(run, plan, config, config.hand, scenario.tracker.period)
    np.testing.assert_array_equal(grip, run["grip"])
    np.testing.assert_allclose(aperture, run["aperture"], atol=1e-12)
    return run


def test_evaluate_grasp_command_on_a_tiny_dataset(tiny, tmp_path, capsys):
    path = tmp_path / "tiny.npz"
    tiny.save(path)
    out = tmp_path / "grasp.json"
    code = cli.main(["evaluate", "grasp", "--dataset", str(path), "--estimator",
                     "oracle,nearest", "--estimator", "heading", "--jobs", "1", "--json",
                     str(out), "--figures", str(tmp_path / "fig")])
    assert code == 0
    printed = capsys.readouterr().out
    result = json.loads(out.read_text())
    assert result["world"] == "paper" and result["n_reaches"] == 2
    assert set(result["success_rate"]) == {"heading", "nearest", "oracle"}
    assert result["success_rate"]["oracle"] == 1.0
    assert abs(result["closing_time_error_s"]["oracle"]) < 1 / 30 + 1e-9
    for name in ("heading", "nearest", "oracle"):
        assert any(line.startswith(name) for line in printed.splitlines())
    assert (tmp_path / "fig" / "grasp_reach0.png").stat().st_size > 0


def test_pf_is_not_applicable_on_a_plane_free_world():
    surround = ps.resolve_scene("surround")
    assert "plane" in grasp.not_applicable("pf", surround)
    assert grasp.not_applicable("pf3d", surround) is None


KINEMATIC = ps.ProsthesisScenario(controller=ps.GraspController(
    timing="kinematic", tau_gain=2.5, contact_distance=0.04, tau_window=6))


def test_the_oracle_keeps_the_true_time_to_arrive_in_every_timing():
    for timing in ("kinematic", "fused"):
        scenario = ps.ProsthesisScenario(controller=ps.GraspController(timing=timing))
        assert grasp.method_scenario("oracle", scenario).controller.timing == "estimate"
        assert grasp.method_scenario("pf", scenario).controller.timing == timing
        # and a scenario written by hand: the builder times the oracle by the truth too
        built = build_prosthesis_diagram(dataclasses.replace(
            scenario, estimator=ps.Oracle(), prefilter=ps.NoPrefilter()))
        assert built.controller.params.timing == "estimate"
        assert built.controller.params.closing_margin == 0.0
        assert built.controller.params.approach_distance == np.inf  # the truth needs no gate
        assert grasp.method_scenario("pf", scenario).controller.approach_distance == 0.12


def test_kinematic_replay_is_the_diagram_and_tune_chooses_a_timing(tiny):
    run = assert_replay_is_the_diagram(grasp.method_scenario("pf", KINEMATIC), tiny, 1)
    grid = {**grasp.TUNING_GRID, "confidence": (0.6,), "closing_margin": (0.0,),
            "tau_gain": (1.0, 2.5), "contact_distance": (0.04,), "tau_window": (6,),
            "closing_margin_kinematic": (0.0, 0.05), "fit_window": (45,),
            "closing_margin_fit": (0.0, 0.1, 0.2)}
    tuning = grasp.tune({"pf": [run]}, tiny, KINEMATIC, grid=grid, subjects=(0,))
    assert tuning["chosen"]["timing"] in controller_core.GraspControllerParams.TIMINGS
    # kinematic and fused at two gains and two margins each, minimum jerk at three margins
    assert len(tuning["grid_kinematic"]) == 2 * 2 * 2 + 3
    # the confidence is chosen again at a timing other than the estimate's
    assert ("grid_confidence" in tuning) == (tuning["chosen"]["timing"] != "estimate")
    assert [p["confidence"] for p in tuning.get("grid_confidence", [{"confidence": 0.6}])] == [
        0.6]
    assert grasp.format_timing_choice(tuning)[0].startswith("  timing estimate")
    # then the pre-close: every clearance at every margin of the chosen timing's grid
    margins = {"estimate": (0.0,), "kinematic": (0.0, 0.05), "fused": (0.0, 0.05),
               "minimum_jerk": (0.0, 0.1, 0.2)}[tuning["chosen"]["timing"]]
    assert len(tuning["grid_preclose"]) == len(grid["preclose_clearance"]) * len(margins)
    assert {p["closing_margin"] for p in tuning["grid_preclose"]} == set(margins)
    chosen = tuning["chosen"]["preclose_clearance"]
    assert chosen == np.inf or chosen in grid["preclose_clearance"]


def test_preclose_replay_is_the_diagram(tiny):
    clearance = 0.015
    scenario = ps.ProsthesisScenario(controller=ps.GraspController(
        preclose_clearance=clearance))
    run = assert_replay_is_the_diagram(grasp.method_scenario("pf", scenario), tiny, 0)
    width = tiny.scene.item_widths[int(tiny.label[0])]
    assert width + clearance < 0.1
    # the hand rests pre-closed at width + clearance before it closes on the width
    plateau = np.isclose(run["aperture"], width + clearance, atol=1e-4)
    closed = np.flatnonzero(run["aperture"] <= width + 0.005)
    assert plateau.any() and closed.size and np.flatnonzero(plateau)[0] < closed[0]


def test_tune_without_a_timed_method_keeps_the_configured_preclose(tiny):
    run = assert_replay_is_the_diagram(grasp.method_scenario("heading", KINEMATIC), tiny, 0)
    tuning = grasp.tune({"nearest": [run]}, tiny, KINEMATIC, subjects=(0,))
    assert "grid_preclose" not in tuning
    assert tuning["chosen"]["preclose_clearance"] == KINEMATIC.controller.preclose_clearance


def test_minimum_jerk_replay_is_the_diagram_through_dropouts(tiny):
    scenario = ps.ProsthesisScenario(controller=ps.GraspController(timing="minimum_jerk"))
    for name in ("pf", "heading"):
        run = assert_replay_is_the_diagram(grasp.method_scenario(name, scenario), tiny, 0)
        assert (run["valid"] < 0.5).any()  # the reach has tracker dropouts
        assert (run["aperture"] < 0.1).any()  # and the hand closed


def test_a_dataset_from_before_grasps_takes_the_shipped_worlds_grasps(tiny, tmp_path, capsys):
    old_yaml = tiny.scene.to_yaml(grasps=False)
    assert set(scene_from_yaml(old_yaml).item_grasps) == {"power"}  # what an old file reads
    path = tmp_path / "old.npz"
    dataclasses.replace(tiny, scene=scene_from_yaml(old_yaml), scene_yaml=old_yaml).save(path)
    out = tmp_path / "grasp.json"
    assert cli.main(["evaluate", "grasp", "--dataset", str(path), "--estimator", "oracle",
                     "--jobs", "1", "--json", str(out)]) == 0
    assert "using the grasps and widths of the shipped paper world" in capsys.readouterr().err
    assert json.loads(out.read_text())["success_rate"]["oracle"] == 1.0


def test_false_closes_by_hand():
    """A close during a movement toward no item, or on the item a change of mind gave up,
    is false; a close on the new target is not."""
    none = np.array([-2, -2, -2, -2])
    assert grasp.false_close([-1, -1, 2, 2], none)
    assert not grasp.false_close([-1, -1, -1, -1], none)
    switch = np.array([1, 1, 3, 3])
    assert grasp.false_close([-1, 1, 1, -1], switch)  # closing on the given-up item 1
    assert not grasp.false_close([-1, -1, 3, 3], switch)


def test_false_closes_are_counted_on_the_movements_that_are_not_clean_reaches():
    data = generate_prosthesis_dataset(world="surround", num_subjects=1, reaches_per_subject=8,
                                       protocol="mixed", seed=0)
    clean = set(data.clean_reaches().tolist())
    runs = [{"reach": r, "closing_item": np.full(len(data.reach(r)[0]), 0 if r % 2 else -1)}
            for r in range(data.num_reaches)]
    table = grasp.false_closes(runs, data)
    others = [r for r in range(data.num_reaches) if r not in clean]
    # the odd movements close on item 0: false toward no item, or if 0 was given up
    expected = [r for r in others if r % 2 and (data.label[r] == -2
                                                or data.frame_item[data.rows(r)][0] == 0)]
    assert table["movements"] == len(others) and table["false_closes"] == len(expected)
    minutes = sum(np.ptp(data.reach(r)[0]) for r in others) / 60
    assert table["per_minute"] == pytest.approx(len(expected) / minutes)


def test_evaluate_grasp_on_mixed_data_reports_false_closes(capsys):
    data = generate_prosthesis_dataset(world="surround", num_subjects=1, reaches_per_subject=8,
                                       protocol="mixed", seed=0)
    result, _ = grasp.evaluate(data, ps.ProsthesisScenario(), ["heading", "oracle"],
                               world="surround")
    assert set(result["false_closes"]) == {"heading", "oracle"}
    assert result["false_closes"]["heading"]["movements"] == 4
    assert set(result["false_closes"]["heading"]) >= {"per_movement", "per_minute"}
    assert "false closes" in grasp.format_table(result)
