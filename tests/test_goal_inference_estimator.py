"""GoalInference in isolation (forced updates on fixed inputs) and in the prosthesis diagram."""

import math

import estimator_harness
import numpy as np
import pytest
from estimator_harness import TOY, outputs, state_of, step
from hypothesis import given, settings
from hypothesis import strategies as st

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram, simulate_prosthesis
from intentsim.systems.prosthesis import reach_kinematics as rk
from intentsim.systems.prosthesis.baseline_estimators_core import GOAL_INFERENCE_BETA
from intentsim.systems.prosthesis.goal_inference_estimator import GoalInference


def test_ports_follow_the_estimator_contract():
    system = GoalInference(TOY)
    estimator_harness.assert_estimator_contract(system, 3)
    assert system.warmup_frames == 1
    assert system.beta == GOAL_INFERENCE_BETA


def test_start_is_a_tie_then_the_posterior_by_hand():
    system = GoalInference(TOY, beta=20.0)
    context = system.CreateDefaultContext()
    step(system, context, [0.0, 0.0, 0.3], 0.0)  # S: every cost 0
    out = outputs(system, context)
    assert out["predicted_item"][0] == -1 and out["time_to_arrive"][0] == -1
    np.testing.assert_allclose(out["item_probabilities"], 1 / 3)
    step(system, context, [0.1, 0.0, 0.2], 0.1)  # Q, one straight step of sqrt(0.02) m
    c = math.sqrt(0.02)
    costs = np.array([c + math.sqrt(0.18) - math.sqrt(0.2), c + math.sqrt(0.1) - 0.4,
                      c + math.sqrt(0.1) - math.sqrt(0.2)])
    out = outputs(system, context)
    e = np.exp(-20.0 * costs)
    np.testing.assert_allclose(out["item_probabilities"], e / e.sum())
    assert out["predicted_item"][0] == 2
    assert out["time_to_arrive"][0] == pytest.approx(math.sqrt(0.1) / (c / 0.1))
    path = system.path(context)
    np.testing.assert_allclose(path.start, [0.0, 0.0, 0.3])
    assert path.path_length == pytest.approx(c) and path.count == 2


@pytest.mark.parametrize("z, valid", [([0.3, 0.0, 0.0], 0.0), ([0.3, 0.0, np.nan], 1.0)])
def test_no_measurement_leaves_the_state_as_it_is(z, valid):
    system = GoalInference(TOY)
    context = system.CreateDefaultContext()
    step(system, context, [0.0, 0.0, 0.3], 0.0, valid=1.0)
    step(system, context, [0.0, 0.0, 0.2], 0.1, valid=1.0)
    before = state_of(context)
    step(system, context, z, 0.2, valid=valid)
    np.testing.assert_array_equal(state_of(context), before)
    step(system, context, [0.1, 0.0, 0.2], 0.3, valid=1.0)  # the step spans the gap
    path = system.path(context)
    assert path.path_length == pytest.approx(0.2)
    assert path.speed == pytest.approx(0.1 / 0.2)


def test_an_invalid_first_frame_is_not_the_start():
    system = GoalInference(TOY)
    context = system.CreateDefaultContext()
    step(system, context, [np.nan, 0.0, 0.0], 0.0)
    assert system.path(context).count == 0
    step(system, context, [0.0, 0.0, 0.3], 0.1)
    np.testing.assert_allclose(system.path(context).start, [0.0, 0.0, 0.3])


def test_symmetric_progress_is_a_tie_and_reset_forgets_the_path():
    system = GoalInference(TOY)
    context = system.CreateDefaultContext()
    step(system, context, [0.0, 0.0, 0.3], 0.0)
    step(system, context, [0.0, 0.0, 0.2], 0.1)  # straight at b: a and c tie behind it
    assert outputs(system, context)["predicted_item"][0] == 1
    system.reset(context)
    step(system, context, [-0.1, 0.0, 0.3], 0.2)
    step(system, context, [-0.1, 0.0, 0.2], 0.3)  # between a and b: equal progress
    out = outputs(system, context)
    assert out["predicted_item"][0] == -1
    assert out["item_probabilities"][0] == pytest.approx(out["item_probabilities"][1])
    assert system.path(context).count == 2


def test_beta_shapes_the_probabilities_not_the_decision():
    sharp, flat = GoalInference(TOY, beta=500.0), GoalInference(TOY, beta=1.0)
    contexts = [s.CreateDefaultContext() for s in (sharp, flat)]
    for system, context in zip((sharp, flat), contexts, strict=True):
        for k, z in enumerate([[0.0, 0.0, 0.3], [0.05, 0.0, 0.25], [0.12, 0.0, 0.2]]):
            step(system, context, z, 0.1 * k)
    a, b = (outputs(s, c) for s, c in zip((sharp, flat), contexts, strict=True))
    assert a["predicted_item"][0] == b["predicted_item"][0] == 2
    assert a["time_to_arrive"][0] == pytest.approx(b["time_to_arrive"][0])
    assert a["item_probabilities"].max() > b["item_probabilities"].max()


@pytest.mark.parametrize("kwargs, message", [
    ({"beta": 0.0}, "beta"), ({"beta": -1.0}, "beta"), ({"beta": np.inf}, "beta"),
    ({"beta": np.nan}, "beta"), ({"period": -1.0}, "period"), ({"offset": 0.5}, "offset")])
def test_bad_arguments_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GoalInference(TOY, **kwargs)


@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
                min_size=1, max_size=6), st.floats(0.1, 1e4))
@settings(max_examples=30, deadline=None)
def test_outputs_are_a_distribution_and_an_item(positions, beta):
    estimator_harness.assert_stream_in_range(GoalInference(TOY, beta=beta), positions)


def test_end_to_end_in_the_prosthesis_diagram():
    scenario = ps.load_prosthesis_scenario(text=(
        "source: !ReachingHuman {intended_item: 0}\n"
        "prefilter: !NoPrefilter {}\nestimator: !GoalInference {beta: 50.0}"))
    assert scenario.estimator == ps.GoalInference(beta=50.0)
    assert ps.GoalInference().beta == GOAL_INFERENCE_BETA
    built = build_prosthesis_diagram(scenario)
    assert isinstance(built.estimator, GoalInference) and built.estimator.beta == 50.0
    run = simulate_prosthesis(built)
    np.testing.assert_allclose(run["item_probabilities"].sum(axis=1), 1.0)
    first = int(np.argmax(run["measurement_valid"] > 0.5))
    assert np.all(run["predicted_item"][:first + 1] == -1)  # up to and including S
    assert np.all((run["time_to_arrive"] >= 0) | (run["time_to_arrive"] == -1))
    assert run["predicted_item"][-1] == 0
    assert np.mean(run["predicted_item"][-10:] == 0) == 1.0


def test_no_item_leads_until_an_item_has_come_delta_nearer_by_hand():
    """cost_∅ = C − δ against C + V_g(Q) − V_g(S): K + 1 probabilities, −2 while it leads."""
    system = GoalInference(TOY, beta=20.0, no_item_margin=0.05)
    estimator_harness.assert_estimator_contract(system, 3, no_item=True)
    context = system.CreateDefaultContext()
    np.testing.assert_allclose(outputs(system, context)["item_probabilities"], 1 / 4)
    step(system, context, [0.0, 0.0, 0.3], 0.0)  # S
    step(system, context, [0.0, 0.0, 0.27], 0.1)  # 3 cm nearer item b: not yet delta
    out = outputs(system, context)
    assert out["predicted_item"][0] == -2 and out["time_to_arrive"][0] == -1
    relative = np.array([math.sqrt(0.04 + 0.37**2) - math.sqrt(0.04 + 0.4**2), -0.03,
                         math.sqrt(0.04 + 0.37**2) - math.sqrt(0.04 + 0.4**2), -0.05])
    e = np.exp(-20.0 * relative)
    np.testing.assert_allclose(out["item_probabilities"], e / e.sum())
    step(system, context, [0.0, 0.0, 0.2], 0.2)  # 10 cm nearer b: b leads
    assert outputs(system, context)["predicted_item"][0] == 1
    estimator_harness.assert_outputs_in_range(system, context, no_item=True)
    with pytest.raises(ValueError, match="no_item_margin"):
        GoalInference(TOY, no_item_margin=-0.1)


def test_a_hand_moving_away_from_every_item_is_no_item_and_never_closes_the_hand():
    """The controller reads K + 1 probabilities and holds on −2: a pull-back toward the body
    never shapes or closes the hand."""
    scene = ps.resolve_scene("prosthesis")
    plan = rk.sample_non_reach_plan(scene, "toward_body", 0, 0, 3)
    times = np.arange(0.0, rk.end_time(plan), 1 / 30)
    positions, _ = rk.kinematics(plan, times)
    scenario = ps.load_prosthesis_scenario(text=(
        "source: !Replay {}\nprefilter: !NoPrefilter {}\n"
        "estimator: !GoalInference {no_item_margin: 0.03}\ncontroller: !GraspController {}\n"))
    built = build_prosthesis_diagram(scenario, scene=scene, replay_data=(
        times, positions, -2, float(times[-1]), positions))
    run = simulate_prosthesis(built)
    assert run["item_probabilities"].shape[1] == scene.num_items + 1
    assert set(run["predicted_item"].astype(int).tolist()) <= {-1, -2}
    assert np.all(run["closing_item"] < 0) and np.all(run["grip"] < 0)
