"""The plane-free filter's cues that make its first answers honest, against hand-computed
values: the line fit's velocity standard error, each instant's evidence and its flat share
in W_r and W_e, the one-sided vertical tolerance, and W_e's travel distance uncapped by the
horizon. (The other cues' tests are in ``test_particle_filter_3d_core.py``.)"""

import math

import numpy as np
import pytest

from intentsim.systems.prosthesis import intent_cues_3d as cues

DT = 1.0 / 30.0


def row_with(u1, u1_std, t=0.0, p1=(0.0, 0.0, 0.0)):
    """A fitted path row with a given line (and the same tangent for the parabola)."""
    row = np.zeros(cues.PATH_COLUMNS)
    row[cues._T], row[cues._FITTED], row[cues._FILLED] = t, 1.0, 1.0
    row[cues._H] = row[cues._P1] = row[cues._P2] = p1
    row[cues._U1] = row[cues._U2] = u1
    row[cues._U1_STD] = u1_std
    return row


def test_the_line_velocity_standard_error_by_hand():
    # 3 frames with a bump of e in y: the line is flat at e/3, residuals -e/3, 2e/3, -e/3,
    # RSS = 2e²/3 over 3 (T - 2) = 3 degrees of freedom -> σ² = 2e²/9; the slope of 3
    # points dt apart has variance σ² / Σ(t - t̄)² = σ² / (2 dt²): σ_u = e / (3 dt)
    e = 0.003
    t = 0.4 + DT * np.arange(3)
    points = np.zeros((3, 3))
    points[1, 1] = e
    row = cues.fit_path(t, points, 3)
    np.testing.assert_allclose(row[cues._U1], 0.0, atol=1e-8)  # times quantised to 1 µs
    np.testing.assert_allclose(row[cues._P1], [0.0, e / 3, 0.0], atol=1e-10)
    assert row[cues._U1_STD] == pytest.approx(e / (3 * DT), rel=1e-5)  # 0.03 m/s
    # an exact line has no residual: σ_u = 0
    line = cues.fit_path(t, np.outer(t - t[-1], [0.3, 0.0, -0.1]), 3)
    assert line[cues._U1_STD] == pytest.approx(0.0, abs=1e-7)


def test_the_velocity_standard_error_matches_the_scatter_of_white_noise():
    t = DT * np.arange(5)
    clean = np.outer(t, [0.3, 0.0, -0.2])
    rng = np.random.default_rng(2)
    rows = np.array([cues.fit_path(t, clean + rng.normal(0, 0.005, clean.shape), 5)
                     for _ in range(400)])
    scatter = rows[:, cues._U1].std(axis=0).mean()  # 0.005 / (DT sqrt(10)): 0.047 m/s
    assert scatter == pytest.approx(0.005 / (DT * math.sqrt(10.0)), rel=0.1)
    assert np.sqrt((rows[:, cues._U1_STD] ** 2).mean()) == pytest.approx(scatter, rel=0.1)


def test_evidence_is_the_share_of_the_squared_speed_that_is_not_noise():
    rows = np.array([row_with([0.04, 0.0, 0.0], 0.01), row_with([0.0, 0.0, -0.5], 0.0),
                     row_with([0.01, 0.0, 0.0], 0.0)])  # the last is below θ: dropped
    paths = cues.moving_paths(rows, 0.0, order=1, speed_threshold=0.03, decay=0.5,
                              horizon=3.0, speed_noise=0.03)
    # 0.0016 / (0.0016 + 3·0.0001 + 0.0009) = 4/7; 0.25 / (0.25 + 0.0009)
    np.testing.assert_allclose(paths.evidence, [4 / 7, 0.25 / 0.2509])
    np.testing.assert_allclose(paths.mixture, [2 / 3, 1 / 3])
    np.testing.assert_allclose(paths.kernel_weights, [2 / 3 * 4 / 7, 1 / 3 * 0.25 / 0.2509])
    assert paths.flat == pytest.approx(1.0 - paths.kernel_weights.sum())
    # without a noise model every instant counts in full (the paper's mixture)
    full = cues.moving_paths(rows, 0.0, order=1, speed_threshold=0.03, decay=0.5,
                             horizon=3.0)
    np.testing.assert_array_equal(full.evidence, [1.0, 1.0])
    assert full.flat == 0.0


def test_w_r_and_w_e_give_the_unresolved_share_to_a_flat_component():
    r = 0.25
    paths = cues.PathSet([[0, 0, 0]], [[0.5, 0, 0]], [[0, 0, 0]], [math.inf], [0.0], [1.0],
                         evidence=[r])
    goals = np.array([[0.4, 0.03, 0.0, 0.8], [-0.1, 0.0, 0.0, 0.2]])
    w = cues.trajectory_weight(paths, paths.geometry(goals), std=0.03, angle_std=0.25,
                               epsilon=0.05)
    ahead = math.exp(-0.5 * 0.03**2 / (0.03**2 + (0.25 * 0.4) ** 2))
    behind = math.exp(-0.5 * 0.1**2 / 0.03**2)
    np.testing.assert_allclose(w, [0.05 + (1 - r) + r * ahead, 0.05 + (1 - r) + r * behind])
    targets = np.array([[0.8], [0.5]])
    w = cues.arrival_weight(paths, targets, goals[:, 3], std=0.3, epsilon=0.05)
    np.testing.assert_allclose(w, [0.05 + (1 - r) + r, 0.05 + (1 - r) + r * math.exp(-0.5)])
    # no evidence at all: both cues are flat
    none = cues.PathSet([[0, 0, 0]], [[0.5, 0, 0]], [[0, 0, 0]], [math.inf], [0.0], [1.0],
                        evidence=[0.0])
    np.testing.assert_allclose(
        cues.trajectory_weight(none, none.geometry(goals), 0.03, 0.25, 0.05), 1.05)


def test_the_vertical_tolerance_is_one_sided():
    # a ray along x at y = 0, kernel twice as wide vertically (metric 1/2): a goal 4 cm
    # *below* the ray (the lift's excuse) is missed by 2 cm in the metric, one 4 cm
    # *above* by the full 4 cm, one 4 cm aside by 4 cm
    metric = [1.0, 0.5, 1.0]
    paths = cues.PathSet([[0, 0, 0]], [[0.5, 0, 0]], [[0, 0, 0]], [math.inf], [0.0], [1.0],
                         metric=metric)
    goals = np.array([[0.4, -0.04, 0.0], [0.4, 0.04, 0.0], [0.4, 0.0, 0.04]])
    tau, dist2, range2 = paths.geometry(goals)
    np.testing.assert_allclose(tau[:, 0], 0.8)
    np.testing.assert_allclose(dist2[:, 0], [0.02**2, 0.04**2, 0.04**2], atol=1e-15)
    np.testing.assert_allclose(range2[:, 0], 0.4**2)
    # a rising ray: at its closest approach to a goal level with its origin it passes
    # above it (tolerated); to a goal on it, 0
    rising = cues.PathSet([[0, 0, 0]], [[0.4, 0.1, 0]], [[0, 0, 0]], [math.inf], [0.0],
                          [1.0], metric=metric)
    goals = np.array([[0.4, 0.0, 0.0], [0.4, 0.1, 0.0]])
    tau, dist2, _ = rising.geometry(goals)
    u = np.array([0.4, 0.05, 0.0])  # in the metric
    t_star = 0.16 / (u @ u)
    miss = t_star * u - np.array([0.4, 0.0, 0.0])  # the path is above: no correction
    np.testing.assert_allclose(dist2[:, 0], [miss @ miss, 0.0], atol=1e-15)
    # a symmetric metric changes nothing
    plain = cues.PathSet([[0, 0, 0]], [[0.5, 0, 0]], [[0, 0, 0]], [math.inf], [0.0], [1.0])
    _, dist2, _ = plain.geometry(np.array([[0.4, -0.04, 0.0], [0.4, 0.04, 0.0]]))
    np.testing.assert_allclose(dist2[:, 0], [0.04**2, 0.04**2], atol=1e-15)


def test_w_e_travels_to_the_goal_not_to_the_end_of_the_horizon():
    # a slow ray (0.05 m/s, the first frames after onset) with a 3 s horizon ends 15 cm
    # out; a goal 40 cm ahead is 8 s away along it at that speed, not 3 s
    paths = cues.PathSet([[0, 0, 0]], [[0.05, 0, 0]], [[0, 0, 0]], [3.0], [0.0], [1.0])
    goal = np.array([[0.4, 0.02, 0.0, 0.0]])
    assert paths.closest_times(goal)[0, 0] == pytest.approx(3.0)
    assert paths.closest_times(goal, horizon=False)[0, 0] == pytest.approx(8.0)
    tau, _, _, free = paths.geometry(goal, free=True)
    assert tau[0, 0] == pytest.approx(3.0) and free[0, 0] == pytest.approx(8.0)
    assert paths.closest_times(-goal, horizon=False)[0, 0] == 0.0  # behind: 0
    targets = cues.arrival_targets(paths, free, goal, np.zeros(3), arrival_radius=0.05,
                                   max_time=10.0, acceleration=False)
    assert targets[0, 0] == pytest.approx(8.0)
    # a parabola's τ_max is where it stops advancing: always kept
    braking = cues.PathSet([[0, 0, 0]], [[1.0, 0, 0]], [[-1.0, 0, 0]], [1.0], [0.0], [1.0])
    assert braking.closest_times(np.array([[2.0, 0, 0]]), horizon=False)[0, 0] == (
        pytest.approx(1.0))
