"""NearestItem in isolation (forced updates on fixed inputs) and in the prosthesis diagram."""

import estimator_harness
import numpy as np
import pytest
from estimator_harness import TOY, assert_outputs_in_range, outputs, state_of, step
from hypothesis import given, settings
from hypothesis import strategies as st

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram, simulate_prosthesis
from intentsim.systems.prosthesis.nearest_item_estimator import NearestItem


def test_ports_follow_the_estimator_contract():
    system = NearestItem(TOY)
    estimator_harness.assert_estimator_contract(system, 3)
    assert system.warmup_frames == 0
    assert system.length_scale == 0.05


def test_default_context_is_undecided():
    system = NearestItem(TOY)
    out = outputs(system, system.CreateDefaultContext())
    np.testing.assert_allclose(out["item_probabilities"], 1 / 3)
    assert out["predicted_item"][0] == -1 and out["time_to_arrive"][0] == -1


def test_one_frame_decides_the_nearest_item():
    system = NearestItem(TOY, length_scale=0.05)
    context = system.CreateDefaultContext()
    step(system, context, [0.05, 0.0, -0.1])  # distances 0.25, 0.05, 0.15 m
    out = outputs(system, context)
    e = np.exp([-5.0, -1.0, -3.0])
    np.testing.assert_allclose(out["item_probabilities"], e / e.sum())
    assert out["predicted_item"][0] == 1
    assert out["time_to_arrive"][0] == -1


@pytest.mark.parametrize("z, valid", [([0.2, 0.0, -0.1], 0.0), ([np.nan, 0.0, -0.1], 1.0),
                                      ([0.2, 0.0, -0.1], 0.5)])
def test_no_measurement_leaves_the_state_as_it_is(z, valid):
    system = NearestItem(TOY)
    context = system.CreateDefaultContext()
    step(system, context, [-0.2, 0.0, -0.1], valid=1.0)
    before = state_of(context)
    step(system, context, z, valid=valid)
    np.testing.assert_array_equal(state_of(context), before)
    assert outputs(system, context)["predicted_item"][0] == 0


def test_equidistant_items_are_a_tie():
    system = NearestItem(TOY)
    context = system.CreateDefaultContext()
    step(system, context, [0.1, 0.2, 0.3])  # as near b as c
    assert outputs(system, context)["predicted_item"][0] == -1


@pytest.mark.parametrize("kwargs, message", [
    ({"length_scale": 0.0}, "length_scale"), ({"length_scale": np.nan}, "length_scale"),
    ({"period": 0.0}, "period"), ({"offset": 1.0}, "offset")])
def test_bad_arguments_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NearestItem(TOY, **kwargs)


@given(x=st.floats(-1, 1), y=st.floats(-1, 1), z=st.floats(-1, 1))
@settings(max_examples=30, deadline=None)
def test_outputs_are_a_distribution_and_an_item(x, y, z):
    system = NearestItem(TOY)
    context = system.CreateDefaultContext()
    step(system, context, [x, y, z])
    assert_outputs_in_range(system, context)


def test_end_to_end_in_the_prosthesis_diagram():
    scenario = ps.load_prosthesis_scenario(text=(
        "source: !ReachingHuman {intended_item: 1}\n"
        "prefilter: !NoPrefilter {}\nestimator: !NearestItem {}"))
    assert isinstance(scenario.estimator, ps.NearestItem)
    built = build_prosthesis_diagram(scenario)
    assert isinstance(built.estimator, NearestItem)
    run = simulate_prosthesis(built)
    np.testing.assert_allclose(run["item_probabilities"].sum(axis=1), 1.0)
    assert np.all(run["time_to_arrive"] == -1)
    # Row k is frame k's estimate: the item nearest that frame's measurement.
    valid = run["measurement_valid"] > 0.5
    nearest = np.argmin(np.linalg.norm(
        run["measured_palm"][:, None, :] - built.scene.item_positions[None], axis=2), axis=1)
    np.testing.assert_array_equal(run["predicted_item"][valid], nearest[valid])
    assert run["predicted_item"][-1] == 1
