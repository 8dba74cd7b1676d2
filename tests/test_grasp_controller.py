"""GraspController in isolation: fixed estimate inputs, forced and periodic updates."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from intentsim.systems.prosthesis import grasp_controller_core as core
from intentsim.systems.prosthesis.grasp_controller import GraspController
from intentsim.systems.prosthesis.grasp_controller_core import GraspControllerParams
from intentsim.systems.prosthesis.scene import make_scene

SCENE = make_scene(["cup", "card"], [[-0.1, 0.0, -0.1], [0.1, 0.0, -0.1]],
                   grasps=["power", "lateral"], widths=[0.07, 0.01])


def make(p, k, tta, palm=None):
    controller = GraspController(SCENE, GraspControllerParams(close_distance=0.05,
                                                              timing="estimate"))
    context = controller.CreateDefaultContext()
    controller.GetInputPort("item_probabilities").FixValue(context, p)
    controller.GetInputPort("predicted_item").FixValue(context, [k])
    controller.GetInputPort("time_to_arrive").FixValue(context, [tta])
    if palm is not None:
        controller.GetInputPort("palm_position").FixValue(context, palm)
    return controller, context


def outputs(controller, context):
    return [controller.GetOutputPort(n).Eval(context)[0]
            for n in ("grip_command", "aperture_command", "closing_item")]


def forced(system, context):
    update = system.AllocateDiscreteVariables()
    system.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)


def test_default_outputs_hold_open():
    controller, context = make([0.5, 0.5], -1, -1.0)
    assert outputs(controller, context) == [-1.0, 0.1, -1.0]
    forced(controller, context)
    assert outputs(controller, context) == [-1.0, 0.1, -1.0]


def test_confident_and_due_closes():
    controller, context = make([0.05, 0.95], 1, 0.2, palm=np.array([0.1, 0.0, 0.0]))
    forced(controller, context)
    assert outputs(controller, context) == [2.0, 0.01, 1.0]


def test_unconnected_palm_never_closes_by_distance():
    controller, context = make([0.05, 0.95], 1, -1.0)
    Simulator(controller, context).AdvanceTo(0.5)
    assert outputs(controller, context) == [2.0, 0.1, -1.0]
    controller, context = make([0.05, 0.95], 1, -1.0, palm=np.array([0.1, 0.0, -0.08]))
    Simulator(controller, context).AdvanceTo(0.1)
    assert outputs(controller, context) == [2.0, 0.01, 1.0]


def test_kinematic_timing_closes_on_the_palm_stream_and_matches_the_core():
    params = GraspControllerParams(approach_distance=np.inf, timing="kinematic",
                                   tau_window=4, tau_gain=1.0, contact_distance=0.0,
                                   closing_margin=0.0, preclose_clearance=np.inf)
    controller = GraspController(SCENE, params)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("item_probabilities").FixValue(context, [0.05, 0.95])
    controller.GetInputPort("predicted_item").FixValue(context, [1])
    controller.GetInputPort("time_to_arrive").FixValue(context, [-1.0])  # no t_a at all
    card, state, closed_at = np.array([0.1, 0.0, -0.1]), core.ControllerState(), None
    for i in range(60):
        palm = card + [0.0, 0.0, 0.5 - 0.3 * i / 30]  # 0.3 m/s straight at the card
        if i == 10:
            palm = np.full(3, np.nan)  # a dropout
        controller.GetInputPort("palm_position").FixValue(context, palm)
        forced(controller, context)
        state = core.controller_step(state, [0.05, 0.95], [1], -1.0, palm,
                                     controller.plan, params)
        assert controller.controller_state(context).closing_item == state.closing_item
        if closed_at is None and outputs(controller, context)[1] < 0.1:
            closed_at = i
    assert closed_at is not None
    assert outputs(controller, context) == [2.0, 0.01, 1.0]
    gap = 0.5 - 0.3 * closed_at / 30
    assert gap / 0.3 <= controller.plan.leads[1] < (gap + 0.01) / 0.3


def test_an_invalid_frame_is_a_nan_palm_and_the_fit_window_is_the_state():
    params = GraspControllerParams(timing="minimum_jerk", fit_window=12)
    controller = GraspController(SCENE, params)
    context = controller.CreateDefaultContext()
    assert context.get_discrete_state(0).size() == 2 + 3 * 12 + 1 + 4  # + the hand copy
    controller.GetInputPort("item_probabilities").FixValue(context, [0.05, 0.95])
    controller.GetInputPort("predicted_item").FixValue(context, [1])
    controller.GetInputPort("time_to_arrive").FixValue(context, [-1.0])
    controller.GetInputPort("palm_position").FixValue(context, [0.1, 0.0, 0.3])
    for valid in (1.0, 0.0, 1.0):
        controller.GetInputPort("palm_valid").FixValue(context, [valid])
        forced(controller, context)
    palms = np.array(controller.controller_state(context).palms)
    assert palms.shape == (3, 3)
    assert np.all(np.isnan(palms[1])) and np.all(np.isfinite(palms[[0, 2]]))
    assert outputs(controller, context) == [2.0, 0.1, -1.0]  # a hand at rest: no fit


def test_preclose_in_the_system_matches_the_core_and_its_hand_copy_is_state():
    params = GraspControllerParams(approach_distance=np.inf, timing="estimate",
                                   closing_margin=0.0, preclose_clearance=0.02)
    controller = GraspController(SCENE, params)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("item_probabilities").FixValue(context, [0.05, 0.95])
    controller.GetInputPort("predicted_item").FixValue(context, [1])
    controller.GetInputPort("palm_position").FixValue(context, [0.1, 0.0, 0.2])
    state = core.ControllerState()
    for i in range(40):
        tta = 2.0 - i / 30
        controller.GetInputPort("time_to_arrive").FixValue(context, [tta])
        forced(controller, context)
        state = core.controller_step(state, [0.05, 0.95], [1], tta, [0.1, 0.0, 0.2],
                                     controller.plan, params)
        assert controller.controller_state(context) == state
        assert outputs(controller, context)[:2] == list(core.commands(state, controller.plan,
                                                                     params))
    assert outputs(controller, context)[:2] == [2.0, pytest.approx(0.03)]  # pre-closed
