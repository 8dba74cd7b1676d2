"""The baseline estimators' maths against values worked out by hand on a 3-item toy scene."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from intentsim.systems.prosthesis import baseline_estimators_core as core
from intentsim.systems.prosthesis.scene import make_scene
from intentsim.systems.shared.system_contexts import check_positive, check_timing

# Three items in a row, 20 cm apart, 10 cm behind Γ (z = 0).
TOY = make_scene(["a", "b", "c"], [[-0.2, 0.0, -0.1], [0.0, 0.0, -0.1], [0.2, 0.0, -0.1]])
ITEMS = TOY.item_positions

coordinates = st.floats(-1.0, 1.0, allow_nan=False)
points = st.tuples(coordinates, coordinates, coordinates).map(np.array)


def test_softmax_and_uniform():
    np.testing.assert_allclose(core.softmax([0.0, math.log(2.0)]), [1 / 3, 2 / 3])
    np.testing.assert_allclose(core.softmax([0.0, 1.0], temperature=0.5),
                               np.array([1.0, math.e**2]) / (1.0 + math.e**2))
    np.testing.assert_allclose(core.softmax([1000.0, 0.0]), [1.0, 0.0])  # no overflow
    np.testing.assert_allclose(core.uniform(4), 0.25)


@pytest.mark.parametrize("scores, expected", [
    ([1.0, 2.0, 3.0], 2),
    ([3.0, 3.0, 1.0], -1),  # exact tie
    ([1.0, 1.0 + 1e-12, 0.0], -1),  # within the tolerance
    ([1.0, 1.0 + 1e-6, 0.0], 1),  # outside it
    ([5e3, 5e3 * (1 + 1e-12), 0.0], -1),  # relative for large scores
    ([1.0, np.nan, 0.0], -1),
])
def test_decide(scores, expected):
    assert core.decide(scores) == expected


def test_time_to_arrive():
    assert core.time_to_arrive(0.3, 0.6) == pytest.approx(0.5)
    assert core.time_to_arrive(0.3, 1e-4) == -1.0  # at rest
    assert core.time_to_arrive(0.3, math.nan) == -1.0


def test_validity():
    assert core.is_valid_measurement([0.0, 0.0, 0.0])
    assert core.is_valid_measurement([0.0, 0.0, 0.0], 1.0)
    assert not core.is_valid_measurement([0.0, 0.0, 0.0], 0.5)
    assert not core.is_valid_measurement([0.0, np.nan, 0.0], 1.0)


@pytest.mark.parametrize("call, message", [
    (lambda: core.check_items([[0, 0, 0]]), "K >= 2"),
    (lambda: core.check_items([[0, 0, 0], [0, np.nan, 0]]), "finite"),
    (lambda: check_positive(0.0, "beta"), "beta"),
    (lambda: check_positive(math.inf, "beta"), "beta"),
    (lambda: check_positive(True, "beta"), "beta"),
    (lambda: check_positive("1", "beta"), "beta"),
    (lambda: check_timing(0.0, 0.0), "period"),
    (lambda: check_timing(0.1, 0.1), "offset"),
    (lambda: check_timing(0.1, -0.01), "offset"),
])
def test_bad_arguments(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# -- nearest item --------------------------------------------------------------

def test_nearest_item_by_hand():
    # distances from (0.05, 0, -0.1): a 0.25, b 0.05, c 0.15 (m)
    estimate = core.nearest_item_estimate(ITEMS, [0.05, 0.0, -0.1], length_scale=0.05)
    np.testing.assert_allclose(core.distances(ITEMS, [0.05, 0.0, -0.1]), [0.25, 0.05, 0.15])
    e = np.exp([-5.0, -1.0, -3.0])
    np.testing.assert_allclose(estimate.item_probabilities, e / e.sum())
    assert estimate.predicted_item == 1
    assert estimate.time_to_arrive == -1.0


def test_nearest_item_tie_between_two_items():
    estimate = core.nearest_item_estimate(ITEMS, [0.1, 0.3, 0.2])  # equidistant from b and c
    assert estimate.predicted_item == -1
    assert estimate.item_probabilities[1] == pytest.approx(estimate.item_probabilities[2])


# -- heading -------------------------------------------------------------------

def test_push_window_keeps_the_newest_rows_oldest_first():
    window, count = np.zeros((3, 2)), 0
    for sample in ([1, 1], [2, 2], [3, 3], [4, 4]):
        window, count = core.push_window(window, count, sample)
    np.testing.assert_array_equal(window, [[2, 2], [3, 3], [4, 4]])
    assert count == 3


def test_heading_by_hand():
    # Straight toward b along -z: 0.1 m in 5 frames (1/6 s), i.e. 0.6 m/s.
    t = np.arange(6) / 30.0
    z = 0.3 - 0.02 * np.arange(6)
    window = np.column_stack([np.zeros(6), np.zeros(6), z, t])
    cos = core.heading_cosines(ITEMS, window[0, :3], window[-1, :3])
    # to a: (-0.2, 0, -0.3), so cos = 0.3 / sqrt(0.13); to b: (0, 0, -0.3), cos = 1.
    np.testing.assert_allclose(cos, [0.3 / math.sqrt(0.13), 1.0, 0.3 / math.sqrt(0.13)])
    estimate = core.heading_estimate(ITEMS, window, 6, temperature=0.1)
    assert estimate.predicted_item == 1
    np.testing.assert_allclose(estimate.item_probabilities, core.softmax(cos / 0.1))
    assert estimate.time_to_arrive == pytest.approx(0.3 / 0.6)  # 0.3 m to b at 0.6 m/s


def test_heading_undecided_until_the_window_is_full_and_at_rest():
    window = np.zeros((6, 4))
    window[:, 2], window[:, 3] = 0.3, np.arange(6) / 30.0
    undecided = core.heading_estimate(ITEMS, window, 5)
    assert undecided.predicted_item == -1 and undecided.time_to_arrive == -1.0
    np.testing.assert_allclose(undecided.item_probabilities, 1 / 3)
    at_rest = core.heading_estimate(ITEMS, window, 6)  # no displacement: every cosine 0
    assert at_rest.predicted_item == -1 and at_rest.time_to_arrive == -1.0
    np.testing.assert_allclose(at_rest.item_probabilities, 1 / 3)


def test_heading_tie_between_symmetric_items():
    # Moving toward the midpoint of a and b: equally aligned with both, less with c.
    start, end = np.array([-0.1, 0.0, 0.3]), np.array([-0.1, 0.0, 0.2])
    window = np.array([[*start, 0.0], [*end, 0.1]])
    estimate = core.heading_estimate(ITEMS, window, 2)
    assert estimate.predicted_item == -1
    assert estimate.item_probabilities[0] == pytest.approx(estimate.item_probabilities[1])
    assert estimate.item_probabilities[2] < estimate.item_probabilities[0]


# -- goal inference ------------------------------------------------------------

def test_path_accumulates_length_and_speed():
    path = core.initial_path_state()
    path = core.extend_path(path, [0.0, 0.0, 0.3], 0.0)
    assert path.count == 1 and path.path_length == 0.0 and math.isnan(path.speed)
    path = core.extend_path(path, [0.0, 0.0, 0.2], 0.1)
    path = core.extend_path(path, [0.1, 0.0, 0.2], 0.3)  # a gap: the step spans it
    np.testing.assert_allclose(path.start, [0.0, 0.0, 0.3])
    np.testing.assert_allclose(path.last, [0.1, 0.0, 0.2])
    assert path.path_length == pytest.approx(0.2)
    assert path.speed == pytest.approx(0.1 / 0.2)
    assert path.count == 3


def test_goal_inference_by_hand():
    # S = (0, 0, 0.3), Q = (0.1, 0, 0.2) one straight step: C = sqrt(0.02).
    path = core.extend_path(core.extend_path(core.initial_path_state(), [0.0, 0.0, 0.3], 0.0),
                            [0.1, 0.0, 0.2], 0.1)
    c = math.sqrt(0.02)
    v_q = [math.sqrt(0.18), math.sqrt(0.1), math.sqrt(0.1)]  # a, b, c from Q
    v_s = [math.sqrt(0.2), 0.4, math.sqrt(0.2)]  # a, b, c from S
    costs = [c + q - s for q, s in zip(v_q, v_s, strict=True)]  # 0.1185, 0.0576, 0.0104
    np.testing.assert_allclose(core.goal_costs(ITEMS, path.start, path.last, path.path_length),
                               costs)
    estimate = core.goal_inference_estimate(ITEMS, path, beta=20.0)
    e = np.exp(-20.0 * np.array(costs))
    np.testing.assert_allclose(estimate.item_probabilities, e / e.sum())
    assert estimate.predicted_item == 2
    # V_c(Q) / speed, speed = sqrt(0.02) / 0.1 s
    assert estimate.time_to_arrive == pytest.approx(math.sqrt(0.1) / (c / 0.1))


def test_goal_inference_undecided_before_and_at_the_start():
    before = core.goal_inference_estimate(ITEMS, core.initial_path_state())
    at_start = core.goal_inference_estimate(
        ITEMS, core.extend_path(core.initial_path_state(), [0.0, 0.0, 0.3], 0.0))
    for estimate in (before, at_start):
        assert estimate.predicted_item == -1 and estimate.time_to_arrive == -1.0
        np.testing.assert_allclose(estimate.item_probabilities, 1 / 3)


@given(start=points, current=points, length=st.floats(0.0, 10.0),
       beta=st.floats(0.1, 1e4))
@settings(max_examples=60, deadline=None)
@example(
    start=np.array([0., 0., 0.]),
    current=np.array((1.2393135522321691e-08, 0.0, 1.0)),
    length=4.0,
    beta=1.0,
).via('discovered failure')
def test_goal_inference_probabilities_do_not_depend_on_the_path_length(
        start, current, length, beta):
    base = core.PathState(start, current, 1.0, 0.0, 0.5, 2)
    longer = base._replace(path_length=length)
    a = core.goal_inference_estimate(ITEMS, base, beta)
    b = core.goal_inference_estimate(ITEMS, longer, beta)
    np.testing.assert_allclose(a.item_probabilities, b.item_probabilities, atol=1e-9)
    assert a.predicted_item == b.predicted_item
    assert np.all(np.isfinite(a.item_probabilities))
    assert a.item_probabilities.sum() == pytest.approx(1.0)


# -- invariants ----------------------------------------------------------------

@given(point=points, length_scale=st.floats(1e-3, 10.0))
@settings(max_examples=60, deadline=None)
def test_nearest_item_probabilities_are_a_distribution(point, length_scale):
    estimate = core.nearest_item_estimate(ITEMS, point, length_scale)
    p = estimate.item_probabilities
    assert np.all(np.isfinite(p)) and np.all(p >= 0) and p.sum() == pytest.approx(1.0)
    d = core.distances(ITEMS, point)
    if estimate.predicted_item >= 0:
        assert d[estimate.predicted_item] == d.min()


@given(start=points, end=points, temperature=st.floats(1e-3, 10.0))
@settings(max_examples=60, deadline=None)
def test_heading_probabilities_are_a_distribution(start, end, temperature):
    window = np.array([[*start, 0.0], [*end, 0.1]])
    estimate = core.heading_estimate(ITEMS, window, 2, temperature)
    p = estimate.item_probabilities
    assert np.all(np.isfinite(p)) and np.all(p >= 0) and p.sum() == pytest.approx(1.0)
    cos = core.heading_cosines(ITEMS, start, end)
    assert np.all(np.abs(cos) <= 1.0)
    if estimate.predicted_item >= 0:
        assert cos[estimate.predicted_item] == cos.max()
        assert estimate.time_to_arrive == -1.0 or estimate.time_to_arrive >= 0.0
