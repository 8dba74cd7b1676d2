"""Heading in isolation (forced updates, a Simulator run) and in the prosthesis diagram."""

import estimator_harness
import numpy as np
import pytest
from estimator_harness import TOY, outputs, state_of, step
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram, simulate_prosthesis
from intentsim.systems.prosthesis.heading_estimator import Heading

DT = 1.0 / 30.0


def toward_b(k):
    """Frame k of a hand moving straight at item b along -z at 0.6 m/s."""
    return np.array([0.0, 0.0, 0.3 - 0.02 * k])


def test_ports_follow_the_estimator_contract():
    system = Heading(TOY, frames=4)
    estimator_harness.assert_estimator_contract(system, 3)
    assert system.warmup_frames == 4 and system.frames == 4
    assert system.temperature == 0.1


def test_undecided_until_frames_plus_one_measurements_then_by_hand():
    system = Heading(TOY, frames=5)
    context = system.CreateDefaultContext()
    for k in range(5):
        step(system, context, toward_b(k), k * DT)
        out = outputs(system, context)
        assert out["predicted_item"][0] == -1 and out["time_to_arrive"][0] == -1
        np.testing.assert_allclose(out["item_probabilities"], 1 / 3)
    step(system, context, toward_b(5), 5 * DT)
    out = outputs(system, context)
    assert out["predicted_item"][0] == 1
    cos_side = 0.3 / np.sqrt(0.13)  # a and c from (0, 0, 0.2): (±0.2, 0, -0.3)
    e = np.exp(np.array([cos_side, 1.0, cos_side]) / 0.1)
    np.testing.assert_allclose(out["item_probabilities"], e / e.sum())
    assert out["time_to_arrive"][0] == pytest.approx(0.3 / 0.6)  # 0.3 m to go at 0.6 m/s
    window, count = system.window(context)
    assert count == 6
    np.testing.assert_allclose(window[:, 2], [0.3, 0.28, 0.26, 0.24, 0.22, 0.2])


@pytest.mark.parametrize("z, valid", [([0.2, 0.0, 0.1], 0.0), ([0.0, np.nan, 0.1], 1.0)])
def test_no_measurement_leaves_the_state_as_it_is(z, valid):
    system = Heading(TOY, frames=2)
    context = system.CreateDefaultContext()
    for k in range(3):
        step(system, context, toward_b(k), k * DT, valid=1.0)
    before = state_of(context)
    step(system, context, z, 3 * DT, valid=valid)
    np.testing.assert_array_equal(state_of(context), before)
    # The next valid measurement still spans the last `frames` valid ones.
    step(system, context, toward_b(3), 4 * DT, valid=1.0)
    window, _ = system.window(context)
    np.testing.assert_allclose(window[:, 2], [0.28, 0.26, 0.24])
    # 0.04 m between the frames at 1/30 and 4/30 s (0.4 m/s); 0.34 m to go to b.
    assert outputs(system, context)["time_to_arrive"][0] == pytest.approx(0.34 / 0.4)


def test_symmetric_heading_is_a_tie_and_a_still_hand_undecided():
    system = Heading(TOY, frames=1)
    context = system.CreateDefaultContext()
    step(system, context, [-0.1, 0.0, 0.3], 0.0)
    step(system, context, [-0.1, 0.0, 0.2], DT)  # toward the midpoint of a and b
    assert outputs(system, context)["predicted_item"][0] == -1
    step(system, context, [-0.1, 0.0, 0.2], 2 * DT)  # no displacement at all
    out = outputs(system, context)
    assert out["predicted_item"][0] == -1 and out["time_to_arrive"][0] == -1
    np.testing.assert_allclose(out["item_probabilities"], 1 / 3)


def test_periodic_updates_in_a_simulator():
    t = np.array([0.0, 1.0])
    z = np.array([toward_b(0), toward_b(30)]).T  # 0.6 m/s along -z
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, z)))
    heading = builder.AddSystem(Heading(TOY, frames=5, offset=0.002))
    builder.Connect(source.get_output_port(), heading.GetInputPort("measurement"))
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    own = heading.GetMyContextFromRoot(context)
    simulator.AdvanceTo(4 * DT + 0.003)  # five updates
    assert heading.GetOutputPort("predicted_item").Eval(own)[0] == -1
    simulator.AdvanceTo(5 * DT + 0.003)  # the sixth, at 5/30 + 2 ms
    assert heading.GetOutputPort("predicted_item").Eval(own)[0] == 1
    t_now = 5 * DT + 0.002
    to_go = 0.3 - 0.6 * t_now + 0.1  # z(t_now) down to b's z = -0.1
    assert heading.GetOutputPort("time_to_arrive").Eval(own)[0] == pytest.approx(to_go / 0.6)


@pytest.mark.parametrize("kwargs, message", [
    ({"frames": 0}, "frames"), ({"frames": 2.5}, "frames"), ({"frames": True}, "frames"),
    ({"temperature": -1.0}, "temperature"), ({"period": np.inf}, "period"),
    ({"offset": -0.1}, "offset")])
def test_bad_arguments_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Heading(TOY, **kwargs)


@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
                min_size=3, max_size=6))
@settings(max_examples=30, deadline=None)
def test_outputs_are_a_distribution_and_an_item(positions):
    estimator_harness.assert_stream_in_range(Heading(TOY, frames=2), positions, DT)


def test_end_to_end_in_the_prosthesis_diagram():
    scenario = ps.load_prosthesis_scenario(text=(
        "source: !ReachingHuman {intended_item: 3}\n"
        "prefilter: !MovingAverage {window: 10}\nestimator: !Heading {frames: 5}"))
    assert scenario.estimator == ps.Heading(frames=5)
    built = build_prosthesis_diagram(scenario)
    assert isinstance(built.estimator, Heading) and built.estimator.frames == 5
    run = simulate_prosthesis(built)
    np.testing.assert_allclose(run["item_probabilities"].sum(axis=1), 1.0)
    assert np.all(run["predicted_item"][:5] == -1)  # fewer than frames + 1 measurements
    decided = run["predicted_item"] >= 0
    assert decided.sum() > len(decided) // 2
    assert np.all((run["time_to_arrive"] >= 0) | (run["time_to_arrive"] == -1))
    assert run["predicted_item"][-1] == 3
