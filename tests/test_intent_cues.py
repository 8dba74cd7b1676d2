"""Cues of the intent particle filter (eqs. 12-20 of Sharif et al.) and the cue interface."""

import math

import numpy as np
import pytest
from example_modules import load_example
from reach_histories import T, history_of, straight

from intentsim.systems.prosthesis.intent_cues import (
    ARRIVAL_DEPTH,
    ItemProximityCue,
    TimeToArriveCue,
    TrajectoryCue,
    mixture_weights,
)
from intentsim.systems.prosthesis.measurement_history import (
    INWARDS,
    OUTWARDS,
    PARALLEL,
    UNFITTED,
    MeasurementHistory,
)


def test_hand_behind_the_plane_has_no_crossing_ahead_and_falls_back_to_the_line():
    # crossed Γ at t = 0.5 s going inwards; both parabola roots are behind it
    h = history_of(lambda t: (0.1 * t, 0.1, 0.1 - 0.2 * t + 0.01 * t * t), n=T, start=0.6)
    f = h.curve_features(T, 1)
    assert not f.quadratic_ok[0] and f.linear_ok[0]
    means, regimes = TrajectoryCue().means(h)
    assert regimes[0] == INWARDS
    np.testing.assert_allclose(means[0], f.linear_crossing[0])


def test_parallel_motion_has_no_crossing_and_uses_the_projection():
    h = history_of(lambda t: (0.1 * t, 0.12, 0.3))
    f = h.curve_features(T, 1)
    assert not f.linear_ok[0] and not f.quadratic_ok[0]
    assert f.regimes(0.03)[0] == PARALLEL
    means, _ = TrajectoryCue().means(h)
    np.testing.assert_allclose(means[0], h.points[-1, :2])  # eq. 16


def test_outwards_motion_uses_the_projection_even_though_the_line_meets_the_plane():
    h = history_of(lambda t: (0.0, 0.1, 0.1 + 0.2 * t))
    means, regimes = TrajectoryCue().means(h)
    assert regimes[0] == OUTWARDS
    np.testing.assert_allclose(means[0], h.points[-1, :2])


def test_fewer_than_t_points_are_unfitted_and_use_the_projection(scene):
    h = history_of(straight, n=T - 1)
    f = h.curve_features(T, 6)
    assert len(f) == 6 and not f.fitted.any()
    assert np.all(f.regimes(0.03) == UNFITTED)
    means, _ = TrajectoryCue().means(h)
    np.testing.assert_allclose(means, h.points[::-1][:6, :2])
    assert TimeToArriveCue().prepare(h, scene) is None  # no velocity, hand in front


def test_mixture_weights_decay_and_sum_to_one():
    np.testing.assert_allclose(mixture_weights(0.5, 3), np.array([4, 2, 1]) / 7)
    np.testing.assert_allclose(mixture_weights(1.0, 4), 0.25)


def test_trajectory_weight_hand_computed(scene):
    cue = TrajectoryCue(std=[0.03, 0.02], epsilon=0.05, mixture_instants=0)
    params = cue.prepare(history_of(straight), scene)  # j = (0.0, 0.11)
    particles = np.array([[0.0, 0.11, 1.0], [0.03, 0.11, 1.0], [0.03, 0.13, 1.0], [5, 5, 1]])
    expected = 0.05 + np.exp(-0.5 * np.array([0.0, 1.0, 2.0, np.inf]))
    np.testing.assert_allclose(cue.weight(params, particles), expected)
    np.testing.assert_allclose(cue.log_weight(params, particles), np.log(expected))


def test_trajectory_weight_is_the_decayed_mixture_over_instants(scene):
    # T = 3, Q = 1: instants at the last two points of a stationary hand (projections)
    h = MeasurementHistory([0.0, 0.1, 0.2, 0.3], [[0, 0, .3], [0, 0, .3], [0, 0, .3], [.1, 0, .3]],
                           0.3)
    cue = TrajectoryCue(std=[0.1, 0.1], epsilon=0.0, fit_points=3, mixture_instants=1, decay=0.5)
    means, _ = cue.means(h)
    np.testing.assert_allclose(means, [[0.1, 0.0], [0.0, 0.0]])
    p = np.array([[0.0, 0.0, 0.0]])
    w = cue.weight(cue.prepare(h, scene), p)
    np.testing.assert_allclose(w, 2 / 3 * np.exp(-0.5) + 1 / 3)


def test_epsilon_zero_log_weight_is_finite_where_the_kernel_underflows(scene):
    cue = TrajectoryCue(std=[0.01, 0.01], epsilon=0.0, mixture_instants=0)
    params = cue.prepare(history_of(straight), scene)
    far = np.array([[1.0, 0.11, 0.0], [2.0, 0.11, 0.0]])  # 100 and 200 sigma away
    lw = cue.log_weight(params, far)
    np.testing.assert_allclose(lw, [-0.5 * 100**2, -0.5 * 200**2])


def test_item_proximity_weight_hand_computed(scene):
    cue = ItemProximityCue(gain=1111.0, epsilon=0.05)
    inside = scene.to_plane(scene.item_positions[1] + [0.0, 0.0, 0.03])
    h = MeasurementHistory([0.0], [inside], 0.0)
    o = cue.prepare(h, scene)
    np.testing.assert_allclose(o, scene.items_on_plane[1])
    particles = np.array([[o[0], o[1], 0.0], [o[0] + 0.03, o[1], 0.0]])
    np.testing.assert_allclose(cue.weight(particles=particles, params=o),
                               [1.05, 0.05 + 1 / (1 + 1111 * 0.03**2)])
    assert TrajectoryCue().prepare(h, scene) is None  # eq. 17: replaced inside R_k
    assert TrajectoryCue(replaced_in_regions=False).prepare(h, scene) is not None
    outside = MeasurementHistory([0.0], [[0.0, 0.1, 0.3]], 0.0)
    assert cue.prepare(outside, scene) is None


def test_time_to_arrive_targets_hand_computed():
    # straight: Γ at t = 2 s; every instant's constant-velocity estimate agrees
    h = history_of(straight, n=T + 5)
    cue = TimeToArriveCue(std=0.25, mixture_instants=5, arrival_depth=0.0)  # arrival at Γ
    targets, present = cue.targets(h)
    assert present.all()
    np.testing.assert_allclose(targets, 2.0 - h.now, atol=1e-9)
    later = history_of(straight, n=T + 5, now=h.now + 0.1)  # no new measurement yet
    np.testing.assert_allclose(cue.targets(later)[0], 1.9 - h.now, atol=1e-9)
    deeper = TimeToArriveCue(arrival_depth=0.08).targets(h)[0]
    np.testing.assert_allclose(deeper, 2.4 - h.now, atol=1e-9)  # 0.08 m more at 0.2 m/s
    # the default: the grasp point ARRIVAL_DEPTH behind Γ, 4.5 cm more at 0.2 m/s
    assert TimeToArriveCue().arrival_depth == ARRIVAL_DEPTH == 0.045
    np.testing.assert_allclose(TimeToArriveCue().targets(h)[0], 2.225 - h.now, atol=1e-9)


def test_time_to_arrive_weight_hand_computed_and_prepare_agrees_with_targets():
    h = history_of(straight, n=T + 1)
    cue = TimeToArriveCue(std=0.25, epsilon=0.05, mixture_instants=1, decay=0.5)
    targets, present = cue.targets(h)
    params = cue.prepare(h, None)
    np.testing.assert_allclose(params[0] * 0.25 / math.sqrt(0.5), targets[present])
    np.testing.assert_allclose(params[1], [2 / 3, 1 / 3])
    ta = targets[0]
    particles = np.array([[0, 0, ta], [0, 0, ta + 0.25], [0, 0, ta - 0.5]])
    np.testing.assert_allclose(cue.weight(params, particles),
                               0.05 + np.exp([0.0, -0.5, -2.0]), rtol=1e-7)
    np.testing.assert_allclose(cue.log_weight(params, particles),
                               np.log(0.05 + np.exp([0.0, -0.5, -2.0])), rtol=1e-7)


def test_time_to_arrive_regimes_behind_parallel_and_clipping():
    behind = history_of(lambda t: (0.0, 0.1, -0.01 - 0.001 * t))
    targets, present = TimeToArriveCue(arrival_depth=0.0).targets(behind)
    assert present.all() and np.all(targets == 0.0)  # arrived, whatever the velocity
    # 1 cm behind Γ is still in front of the default arrival surface, and slow: no component
    assert not TimeToArriveCue().targets(behind)[1].any()
    parallel = history_of(lambda t: (0.1 * t, 0.1, 0.3))
    assert TimeToArriveCue().prepare(parallel, None) is None  # v·n ≈ 0: no component
    slow = history_of(lambda t: (0.0, 0.1, 0.4 - 0.05 * t))
    assert TimeToArriveCue(regime_threshold=0.01, max_time=5.0).targets(slow)[0][0] == 5.0


def test_trajectory_prepare_holds_the_means_scaled(scene):
    # one equation (eqs. 12, 15, 16) behind means() and prepare(): c2, c1, projections
    h = history_of(lambda t: (0.1 * t, 0.1, 0.1 - 0.2 * t + 0.01 * t * t), n=T + 3, start=0.6)
    cue = TrajectoryCue(std=[0.03, 0.02], mixture_instants=5)
    means, _ = cue.means(h)
    f = h.curve_features(T, 6)
    assert f.linear_ok[:4].all() and not f.quadratic_ok[:4].any()  # behind Γ: c1 (eq. 15)
    np.testing.assert_array_equal(means[:4], f.linear_crossing[:4])
    np.testing.assert_array_equal(means[4:], f.positions[4:, :2])  # unfitted: eq. 16
    reaching = history_of(straight, n=T + 2)  # in front, inwards: c2 where fitted
    f2 = reaching.curve_features(T, 6)
    assert f2.quadratic_ok[:3].all()
    np.testing.assert_array_equal(cue.means(reaching)[0][:3], f2.quadratic_crossing[:3])
    jx, jy, mix, log_mix = cue.prepare(h, scene)
    np.testing.assert_allclose(np.column_stack([jx, jy]) * [0.03, 0.02] / math.sqrt(0.5), means)
    np.testing.assert_allclose(mix, mixture_weights(0.99, 6))
    np.testing.assert_allclose(log_mix, np.log(mix))


def test_cue_arguments_are_validated():
    with pytest.raises(ValueError, match="fit_points"):
        TrajectoryCue(fit_points=2)
    with pytest.raises(ValueError, match="decay"):
        TimeToArriveCue(decay=1.5)
    with pytest.raises(ValueError, match="Σ_r"):
        TrajectoryCue(std=[0.03])
    with pytest.raises(ValueError, match="C_b"):
        ItemProximityCue(gain=0.0)
    with pytest.raises(ValueError, match="ε_e"):
        TimeToArriveCue(epsilon=-1.0)


def test_empty_history_gives_no_factor(scene):
    empty = MeasurementHistory([], np.zeros((0, 3)), 0.0)
    for cue in (TrajectoryCue(), ItemProximityCue(), TimeToArriveCue()):
        assert cue.prepare(empty, scene) is None


def test_example_gaze_cue_runs(scene):
    cue = load_example("custom_gaze_cue").GazeCue()
    h = MeasurementHistory([0.0], [[0, 0.1, 0.3]], 0.0, {"gaze": scene.items_on_plane[0]})
    params = cue.prepare(h, scene)
    lw = cue.log_weight(params, np.array([[*scene.items_on_plane[0], 1.0], [0.3, 0.0, 1.0]]))
    assert lw[0] > lw[1]
    assert "GazeCue(" in repr(cue)
    assert cue.prepare(MeasurementHistory([0.0], [[0, 0.1, 0.3]], 0.0), scene) is None
