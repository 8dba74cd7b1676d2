"""GoalFilter in isolation (forced updates on fixed inputs, a Simulator) and in the prosthesis
diagram, frame for frame against the pure core's run_reach; its scenario tag and factory."""

import numpy as np
import pytest
from estimator_harness import (
    CONTRACT,
    TOY,
    assert_outputs_in_range,
    outputs,
    state_of,
    step,
)
from pydrake.systems.analysis import Simulator
from test_goal_filter_core import model_of

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import (
    build_prosthesis_diagram,
    make_estimator,
    simulate_prosthesis,
)
from intentsim.diagrams.shared.scenario_io import ScenarioError
from intentsim.systems.prosthesis import goal_filter_core as gf
from intentsim.systems.prosthesis.goal_filter import GoalFilter

MODEL = model_of(weights=np.linspace(-2.0, 40.0, len(gf.CUES)), eps=0.05,
                 tta=gf.TTA_FEATURES, theta=(0.1, 0.9, -0.8, 0.2, -0.1, 0.05))


def reach(num=30, seed=0, drop=(7, 8, 15)):
    """A noisy straight reach from the rest position toward TOY's item 1, frames dropped."""
    rng = np.random.default_rng(seed)
    z = np.linspace([0.05, 0.05, 0.35], TOY.item_positions[1] + [0, 0, 0.03], num)
    z = z + rng.normal(0.0, 0.004, z.shape)
    z[list(drop)] = np.nan
    return np.arange(num) / 30.0, z


def test_ports_follow_the_estimator_contract():
    system = GoalFilter(TOY, MODEL)
    inputs = {"measurement": 3, "measurement_valid": 1}
    assert {name: system.GetInputPort(name).size() for name in inputs} == inputs
    assert [system.GetOutputPort(name).size() for name in CONTRACT] == [3, 1, 1]
    assert system.num_input_ports() == 2 and system.num_output_ports() == 3
    assert not any(system.HasDirectFeedthrough(i, j) for i in range(2) for j in range(3))
    assert system.warmup_frames == 1 and system.model is MODEL
    assert system.period == pytest.approx(1 / 30)


def test_forced_updates_match_run_reach_frame_for_frame():
    t, z = reach()
    probabilities, predicted, tta = gf.run_reach(MODEL, TOY.item_positions, t, z)
    system = GoalFilter(TOY, MODEL)
    context = system.CreateDefaultContext()
    held = z[0]
    for k in range(len(t)):
        valid = bool(np.all(np.isfinite(z[k])))
        held = z[k] if valid else held  # the tracker holds its last position when it drops
        step(system, context, held, t[k], valid=float(valid))
        out = outputs(system, context)
        np.testing.assert_array_equal(out["item_probabilities"], probabilities[k])
        assert out["predicted_item"][0] == predicted[k]
        assert out["time_to_arrive"][0] == tta[k]
        assert_outputs_in_range(system, context)
    assert predicted[0] == -1 and predicted[1] >= 0 and predicted[-1] == 1
    state = system.filter_state(context)
    assert state.count == len(t) - 3


def test_a_simulator_runs_the_periodic_update_and_reset_forgets():
    t, z = reach(drop=())
    system = GoalFilter(TOY, MODEL, period=0.1, offset=0.0)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.GetInputPort("measurement").FixValue(context, z[0])
    simulator.AdvanceTo(0.05)  # the update at t = 0
    system.GetInputPort("measurement").FixValue(context, z[3])
    simulator.AdvanceTo(0.15)  # the update at t = 0.1
    expected, predicted, _ = gf.run_reach(MODEL, TOY.item_positions, [0.0, 0.1], z[[0, 3]])
    np.testing.assert_allclose(outputs(system, context)["item_probabilities"], expected[1])
    assert outputs(system, context)["predicted_item"][0] == predicted[1]
    system.reset(context)
    fresh = system.CreateDefaultContext()
    np.testing.assert_array_equal(state_of(context), state_of(fresh))


def test_in_the_diagram_it_is_run_reach(tmp_path):
    t, z = reach()
    path = MODEL.save(tmp_path / "goal.npz")
    scenario = ps.ProsthesisScenario(source=ps.Replay(), prefilter=ps.NoPrefilter(),
                                     estimator=ps.GoalFilter(model=str(path)))
    built = build_prosthesis_diagram(scenario, scene=TOY, replay_data=(t, z, 1, t[-1], None))
    run = simulate_prosthesis(built)
    probabilities, predicted, tta = gf.run_reach(MODEL, TOY.item_positions, t, z)
    np.testing.assert_allclose(run["item_probabilities"], probabilities, atol=1e-9)
    np.testing.assert_array_equal(run["predicted_item"], predicted)
    np.testing.assert_allclose(run["time_to_arrive"], tta, atol=1e-9)


def test_the_scenario_tag_and_the_shipped_model(tmp_path):
    path = MODEL.save(tmp_path / "goal.npz")
    scenario = ps.load_prosthesis_scenario(
        text=f"prefilter: !NoPrefilter {{}}\nestimator: !GoalFilter {{model: {path}}}\n")
    assert isinstance(scenario.estimator, ps.GoalFilter)
    system = make_estimator(scenario.estimator, TOY, 1 / 30, 0)
    assert isinstance(system, GoalFilter) and system.model.cue_names == MODEL.cue_names
    shipped = make_estimator(ps.GoalFilter(), TOY, 1 / 30, 0)  # runs on any scene
    assert shipped.model.training["subjects"] == list(range(8))
    with pytest.raises(ScenarioError):
        ps.load_prosthesis_scenario(text="estimator: !GoalFilter {modle: x.npz}\n")
    with pytest.raises(ValueError, match="no such goal filter model"):
        make_estimator(ps.GoalFilter(model=str(tmp_path / "none.npz")), TOY, 1 / 30, 0)


def test_bad_construction_is_refused():
    with pytest.raises(ValueError, match="GoalFilterModel"):
        GoalFilter(TOY, "model.npz")
    with pytest.raises(ValueError, match="offset"):
        GoalFilter(TOY, MODEL, period=0.1, offset=0.2)
