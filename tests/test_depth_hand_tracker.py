import numpy as np
import pytest

from intentsim.systems.prosthesis import tracker_model as tm
from intentsim.systems.prosthesis.depth_hand_tracker import DepthHandTracker


def test_update_matches_the_pure_core():
    params = tm.TrackerParams()
    tracker = DepthHandTracker(params, seed=4)
    context = tracker.CreateDefaultContext()
    tracker.GetInputPort("true_position").FixValue(context, [0.1, 0.05, 0.3])
    state = tm.initial_state(params, 4)
    for _ in range(5):
        update = tracker.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(update.get_vector().CopyToVector())
        state = tm.step(state, [0.1, 0.05, 0.3], 4, params)
    layout = tm.state_layout(params)
    np.testing.assert_array_equal(
        tracker.GetOutputPort("measured_position").Eval(context), state[layout.output])
    assert tracker.GetOutputPort("measurement_valid").Eval(context)[0] == state[layout.valid]


def test_outputs_read_state_only():
    tracker = DepthHandTracker()
    assert not tracker.HasAnyDirectFeedthrough()
    context = tracker.CreateDefaultContext()
    assert tracker.GetOutputPort("measurement_valid").Eval(context)[0] == 0.0  # nothing yet


def test_set_seed_resets_and_reseeds():
    tracker = DepthHandTracker(seed=0)
    a, b = tracker.CreateDefaultContext(), tracker.CreateDefaultContext()
    tracker.set_seed(b, 9, session=3)
    for context in (a, b):
        tracker.GetInputPort("true_position").FixValue(context, np.zeros(3))
        update = tracker.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(update.get_vector().CopyToVector())
    assert not np.array_equal(tracker.GetOutputPort("measured_position").Eval(a),
                              tracker.GetOutputPort("measured_position").Eval(b))


def _first_frame(tracker, context):
    tracker.GetInputPort("true_position").FixValue(context, np.zeros(3))
    update = tracker.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(update.get_vector().CopyToVector())
    return tracker.GetOutputPort("measured_position").Eval(context).copy()


def test_set_seed_is_the_constructor_seed_in_either_context():
    from pydrake.common import RandomGenerator
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    tracker = builder.AddSystem(DepthHandTracker(seed=0))
    root = builder.Build().CreateDefaultContext()
    tracker.set_seed(root, 9)  # the root context of a diagram holding it
    own = tracker.GetMyMutableContextFromRoot(root)
    reference = DepthHandTracker(seed=9)
    np.testing.assert_array_equal(_first_frame(tracker, own),
                                  _first_frame(reference, reference.CreateDefaultContext()))
    tracker.set_seed(own, RandomGenerator(6))  # one draw of a generator is the seed
    reference = DepthHandTracker(seed=RandomGenerator(6)())
    np.testing.assert_array_equal(_first_frame(tracker, own),
                                  _first_frame(reference, reference.CreateDefaultContext()))
    for bad in (-1, 2**53, 0.5):
        with pytest.raises(ValueError, match="seed"):
            tracker.set_seed(own, bad)
        with pytest.raises(ValueError, match="seed"):
            DepthHandTracker(seed=bad)
    with pytest.raises(ValueError, match="seed"):
        tracker.set_seed(own, 1, session=-2)


def test_session_sets_the_bias_only():
    tracker = DepthHandTracker(tm.TrackerParams(noise_std=[0.0, 0.0, 0.0], latency=0.0,
                                                drop_probability=0.0))
    a, b = tracker.CreateDefaultContext(), tracker.CreateDefaultContext()
    tracker.set_seed(a, 1, session=5)
    tracker.set_seed(b, 2, session=5)
    np.testing.assert_array_equal(_first_frame(tracker, a), _first_frame(tracker, b))
    tracker.set_seed(b, 2)  # session defaults to the seed: another calibration
    assert not np.array_equal(_first_frame(tracker, a), _first_frame(tracker, b))
