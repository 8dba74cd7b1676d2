"""The plane-free particle filter's core and 3D cues, against hand-computed values."""

import math

import numpy as np
import pytest

from intentsim.systems.prosthesis import intent_cues_3d as cues
from intentsim.systems.prosthesis.particle_filter_3d_core import (
    Filter3DCore,
    ParticleFilter3DParams,
    decide,
)
from intentsim.systems.prosthesis.scene import make_scene

DT = 1.0 / 30.0


@pytest.fixture(scope="module")
def surround():
    """Six objects around a hand resting at the origin, one behind it (toward the body)."""
    return make_scene(
        ["front", "left", "right", "shelf", "near_left", "near_right"],
        [[0.0, 0.06, -0.40], [-0.28, 0.10, -0.16], [0.23, 0.05, -0.19],
         [0.14, 0.25, -0.40], [-0.22, 0.06, 0.13], [0.20, 0.03, 0.14]],
        plane_free=True)


def path_set(origin, velocity, acceleration=(0.0, 0.0, 0.0), tau_max=math.inf, elapsed=0.0):
    return cues.PathSet([origin], [velocity], [acceleration], [tau_max], [elapsed], [1.0])


# -- path fits -------------------------------------------------------------------------

def test_fit_path_recovers_a_line_and_a_parabola_exactly():
    t = 0.5 + DT * np.arange(8)
    tau = t - t[-1]
    p, u, a = np.array([0.1, 0.2, 0.3]), np.array([0.4, -0.2, 0.1]), np.array([-1.0, 0.5, 2.0])
    row = cues.fit_path(t, p + np.outer(tau, u) + 0.5 * np.outer(tau**2, a), 8)
    assert row[cues._T] == pytest.approx(t[-1]) and row[cues._FITTED] == 1.0
    np.testing.assert_allclose(row[cues._P2], p, atol=1e-12)
    np.testing.assert_allclose(row[cues._U2], u, atol=1e-9)
    np.testing.assert_allclose(row[cues._A2], a, atol=1e-6)
    assert row[cues._A2_STD] == pytest.approx(0.0, abs=1e-6)  # an exact parabola
    line = cues.fit_path(t, p + np.outer(tau, u), 8)
    np.testing.assert_allclose(line[cues._P1], p, atol=1e-12)
    np.testing.assert_allclose(line[cues._U1], u, atol=1e-9)


def test_the_acceleration_standard_error_matches_its_scatter():
    t = DT * np.arange(8)
    clean = np.outer(t, [0.3, 0.0, -0.2])
    rng = np.random.default_rng(1)
    rows = np.array([cues.fit_path(t, clean + rng.normal(0, 0.005, clean.shape), 8)
                     for _ in range(400)])
    scatter = rows[:, cues._A2].std(axis=0).mean()
    assert rows[:, cues._A2_STD].mean() == pytest.approx(scatter, rel=0.1)
    # W_e's along-path acceleration is shrunk by it: a noise-level one mostly vanishes
    row = rows[0]
    shrunk = cues.moving_paths(row[None], t[-1], order=1, speed_threshold=0.03, decay=1.0,
                               horizon=3.0, shrink=True).along[0]
    raw = cues.moving_paths(row[None], t[-1], order=1, speed_threshold=0.03, decay=1.0,
                            horizon=3.0).along[0]
    assert abs(shrunk) <= abs(raw)
    assert shrunk == pytest.approx(raw**3 / (raw**2 + row[cues._A2_STD] ** 2))


def test_fit_path_needs_t_points_and_survives_constant_times():
    row = cues.fit_path(np.arange(3) * DT, np.zeros((3, 3)), 4)
    assert row[cues._FITTED] == 0.0 and row[cues._FILLED] == 1.0
    still = cues.fit_path(np.zeros(5), np.ones((5, 3)), 5)  # duplicate times: no slope
    np.testing.assert_allclose(still[cues._U1], 0.0)
    assert not np.any(cues.fit_path(np.zeros(0), np.zeros((0, 3)), 5))


# -- closest approach (W_r's geometry) -------------------------------------------------

def test_closest_approach_of_a_ray():
    goals = np.array([[2.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [0.5, 0.0, 0.0]])
    tau, dist, rng = cues.closest_approach(goals, [0, 0, 0], [1.0, 0, 0])
    # ahead: perpendicular foot at x = 2 after 2 s; behind: the hand itself; on the ray: 0
    np.testing.assert_allclose(tau, [2.0, 0.0, 0.5])
    np.testing.assert_allclose(dist, [1.0, math.sqrt(2.0), 0.0], atol=1e-12)
    np.testing.assert_allclose(rng, [2.0, 0.0, 0.5])
    tau, dist, _ = cues.closest_approach(goals[:1], [0, 0, 0], [2.0, 0, 0], tau_max=0.5)
    assert tau[0] == 0.5 and dist[0] == pytest.approx(math.sqrt(2.0))  # the horizon cuts it


def test_closest_approach_of_a_parabola():
    # decelerating along x: stops at τ = 1, x = 0.5; a goal beyond is met at the stop
    tau, dist, rng = cues.closest_approach([[2.0, 0.0, 0.0]], [0, 0, 0], [1.0, 0, 0],
                                           [-1.0, 0, 0], tau_max=1.0)
    assert tau[0] == pytest.approx(1.0) and dist[0] == pytest.approx(1.5)
    assert rng[0] == pytest.approx(0.5)
    # curving: p(τ) = (τ, τ², 0) passes through (1, 1, 0) at τ = 1
    tau, dist, rng = cues.closest_approach([[1.0, 1.0, 0.0]], [0, 0, 0], [1.0, 0, 0],
                                           [0, 2.0, 0], tau_max=3.0)
    assert tau[0] == pytest.approx(1.0, abs=1e-6) and dist[0] == pytest.approx(0.0, abs=1e-6)
    assert rng[0] == pytest.approx(math.sqrt(2.0), abs=1e-6)


def test_trajectory_weight_is_the_range_widened_kernel():
    paths = path_set([0, 0, 0], [0.5, 0, 0])
    goals = np.array([[0.4, 0.03, 0.0], [-0.1, 0.0, 0.0]])
    w = cues.trajectory_weight(paths, paths.geometry(goals), std=0.03, angle_std=0.25,
                               epsilon=0.05)
    ahead = math.exp(-0.5 * 0.03**2 / (0.03**2 + (0.25 * 0.4) ** 2))  # d 3 cm at range 40 cm
    behind = math.exp(-0.5 * 0.1**2 / 0.03**2)  # 10 cm behind the hand: range 0
    np.testing.assert_allclose(w, [0.05 + ahead, 0.05 + behind])


# -- W_e, W_b and the object kernels ---------------------------------------------------

def test_travel_times_at_constant_speed_with_braking_and_stopping():
    t = cues.travel_times(np.array([[0.3, 0.3, 0.3, 0.3]]), np.array([0.3, 0.3, 0.3, 0.0]),
                          np.array([0.0, -0.1, -1.0, 1.0]))
    brake = (0.3 - math.sqrt(0.09 - 2 * 0.1 * 0.3)) / 0.1  # v t + ½ a t² = s
    np.testing.assert_allclose(t[0], [1.0, brake, 0.3, math.sqrt(0.6)])  # stops after 0.3 s


def test_arrival_targets_and_weight():
    paths = path_set([0, 0, 0], [0.5, 0, 0], elapsed=0.1)
    goals = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.03, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0]])
    tau = paths.closest_times(goals)
    targets = cues.arrival_targets(paths, tau, goals, np.zeros(3), arrival_radius=0.05,
                                   max_time=1.5, acceleration=False)
    # 1 m at 0.5 m/s is 2 s, less the 0.1 s since the fit, capped at 1.5; arrived; behind
    np.testing.assert_allclose(targets[:, 0], [1.5, 0.0, 0.0])
    times = np.array([1.5, 0.3, 0.0])
    w = cues.arrival_weight(paths, targets, times, std=0.3, epsilon=0.05)
    np.testing.assert_allclose(w, [1.05, 0.05 + math.exp(-0.5), 1.05])


def test_proximity_weight_is_eq_18_in_3d():
    w = cues.proximity_weight(np.array([[0.0, 0.0, 0.03], [0.1, 0.2, 0.3]]),
                              np.array([0.1, 0.2, 0.3]), gain=1111.0, epsilon=0.05)
    d2 = 0.1**2 + 0.2**2 + 0.27**2
    np.testing.assert_allclose(w, [0.05 + 1 / (1 + 1111.0 * d2), 1.05])


def test_progress_weight_is_the_goal_inference_likelihood_with_peak_one():
    start, hand = np.zeros(3), np.array([0.1, 0.0, 0.0])
    goals = np.array([[0.3, 0.0, 0.0, 0.0], [0.0, 0.3, 0.0, 0.0], [-0.2, 0.0, 0.0, 0.0]])
    w = cues.progress_weight(goals, start, hand, gain=100.0, epsilon=0.2)
    # straight ahead: 0.1 m closer over 0.1 m moved; aside: 0.3 - sqrt(0.1) closer; behind
    aside = 0.3 - math.sqrt(0.1**2 + 0.3**2) - 0.1
    np.testing.assert_allclose(w, [1.2, 0.2 + math.exp(100.0 * aside),
                                   0.2 + math.exp(-100.0 * 0.2)])


def test_resting_arrival_weight_knows_only_the_goal_under_the_hand():
    goals = np.array([[0.0, 0.0, 0.02, 0.0], [0.0, 0.0, 0.02, 0.6], [0.5, 0.0, 0.0, 0.6]])
    w = cues.resting_arrival_weight(goals, np.zeros(3), arrival_radius=0.05, std=0.3,
                                    epsilon=0.05)
    np.testing.assert_allclose(w, [1.05, 0.05 + math.exp(-2.0), 1.05])


def test_item_divergences_by_hand_and_growing_for_distant_items():
    goals = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    weights = np.array([0.75, 0.25])
    items = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    d = cues.item_divergences(goals, weights, items, 0.05)
    k = math.exp(-0.5 * 0.1**2 / 0.05**2)

    def expected(item):
        return -math.log(sum(w * math.exp(-0.5 * np.sum((g - item) ** 2) / 0.05**2)
                             for g, w in zip(goals, weights, strict=True)))

    np.testing.assert_allclose(d[:2], [-math.log(0.75 + 0.25 * k), -math.log(0.75 * k + 0.25)])
    np.testing.assert_allclose(d[2:], [expected(items[2]), expected(items[3])], rtol=1e-12)
    assert d[3] > 3.5 * d[2] > 0  # no saturation: ~ distance² / 2σ², far beyond underflow
    assert np.all(np.isinf(cues.item_divergences(goals, [0.0, np.nan], items, 0.05)))


def test_decide_gives_minus_one_on_ties_and_degenerate_sets():
    assert decide([3.0, 1.0, 2.0]) == 1
    assert decide([1.0, 1.0, 2.0]) == -1
    assert decide([np.inf, np.inf]) == -1
    assert decide([np.nan, 1.0]) == -1


# -- the core ----------------------------------------------------------------------------

def minimum_jerk(start, goal, duration=1.2, hold=0.2):
    t = np.arange(0.0, duration + hold, DT)
    s = np.clip(t / duration, 0.0, 1.0)
    a = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    return t, np.asarray(start) + a * (np.asarray(goal) - np.asarray(start))


def run(core, t, z, seed=0, valid=None):
    state = core.initial_state(seed)
    states = []
    for k in range(len(t)):
        state = core.step(state, float(t[k]), z[k], True if valid is None else valid[k])
        states.append(state)
    return states


def test_prior_box_is_the_objects_extent_and_clips_the_particles(surround):
    core = Filter3DCore(surround)
    lo, hi = core.state_box()
    np.testing.assert_allclose(lo[:3], surround.item_positions.min(axis=0) - 0.1)
    np.testing.assert_allclose(hi[:3], surround.item_positions.max(axis=0) + 0.1)
    assert lo[3] == 0.0 and hi[3] == core.params.max_time_to_arrive
    t, z = minimum_jerk([0, 0.04, 0], surround.item_positions[4])
    for state in run(core, t, z):
        assert np.all(state.particles >= lo) and np.all(state.particles <= hi)
        assert state.weights.sum() == pytest.approx(1.0)


def test_a_reach_toward_the_body_is_decided_right_and_warms_up_for_t(surround):
    core = Filter3DCore(surround)
    t, z = minimum_jerk([0, 0.04, 0], surround.item_positions[4] + [0.03, 0, -0.02])
    states = run(core, t, z)
    predicted = [s.predicted_item for s in states]
    warmup = core.params.fit_points  # the first frame with a path fit, not T + Q
    assert core.warmup == core.params.warmup == warmup == 5
    assert all(p == -1 for p in predicted[:warmup - 1])
    assert all(np.allclose(s.item_probabilities, 1 / 6) for s in states[:warmup - 1])
    # decided from frame T on (row T - 1), every frame, with a time to arrive
    assert all(p >= 0 for p in predicted[warmup - 1:])
    assert all(math.isfinite(s.time_to_arrive) and s.time_to_arrive >= 0.0
               for s in states[warmup - 1:])
    assert all(p == 4 for p in predicted[len(t) // 2:])
    assert states[-1].item_probabilities[4] > 0.9
    assert states[-1].time_to_arrive < 0.15


@pytest.mark.parametrize("item", [0, 1, 3, 5])
def test_every_direction_is_decided_from_frame_t_with_an_arrival_time_in_flight(surround,
                                                                                item):
    # a clean minimum-jerk reach of 1.2 s from rest: decided (>= 0) from frame T, every frame
    # on; t_a >= 0 throughout, far from 0 while the hand is ~1 s away (a noise-free start
    # is no braking hand), near 0 at the end; the right object over the second half
    core = Filter3DCore(surround)
    t, z = minimum_jerk([0, 0.04, 0], surround.item_positions[item])
    states = run(core, t, z)
    warmup = core.params.fit_points
    predicted = np.array([s.predicted_item for s in states])
    tta = np.array([s.time_to_arrive for s in states])
    assert np.all(predicted[:warmup - 1] == -1) and np.all(predicted[warmup - 1:] >= 0)
    assert np.all(tta >= 0.0) and np.all(np.isfinite(tta))
    assert tta[warmup - 1] > 0.5 and tta[-1] < 0.2
    assert np.mean(predicted[len(t) // 2:] == item) >= 0.9


def test_same_seed_same_states_other_seed_other_particles(surround):
    core = Filter3DCore(surround)
    t, z = minimum_jerk([0, 0.04, 0], surround.item_positions[1])
    a, b, c = run(core, t, z, 3), run(core, t, z, 3), run(core, t, z, 4)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.particles, y.particles)
        np.testing.assert_array_equal(x.item_probabilities, y.item_probabilities)
    assert not np.array_equal(a[-1].particles, c[-1].particles)


@pytest.mark.parametrize("hold", [0, 1])
def test_invalid_and_nan_measurements_never_enter_the_history(surround, hold):
    core = Filter3DCore(surround, ParticleFilter3DParams(hold_evidence=hold))
    t, z = minimum_jerk([0, 0.04, 0], surround.item_positions[0])
    z = z.copy()
    z[12] = np.nan
    valid = np.ones(len(t), bool)
    valid[16] = False
    states = run(core, t, z, valid=valid)
    assert states[-1].skipped == 2 and states[-1].received == len(t) - 2
    np.testing.assert_array_equal(states[12].history, states[11].history)
    np.testing.assert_array_equal(states[12].paths, states[11].paths)
    if hold:  # the last fits weigh the particles again (time has passed)
        assert not np.array_equal(states[12].weights, states[11].weights)
    else:  # the paper filter's prediction-only step: weights kept
        np.testing.assert_array_equal(states[12].weights, states[11].weights)
    assert states[-1].predicted_item == 0
    with pytest.raises(ValueError, match="seed"):
        core.initial_state(-1)


def test_bad_parameters_name_the_field(surround):
    with pytest.raises(ValueError, match="path_order"):
        Filter3DCore(surround, ParticleFilter3DParams(path_order=3))
    with pytest.raises(ValueError, match="hold_evidence"):
        Filter3DCore(surround, ParticleFilter3DParams(hold_evidence=2))
    with pytest.raises(ValueError, match="speed_noise"):
        Filter3DCore(surround, ParticleFilter3DParams(speed_noise=-0.01))
    with pytest.raises(ValueError, match="transition_std"):
        Filter3DCore(surround, ParticleFilter3DParams(transition_std=[0.1, 0.1, 0.1]))
    with pytest.raises(ValueError, match="empty prior box"):
        Filter3DCore(surround, ParticleFilter3DParams(state_min=[0, 0, 0, 1],
                                                      state_max=[1, 1, 1, 1]))


def test_no_item_is_a_hypothesis_of_fixed_divergence(surround):
    """D_∅ = 0 never loses (a KL divergence is >= 0): "no item" from frame T on; a D_∅ no
    item reaches changes no decision; the probabilities are softmax of −[D, D_∅]."""
    t, z = minimum_jerk([0, 0.04, 0], surround.item_positions[4])
    plain = run(Filter3DCore(surround), t, z)
    for tau, expect_none in ((0.0, True), (1e9, False)):
        core = Filter3DCore(surround, ParticleFilter3DParams(no_item_divergence=tau))
        assert core.judges_no_item
        states = run(core, t, z)
        assert all(s.item_probabilities.shape == (7,) for s in states)
        for s, p in zip(states[core.warmup - 1:], plain[core.warmup - 1:], strict=True):
            assert s.predicted_item == (-2 if expect_none else p.predicted_item)
            expected = np.exp(-np.append(s.item_divergences, tau))
            np.testing.assert_allclose(s.item_probabilities, expected / expected.sum(),
                                       atol=1e-12)
    with pytest.raises(ValueError, match="no_item_divergence"):
        ParticleFilter3DParams(no_item_divergence=math.nan).validate()
