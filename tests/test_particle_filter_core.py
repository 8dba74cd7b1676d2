import dataclasses
import math

import numpy as np
import pytest
from example_modules import load_example

from intentsim.systems.prosthesis import resampling
from intentsim.systems.prosthesis.intent_cues import (
    ARRIVAL_DEPTH,
    IntentCue,
    ItemProximityCue,
    TimeToArriveCue,
    TrajectoryCue,
)
from intentsim.systems.prosthesis.measurement_history import curve_features
from intentsim.systems.prosthesis.particle_filter_core import (
    IntentFilterCore,
    ParticleFilterParams,
    default_cues,
    item_divergences,
    probabilities_from_divergences,
)

DT = 1.0 / 30.0


def synthetic_reach(target, start=(0.0, 0.15, 0.40), duration=3.0, hold=0.3, curve=0.0,
                    noise=0.003, window=10, seed=0):
    """Minimum-jerk reach (scene frame) with tracker noise and a causal moving average.

    Returns (t, z, crossing time of Γ) -- the paper's subjects moved slowly, 2-4 s.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + hold, DT)
    s = np.clip(t / duration, 0.0, 1.0)
    a = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    start, target = np.asarray(start, float), np.asarray(target, float)
    true = start + a * (target - start)
    true[:, 0] += curve * np.sin(np.pi * a[:, 0])
    z = true + noise * rng.standard_normal(true.shape)
    z = np.array([z[max(0, i - window + 1):i + 1].mean(axis=0) for i in range(len(z))])
    return t, z, t[np.argmax(true[:, 2] <= 0.0)]


def run(core, t, z, seed=0, valid=None):
    state = core.initial_state(seed)
    states = []
    for i in range(len(t)):
        state = core.step(state, t[i], z[i], True if valid is None else valid[i])
        states.append(state)
    return states


def assert_finite(state):
    for name in ("particles", "weights", "item_probabilities", "item_divergences",
                 "previous_mean", "motion"):
        assert np.all(np.isfinite(getattr(state, name))), name
    assert math.isfinite(state.time_to_arrive) and state.time_to_arrive >= 0.0
    assert state.item_probabilities.sum() == pytest.approx(1.0)
    assert state.weights.sum() == pytest.approx(1.0)


@pytest.fixture(scope="module")
def core(scene):
    # arrival at Γ itself (eq. 1): the synthetic reaches' truth is their Γ crossing
    return IntentFilterCore(scene, ParticleFilterParams(arrival_depth=0.0))


def test_defaults_are_the_papers(core):
    p = ParticleFilterParams()
    assert (p.num_particles, p.iterations, p.decay, p.fit_points, p.mixture_instants) == (
        100, 10, 0.99, 20, 5)
    assert [c.name for c in core.cues] == ["trajectory", "item_proximity", "time_to_arrive"]
    assert core.warmup == 25


def test_hand_built_cues_are_the_default_cues():
    # one source of every default: a cue list built by hand is the filter's own
    built = default_cues(ParticleFilterParams())
    by_hand = [TrajectoryCue(), ItemProximityCue(), TimeToArriveCue()]
    for default, hand in zip(built, by_hand, strict=True):
        assert type(default) is type(hand) and repr(default) == repr(hand)
    assert vars(built[2]) == vars(by_hand[2])
    assert by_hand[2].arrival_depth == ParticleFilterParams().arrival_depth == ARRIVAL_DEPTH


@pytest.mark.parametrize("change, message", [
    (dict(num_particles=0), "num_particles"),
    (dict(fit_points=2), "fit_points"),
    (dict(decay=0.0), "decay"),
    (dict(transition_std=[0.1, 0.1]), "transition_std"),
    (dict(trajectory_std=[0.0, 0.1]), "trajectory_std"),
    (dict(item_std=[0.03, float("nan")]), "item_std"),
    (dict(time_to_arrive_std=-1.0), "time_to_arrive_std"),
    (dict(state_min=[0.0, 0.0]), "state_min"),
    (dict(state_min=[1.0, 1.0, 1.0], state_max=[0.0, 2.0, 2.0]), "state_min"),
    (dict(iterations=2.5), "iterations"),
])
def test_bad_params_name_the_field(scene, change, message):
    with pytest.raises(ValueError, match=message):
        IntentFilterCore(scene, dataclasses.replace(ParticleFilterParams(), **change))


def test_params_load_from_yaml_with_only_plain_fields():
    from pydrake.common.yaml import yaml_load_typed

    p = yaml_load_typed(schema=ParticleFilterParams,
                        data="num_particles: 200\ntransition_std: [0.01, 0.01, 0.1]\n")
    assert p.num_particles == 200 and p.transition_std == [0.01, 0.01, 0.1]
    assert p.validate() is p


def test_default_prior_box_is_the_items_extent_plus_margin(scene, core):
    lo, hi = core.state_box()
    items = scene.items_on_plane
    np.testing.assert_allclose(lo, [items[:, 0].min() - 0.15, items[:, 1].min() - 0.15, 0.0])
    np.testing.assert_allclose(hi, [items[:, 0].max() + 0.15, items[:, 1].max() + 0.15,
                                    core.params.max_time_to_arrive])
    assert core.params.max_time_to_arrive == 3.5  # the documented default
    custom = IntentFilterCore(scene, dataclasses.replace(
        ParticleFilterParams(), state_min=[-1, -1, 0], state_max=[1, 1, 3]))
    np.testing.assert_allclose(np.array(custom.state_box()), [[-1, -1, 0], [1, 1, 3]])


def test_initial_state_is_uniform_on_the_box_and_undecided(core):
    s = core.initial_state(7)
    lo, hi = core.state_box()
    assert s.particles.shape == (100, 3)
    assert np.all(s.particles >= lo) and np.all(s.particles <= hi)
    np.testing.assert_allclose(s.weights, 0.01)
    assert s.predicted_item == -1 and s.step == 0 and s.skipped == 0
    np.testing.assert_allclose(s.item_probabilities, 0.25)
    with pytest.raises(ValueError, match="seed"):
        core.initial_state(-1)


def test_kl_divergence_hand_computed():
    # two particles, two items; Σ_k = 1 so I_k ∝ exp(-½ d²)
    points = np.array([[0.0, 0.0], [1.0, 0.0]])
    weights = np.array([0.8, 0.2])
    means = np.array([[0.0, 0.0], [1.0, 0.0]])
    d = item_divergences(points, weights, means, [1.0, 1.0])
    q = np.array([1.0, math.exp(-0.5)])
    q /= q.sum()  # I_1 at the particles, normalised: [0.6225, 0.3775]
    expected_1 = np.sum(q * np.log(q / weights))
    expected_2 = np.sum(q[::-1] * np.log(q[::-1] / weights))
    np.testing.assert_allclose(d, [expected_1, expected_2])
    assert d[0] < d[1]


def test_kl_is_zero_when_the_weights_are_the_item_gaussian_and_finite_far_away():
    rng = np.random.default_rng(1)
    points = rng.normal(size=(50, 2))
    log_i = -0.5 * (points**2).sum(axis=1)
    w = resampling.normalise_log_weights(log_i)
    d = item_divergences(points, w, np.array([[0.0, 0.0], [1e3, 0.0]]), [1.0, 1.0])
    assert d[0] == pytest.approx(0.0, abs=1e-12)
    assert np.isfinite(d[1]) and d[1] > 0.0
    zero_weight = item_divergences(points, np.r_[0.0, np.full(49, 1 / 49)],
                                   np.zeros((1, 2)), [1.0, 1.0])
    assert np.isfinite(zero_weight[0])


def test_probabilities_are_a_softmax_of_minus_divergence():
    p = probabilities_from_divergences([0.0, 1.0, 2.0], temperature=1.0)
    np.testing.assert_allclose(p, np.exp([0.0, -1.0, -2.0]) / np.exp([0.0, -1.0, -2.0]).sum())
    np.testing.assert_allclose(probabilities_from_divergences([0.0, 2.0], 2.0),
                               [1 / (1 + math.exp(-1)), 1 - 1 / (1 + math.exp(-1))])


@pytest.mark.parametrize("item", [0, 1, 2, 3])
def test_straight_reach_converges_to_the_right_item_and_time_to_arrive(scene, core, item):
    t, z, crossing = synthetic_reach(scene.item_positions[item], seed=item)
    states = run(core, t, z, seed=item)
    predicted = np.array([s.predicted_item for s in states])
    assert np.all(predicted[:24] == -1) and predicted[24] >= 0  # "none" for T+Q steps
    decided = np.flatnonzero(predicted >= 0)
    last_half = decided[len(decided) // 2:]
    assert np.mean(predicted[last_half] == item) >= 0.95
    assert predicted[-1] == item and states[-1].item_probabilities.argmax() == item
    assert states[-1].item_probabilities[item] > 0.5
    # time to arrive (Γ crossing) over the last 75% of the decided part of the reach
    reach = decided[t[decided] <= crossing]
    late = reach[len(reach) // 4:]
    tta = np.array([states[i].time_to_arrive for i in late])
    rmse = np.sqrt(np.mean((tta - (crossing - t[late])) ** 2))
    assert rmse < 0.3, rmse
    assert states[-1].time_to_arrive < 0.2  # arrived
    for s in states[::10]:
        assert_finite(s)


def test_same_seed_is_bit_identical_and_another_seed_differs(scene, core):
    t, z, _ = synthetic_reach(scene.item_positions[2], duration=2.0)
    a, b, c = run(core, t, z, seed=5), run(core, t, z, seed=5), run(core, t, z, seed=6)
    for sa, sb in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.particles, sb.particles)
        np.testing.assert_array_equal(sa.weights, sb.weights)
        np.testing.assert_array_equal(sa.item_probabilities, sb.item_probabilities)
        assert sa.time_to_arrive == sb.time_to_arrive
    assert not np.array_equal(a[-1].particles, c[-1].particles)
    assert a[-1].time_to_arrive != c[-1].time_to_arrive


def test_step_leaves_its_input_state_alone(scene, core):
    t, z, _ = synthetic_reach(scene.item_positions[0], duration=1.0, hold=0.0)
    state = run(core, t, z)[-1]
    before = state.copy()
    core.step(state, t[-1] + DT, z[-1])
    core.step(state, t[-1] + DT, z[-1], valid=False)
    for f in dataclasses.fields(state):
        np.testing.assert_array_equal(getattr(state, f.name), getattr(before, f.name))


def test_cached_curve_features_equal_a_fresh_computation(scene, core):
    t, z, _ = synthetic_reach(scene.item_positions[1], duration=1.5, hold=0.0, curve=0.03)
    valid = np.ones(len(t), bool)
    valid[[30, 31, 37]] = False
    state = run(core, t, z, valid=valid)[-1]
    history = state.measurement_history(t[-1])
    fresh = curve_features(history.times, history.points, 20, 6)
    np.testing.assert_array_equal(fresh.array, state.features)


@pytest.mark.parametrize("bad", ["nan", "flag"])
def test_invalid_measurements_skip_the_update_and_are_counted(scene, core, bad):
    t, z, _ = synthetic_reach(scene.item_positions[3], duration=2.0)
    valid = np.ones(len(t), bool)
    valid[40:50] = False
    if bad == "nan":
        z = z.copy()
        z[40:50, 1] = np.nan
        valid[:] = True
    states = run(core, t, z, valid=valid)
    assert states[-1].skipped == 10
    assert states[49].received == states[39].received  # no history entry
    np.testing.assert_array_equal(states[49].history, states[39].history)
    for s in states[38:52]:
        assert_finite(s)
    assert states[-1].predicted_item == 3


def test_all_invalid_from_the_start_is_defined(core):
    state = core.initial_state(0)
    for i in range(40):
        state = core.step(state, i * DT, [np.nan, np.inf, 0.0])
    assert state.skipped == 40 and state.predicted_item == -1
    assert_finite(state)


def test_reach_shorter_than_t_plus_q_never_decides(scene, core):
    t, z, _ = synthetic_reach(scene.item_positions[0], duration=3.0)
    states = run(core, t[:24], z[:24])
    assert all(s.predicted_item == -1 for s in states)
    assert_finite(states[-1])
    np.testing.assert_allclose(states[-1].item_probabilities, 0.25)


@pytest.mark.parametrize("case", ["stationary", "behind", "duplicate_times", "far_away",
                                  "outwards"])
def test_degenerate_hand_motion_gives_finite_outputs(core, case):
    n = 60
    times = DT * np.arange(n)
    if case == "stationary":
        z = np.tile([0.02, 0.15, 0.35], (n, 1))
    elif case == "behind":  # behind Γ, still moving inwards
        z = np.column_stack([np.zeros(n), np.full(n, 0.06), -0.01 - 0.001 * np.arange(n)])
    elif case == "duplicate_times":
        z = np.column_stack([np.zeros(n), np.full(n, 0.1), 0.4 - 0.003 * np.arange(n)])
        times = np.repeat(times[: n // 2], 2)
    elif case == "far_away":
        z = np.tile([3.0, -2.0, 5.0], (n, 1))
    else:  # retracting
        z = np.column_stack([np.zeros(n), np.full(n, 0.1), 0.1 + 0.005 * np.arange(n)])
    state = core.initial_state(0)
    for i in range(n):
        state = core.step(state, times[i], z[i])
        assert_finite(state)
    if case == "behind":
        assert state.time_to_arrive < 0.2
    assert state.predicted_item in (0, 1, 2, 3)


def test_particles_stay_in_the_prior_box(scene, core):
    lo, hi = core.state_box()
    t, z, _ = synthetic_reach(scene.item_positions[3], start=(0.3, 0.3, 0.45), curve=0.08)
    for s in run(core, t, z):
        assert np.all(s.particles >= lo) and np.all(s.particles <= hi)


def test_a_user_cue_with_only_log_weight_and_an_extra_input(scene):
    # log_weight only, and a "gaze" input; ε = 0: the gaze kernel alone
    gaze_cue = load_example("custom_gaze_cue").GazeCue(std=0.03, epsilon=0.0)
    assert not hasattr(gaze_cue, "weight")
    params = ParticleFilterParams()
    core = IntentFilterCore(scene, params, [*default_cues(params), gaze_cue])
    stationary = [0.0, 0.15, 0.40]  # a hand that tells nothing
    state = core.initial_state(0)
    for i in range(30):
        state = core.step(state, i * DT, stationary, inputs={"gaze": scene.items_on_plane[3]})
    assert state.predicted_item == 3
    state = core.step(state, 30 * DT, stationary, inputs={"gaze": None})  # unconnected
    assert_finite(state)


def test_linear_product_underflow_falls_back_to_log_space(scene):
    class SharpCue(IntentCue):
        """A cue with ε = 0 whose linear weight underflows for every particle."""

        def prepare(self, history, scene):
            return np.array([0.2, 0.05])

        def weight(self, params, particles):
            return np.exp(self.log_weight(params, particles))

        def log_weight(self, params, particles):
            return -0.5 * ((particles[:, :2] - params) ** 2).sum(axis=1) / 1e-4**2

    core = IntentFilterCore(scene, ParticleFilterParams(), [SharpCue()])
    state = core.step(core.initial_state(0), 0.0, [0.0, 0.1, 0.3])
    assert_finite(state)
    # log space kept the information: the particles moved towards (0.2, 0.05)
    start = core.initial_state(0)
    assert (np.abs(state.previous_mean[:2] - [0.2, 0.05]).sum()
            < np.abs(start.previous_mean[:2] - [0.2, 0.05]).sum())


def test_many_particles_run_vectorised(scene):
    core = IntentFilterCore(scene, dataclasses.replace(ParticleFilterParams(),
                                                       num_particles=20000, iterations=2))
    t, z, _ = synthetic_reach(scene.item_positions[1], duration=1.0, hold=0.0)
    state = run(core, t[:30], z[:30])[-1]
    assert state.particles.shape == (20000, 3)
    assert_finite(state)
    # cues are evaluated in cache-sized blocks: same weights as in one go
    history = state.measurement_history(t[29])
    active = [(c, c.prepare(history, scene)) for c in core.cues]
    active = [(c, p) for c, p in active if p is not None]
    blocked, total = core._weigh(active, True, state.particles)
    np.testing.assert_allclose(blocked, core._linear_product(active, state.particles), rtol=1e-12)
    assert total == pytest.approx(blocked.sum())


# --- the process model (eqs. 5-7): prediction and motion term, without cues ---------------


def process_core(scene, **change):
    """The filter without cues (flat weights) and with a wide box: the process model alone."""
    change = {"state_min": [-10.0, -10.0, -10.0], "state_max": [10.0, 10.0, 10.0], **change}
    return IntentFilterCore(scene, dataclasses.replace(ParticleFilterParams(), **change), [])


def sorted_rows(x):
    return x[np.lexsort(x.T[::-1])]


def test_prediction_adds_the_motion_term_once_per_step_hand_computed(scene):
    # Σ = 0 and flat weights (every particle resampled once): x_t = x_{t-1} + m_t (eq. 7)
    core = process_core(scene, num_particles=4, iterations=3, transition_std=[0.0, 0.0, 0.0],
                        motion_gain=0.5)
    particles = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.1, 2.0], [0.1, 0.1, 2.0]])
    state = dataclasses.replace(core.initial_state(0), particles=particles,
                                weights=np.full(4, 0.25), previous_mean=np.array([0.0, 0.1, 2.0]),
                                motion=np.array([0.02, -0.01, -0.1]))
    after = core.step(state, 0.0, [0.0, 0.1, 0.3])
    # once per step, not once per iteration (N = 3 would give x + 3 m)
    np.testing.assert_allclose(sorted_rows(after.particles),
                               sorted_rows(particles + [0.02, -0.01, -0.1]), atol=1e-15)
    np.testing.assert_allclose(after.previous_mean, [0.07, 0.04, 1.4])
    # eq. 6 for the next step: 0.5 * ((0.07, 0.04, 1.4) - (0.0, 0.1, 2.0))
    np.testing.assert_allclose(after.motion, [0.035, -0.03, -0.3])
    assert after.time_to_arrive == pytest.approx(1.4)


def test_invalid_measurement_coasts_on_the_motion_term_hand_computed(scene):
    # one prediction, clipped to the box [-10, 10]² x [0, 3]; weights kept, no resampling
    core = process_core(scene, num_particles=4, transition_std=[0.0, 0.0, 0.0],
                        state_min=[-10.0, -10.0, 0.0], state_max=[10.0, 10.0, 3.0])
    particles = np.array([[0.0, 0.0, 1.0], [9.8, 0.0, 2.9], [0.0, -9.9, 0.5], [1.0, 1.0, 1.0]])
    weights = np.array([0.1, 0.2, 0.3, 0.4])
    state = dataclasses.replace(core.initial_state(0), particles=particles, weights=weights,
                                previous_mean=np.array([2.0, -2.0, 1.0]),
                                motion=np.array([0.5, -0.25, 0.25]))
    after = core.step(state, 0.0, [np.nan, 0.1, 0.3])
    np.testing.assert_allclose(after.particles, [[0.5, -0.25, 1.25], [10.0, -0.25, 3.0],
                                                 [0.5, -10.0, 0.75], [1.5, 0.75, 1.25]])
    np.testing.assert_array_equal(after.weights, weights)
    np.testing.assert_allclose(after.previous_mean, [2.8, -2.775, 1.45])
    np.testing.assert_allclose(after.motion, [0.8, -0.775, 0.45])  # x̄_t - x̄_{t-1}
    assert (after.skipped, after.received) == (1, 0)


@pytest.mark.parametrize("valid, draws", [(True, 4), (False, 1)])
def test_prediction_noise_is_gaussian_around_the_motion_term(scene, valid, draws):
    # eq. 5: x ~ N(x_{t-1} + m, Σ) per prediction; a valid step predicts N = 4 times (flat
    # weights keep every particle), so its spread is sqrt(N) Σ around x_{t-1} + m
    m = 20000
    std = np.array([0.01, 0.02, 0.05])
    core = process_core(scene, num_particles=m, iterations=4, transition_std=list(std))
    motion = np.array([0.01, -0.02, 0.1])
    state = dataclasses.replace(core.initial_state(0), particles=np.tile([0.0, 0.0, 1.0], (m, 1)),
                                motion=motion)
    after = core.step(state, 0.0, [0.0, 0.1, 0.3], valid=valid)
    spread = std * math.sqrt(draws)
    np.testing.assert_allclose(after.particles.mean(axis=0), [0.0, 0.0, 1.0] + motion,
                               atol=5 * spread.max() / math.sqrt(m))
    np.testing.assert_allclose(after.particles.std(axis=0), spread, rtol=0.03)


def test_first_motion_term_is_the_collapse_of_the_prior(scene):
    # step 1 predicts with m = 0; the m it hands on is x̄_1 - x̄_0, x̄_0 the uniform prior's mean
    core = IntentFilterCore(scene, dataclasses.replace(ParticleFilterParams(),
                                                       transition_std=[0.0, 0.0, 0.0]))
    start = core.initial_state(3)
    np.testing.assert_array_equal(start.motion, np.zeros(3))
    np.testing.assert_allclose(start.previous_mean, start.particles.mean(axis=0))
    hand = [0.2, 0.15, 0.40]  # one measurement: the hand has not moved
    first = core.step(start, 0.0, hand)
    np.testing.assert_allclose(first.motion, first.previous_mean - start.previous_mean)
    # with Σ = 0 only resampling moved the cloud: towards the hand's projection (W_r, eq. 16)
    target = scene.to_plane(np.asarray(hand))[:2]
    assert (np.linalg.norm(first.previous_mean[:2] - target)
            < np.linalg.norm(start.previous_mean[:2] - target) - 0.02)
    # step 2 moves every particle by that collapse (shown on a prediction-only step)
    second = core.step(first, DT, [np.nan] * 3)
    np.testing.assert_allclose(second.particles,
                               np.clip(first.particles + first.motion, *core.state_box()))
