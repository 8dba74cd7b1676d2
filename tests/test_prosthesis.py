"""The prosthesis diagram end to end (world only; estimators have their own tests)."""

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.prosthesis.diagram import (
    build_prosthesis_diagram,
    model_file,
    simulate_prosthesis,
)
from intentsim.models import model_path
from intentsim.systems.prosthesis import reach_kinematics as rk


def world(**kw):
    return ps.ProsthesisScenario(estimator=ps.NoEstimator(), **kw)


def test_world_run_rows_are_frames(scene):
    built = build_prosthesis_diagram(world(source=ps.ReachingHuman(intended_item=2)))
    run = simulate_prosthesis(built)
    np.testing.assert_allclose(run.times, np.arange(len(run.times)) / 30, atol=1e-9)
    assert run.times[-1] <= built.end_time < run.times[-1] + 1 / 30
    # Row k's ground truth is at frame k's time.
    plan = built.source.get_plan(built.source.GetMyContextFromRoot(
        built.diagram.CreateDefaultContext()))
    np.testing.assert_allclose(run["true_palm"], rk.kinematics(plan, run.times)[0], atol=1e-12)
    np.testing.assert_allclose(run["true_time_to_arrive"], rk.time_to_arrive(plan, run.times))
    assert np.all(run["intended_item"] == 2)
    # The tracker lags by its latency (2 frames) and stays within a couple of cm.
    valid = run["measurement_valid"] > 0.5
    error = np.linalg.norm(run["measured_palm"][2:] - run["true_palm"][:-2], axis=1)
    assert np.median(error[valid[2:]]) < 0.02
    assert scene.region_of(run["true_palm"][-1]) == 2


def test_same_seed_same_logs_other_seed_other():
    a = simulate_prosthesis(build_prosthesis_diagram(world(seed=1)))
    b = simulate_prosthesis(build_prosthesis_diagram(world(seed=1)))
    c = simulate_prosthesis(build_prosthesis_diagram(world(seed=2)))
    np.testing.assert_array_equal(a["measured_palm"], b["measured_palm"])
    assert a["measured_palm"].shape != c["measured_palm"].shape or not np.array_equal(
        a["measured_palm"], c["measured_palm"])


def test_replay_reproduces_the_recorded_measurements():
    dataset = generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=1, seed=5)
    scenario = world(source=ps.Replay(), prefilter=ps.NoPrefilter())
    built = build_prosthesis_diagram(scenario, scene=dataset.scene,
                                     replay_data=dataset.replay_data(0))
    t, z = dataset.reach(0)
    run = simulate_prosthesis(built, end_time=float(t[-1]))
    assert len(run.times) == len(t)
    valid = np.isfinite(z).all(axis=1)
    np.testing.assert_allclose(run["measured_palm"][valid], z[valid])
    np.testing.assert_array_equal(run["measurement_valid"] > 0.5, valid)


def test_prefilter_swaps_from_yaml_and_smooths():
    runs = {}
    for name, text in [("raw", "prefilter: !NoPrefilter {}"),
                       ("ma", "prefilter: !MovingAverage {window: 10}"),
                       ("sg", "prefilter: !SavitzkyGolay {window: 10, order: 1}")]:
        scenario = ps.load_prosthesis_scenario(text=text + "\nestimator: !NoEstimator {}")
        runs[name] = simulate_prosthesis(build_prosthesis_diagram(scenario))
    truth = runs["raw"]["true_palm"]

    def lag_error(run):
        return np.mean(np.linalg.norm(run["filtered_palm"] - truth, axis=1))

    assert lag_error(runs["sg"]) < lag_error(runs["ma"])  # the low-lag alternative lags less
    jitter = {k: np.std(np.diff(r["filtered_palm"], 2, axis=0)) for k, r in runs.items()}
    assert jitter["ma"] < jitter["raw"]


def test_graphviz_and_exported_ports():
    built = build_prosthesis_diagram(world())
    assert "tracker" in built.diagram.GetGraphvizString()
    names = {built.diagram.get_output_port(i).get_name()
             for i in range(built.diagram.num_output_ports())}
    assert {"true_palm", "measured_palm", "filtered_palm", "intended_item",
            "true_time_to_arrive"} <= names
    # The built diagram is a System: it nests in a bigger diagram.
    builder = DiagramBuilder()
    builder.AddSystem(built.diagram)
    builder.Build()


def test_closed_loop_diagram_pre_shapes_and_closes_on_the_oracle():
    """Issue 15 end to end: oracle -> GraspController -> ProstheticHand on a short run."""
    from intentsim.diagrams.prosthesis import diagram as pd
    scenario = ps.load_prosthesis_scenario(text=(
        "estimator: !Oracle {}\nprefilter: !NoPrefilter {}\n"
        "controller: !GraspController {confidence: 0.6, approach_distance: .inf}\n"
        "source: !ReachingHuman {intended_item: 2}\n"))
    built = pd.build_prosthesis_diagram(scenario)
    for name in ("grip", "aperture", "grip_command", "aperture_command", "closing_item"):
        assert built.diagram.HasOutputPort(name)
    run = pd.simulate_prosthesis(built, end_time=built.end_time + 0.3)
    assert len(run["grip"]) == len(run.times) == len(run["aperture"])
    lateral = built.scene.item_grasp_indices[2]
    assert run["grip"][-1] == lateral and run["closing_item"][-1] == 2
    assert np.all(np.isfinite(run["aperture"]))
    assert np.isclose(run["aperture"][0], 0.1)
    width = built.scene.item_widths[2]
    closed = run.times[np.argmax(run["aperture"] <= width + 0.005)]
    t_arrive = run.times[0] + run["true_time_to_arrive"][0]
    assert 0 <= closed - t_arrive < 0.05  # closed at the (true) arrival, within a frame


def test_no_controller_is_the_default_and_builds_no_hand():
    from intentsim.diagrams.prosthesis import diagram as pd
    built = pd.build_prosthesis_diagram(ps.ProsthesisScenario())
    assert isinstance(built.scenario.controller, ps.NoController)
    assert built.hand is None and not built.diagram.HasOutputPort("grip")


def test_closed_loop_with_the_pf_and_the_default_controller_grasps_on_time():
    """The shipped loop end to end: tracker -> prefilter -> PF -> GraspController (its
    defaults: the minimum-jerk timing on the tracker's palm) -> ProstheticHand."""
    from intentsim.diagrams.prosthesis import diagram as pd
    from intentsim.diagrams.prosthesis import grasp_evaluation as grasp
    scenario = ps.load_prosthesis_scenario(text="controller: !GraspController {}\n")
    built = pd.build_prosthesis_diagram(scenario)
    assert built.controller.params.timing == "minimum_jerk"
    run = pd.simulate_prosthesis(built, end_time=built.end_time + 0.3)
    item = int(run["intended_item"][0])
    t_arrive = run.times[0] + run["true_time_to_arrive"][0]
    score = grasp.reach_scores(run.times, run["grip"], run["aperture"], t_arrive, item,
                               built.scene)
    assert score["right_grip"] and score["success"], score


def test_a_shipped_model_is_named_by_its_file_name(tmp_path):
    shipped = model_path("prosthesis_hmm_candidate.npz")
    assert model_file("prosthesis_hmm_candidate.npz", "x.npz") == shipped
    assert model_file("", "prosthesis_hmm.npz") == model_path("prosthesis_hmm.npz")
    mine = tmp_path / "prosthesis_hmm_candidate.npz"
    mine.write_bytes(shipped.read_bytes())
    assert model_file(str(mine), "x.npz") == mine  # a path is a path
    assert model_file("nowhere.npz", "x.npz").name == "nowhere.npz"  # its loader names it
