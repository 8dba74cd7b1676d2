import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from intentsim.systems.prosthesis.trajectory_replay import TrajectoryReplay


def test_replay_holds_through_nan_frames():
    t = np.arange(5) / 30
    z = np.array([[0, 0, 0.4], [0, 0, 0.39], [np.nan] * 3, [0, 0, 0.37], [0, 0, 0.36]])
    replay = TrajectoryReplay(t, z, intended_item=2, t_arrive=t[-1])
    simulator = Simulator(replay)
    context = simulator.get_mutable_context()
    seen = []
    for k in range(5):
        simulator.AdvanceTo(k / 30 + 1e-4)
        seen.append((replay.GetOutputPort("measured_position").Eval(context)[2],
                     replay.GetOutputPort("measurement_valid").Eval(context)[0]))
    np.testing.assert_allclose([s[0] for s in seen], [0.4, 0.39, 0.39, 0.37, 0.36])
    np.testing.assert_array_equal([s[1] for s in seen], [1, 1, 0, 1, 1])
    assert replay.GetOutputPort("intended_item").Eval(context)[0] == 2
    assert replay.GetOutputPort("time_to_arrive").Eval(context)[0] == pytest.approx(0, abs=1e-3)


@pytest.mark.parametrize("t, z", [
    (np.array([0.0, 0.0]), np.zeros((2, 3))),
    (np.array([0.0, 1.0]), np.zeros((3, 3))),
    (np.array([]), np.zeros((0, 3))),
])
def test_bad_recordings(t, z):
    with pytest.raises(ValueError):
        TrajectoryReplay(t, z, intended_item=0, t_arrive=1.0)


def test_per_sample_truth_is_read_at_the_newest_sample():
    """A change of mind: the intended item turns from 1 to 3 at the third sample."""
    t = np.arange(4) / 30
    replay = TrajectoryReplay(t, np.zeros((4, 3)), intended_item=[1, 1, 3, 3], t_arrive=t[-1])
    context = replay.CreateDefaultContext()
    port = replay.GetOutputPort("intended_item")
    for time, item in ((0.0, 1), (1.5 / 30, 1), (2 / 30, 3), (1.0, 3)):
        context.SetTime(time)
        assert port.Eval(context)[0] == item
    with pytest.raises(ValueError, match="one per sample"):
        TrajectoryReplay(t, np.zeros((4, 3)), intended_item=[1, 3], t_arrive=1.0)
