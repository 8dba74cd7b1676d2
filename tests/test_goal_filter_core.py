"""The goal filter's pure core: a two-item recursion by hand, invariants for any K and any
measurements, degenerate geometry, goal inference as a special case, the model file."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from intentsim.systems.prosthesis import baseline_estimators_core as bc
from intentsim.systems.prosthesis import goal_filter_core as gf

TWO = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]])


def model_of(cues=gf.CUES, weights=None, eps=0.01, tta=("bias", "log_distance", "log_speed"),
             theta=(0.0, 1.0, -1.0), **hyper):
    weights = np.linspace(1.0, 2.0, len(cues)) if weights is None else weights
    return gf.GoalFilterModel(np.asarray(weights, dtype=float), eps, np.asarray(theta),
                              cue_names=tuple(cues), tta_feature_names=tuple(tta), **hyper)


def test_two_item_recursion_by_hand():
    w1, w2, eps = 30.0, 2.0, 0.1
    model = model_of(("approach", "progress"), [w1, w2], eps)
    x = [np.array([0.0, 0.0, 0.2]), np.array([0.02, 0.0, 0.15]), np.array([0.05, 0.0, 0.1])]
    t = [0.0, 0.1, 0.2]
    d = [[math.dist(p, g) for g in TWO] for p in x]
    state = gf.initial_state(model, 2)
    state, e = gf.step(model, TWO, state, t[0], x[0])
    np.testing.assert_allclose(e.item_probabilities, [0.5, 0.5])
    assert e.predicted_item == -1 and e.time_to_arrive == -1.0  # every cue is 0 at x_0
    state, e = gf.step(model, TWO, state, t[1], x[1])
    score = [w1 * (d[0][k] - d[1][k]) + w2 * (1 - d[1][k] / d[0][k]) for k in range(2)]
    b1 = np.exp(score) / np.sum(np.exp(score))  # b̄ of a uniform b is uniform
    np.testing.assert_allclose(e.item_probabilities, b1)
    assert e.predicted_item == 0
    speed = math.dist(x[1], x[0]) / 0.1
    assert e.time_to_arrive == pytest.approx(d[1][0] / speed)
    state, e = gf.step(model, TWO, state, t[2], x[2])
    prior = (1 - eps) * b1 + eps * b1[::-1]  # stay 1 − ε, switch ε/(K − 1) = ε
    score = [w1 * (d[1][k] - d[2][k]) + w2 * (1 - d[2][k] / d[0][k]) for k in range(2)]
    b2 = np.exp(score) * prior
    np.testing.assert_allclose(e.item_probabilities, b2 / b2.sum())
    speed = math.dist(x[2], x[0]) / 0.2  # the window (m = 5) still holds x_0
    assert e.time_to_arrive == pytest.approx(d[2][0] / speed)
    assert state.count == 3 and state.path_length == pytest.approx(
        math.dist(x[0], x[1]) + math.dist(x[1], x[2]))


def test_the_cues_by_hand():
    model = model_of(velocity_frames=1, reference_distance=0.05, speed_scale=0.1)
    items = np.array([[0.0, 0.0, -0.3], [0.3, 0.0, 0.0], [0.0, 0.0, 0.0]])  # item 2 at x_0
    state = gf.initial_state(model, 3)
    for time, point in [(0.0, [0.0, 0.0, 0.0]), (0.5, [0.0, 0.0, -0.1])]:
        state = gf.advance_path(model, items, state, point, time)
    g = gf.geometry(model, items, state)
    phi = dict(zip(gf.CUES, gf.all_cues(model, g).T, strict=True))
    np.testing.assert_allclose(phi["approach"], [0.1, 0.3 - math.hypot(0.3, 0.1), -0.1])
    np.testing.assert_allclose(phi["progress_rate"], phi["approach"] / [0.3, 0.3, 0.05])
    cos1 = -0.1 / math.hypot(0.3, 0.1)  # moving along −z; item 1 lies at +x, +z of x_t
    np.testing.assert_allclose(phi["alignment"], [1.0, cos1, -1.0])
    np.testing.assert_allclose(phi["alignment_gated"], phi["alignment"] * 0.2 / 0.3)
    np.testing.assert_allclose(phi["alignment_start"], [1.0, 0.0, 0.0])  # no line to item 2
    np.testing.assert_allclose(phi["progress"], [1 / 3, 1 - math.hypot(0.3, 0.1) / 0.3, -2.0])
    np.testing.assert_allclose(phi["cost"], phi["progress"] - 0.1 / np.array([0.3, 0.3, 0.05]))
    # Straight at item 0: on its line, no miss, no bow residual. Item 1's line runs along
    # +x: the hand has made no progress on it (s = 0) and moves across it (h∥ = 0), so
    # N = 0, but the two points lie 0 and 0.1 m off it: residual sqrt(0.01 / 2) / R.
    assert phi["bow_miss"][0] == pytest.approx(0.0) and phi["bow_fit"][0] == pytest.approx(0.0)
    assert phi["bow_miss"][1] == pytest.approx(0.0)
    assert phi["bow_fit"][1] == pytest.approx(-math.sqrt(0.01 / 2) / 0.3)


def test_goal_inference_is_the_filter_with_one_cue():
    beta = bc.GOAL_INFERENCE_BETA
    model = model_of(("approach",), [beta], gf.MIN_SWITCH)
    items = np.array([[-0.2, 0.05, -0.3], [0.0, 0.05, -0.35], [0.2, 0.05, -0.3]])
    rng = np.random.default_rng(0)
    z = np.linspace([0.0, 0.04, 0.0], items[1] + [0.05, 0, 0], 30) + rng.normal(0, 0.004,
                                                                                (30, 3))
    t = np.arange(30) / 30.0
    probabilities, predicted, _ = gf.run_reach(model, items, t, z)
    path = bc.initial_path_state()
    for k in range(30):
        path = bc.extend_path(path, z[k], t[k])
        reference = bc.goal_inference_estimate(items, path, beta)
        np.testing.assert_allclose(probabilities[k], reference.item_probabilities, atol=1e-4)
        if k > 0:
            assert predicted[k] == reference.predicted_item


@st.composite
def scenes_and_measurements(draw):
    k = draw(st.integers(2, 7))
    items = np.array(draw(st.lists(st.tuples(*[st.floats(-0.5, 0.5)] * 3), min_size=k,
                                   max_size=k)))
    gaps = np.linalg.norm(items[:, None] - items[None], axis=2) + np.eye(k)
    assume(gaps.min() > 1e-3)
    frames = draw(st.integers(1, 25))
    rows = st.one_of(st.tuples(*[st.floats(-0.6, 0.6)] * 3),
                     st.just((math.nan, math.nan, math.nan)), st.sampled_from(list(items)))
    z = np.array(draw(st.lists(rows, min_size=frames, max_size=frames)), dtype=float)
    weights = np.array(draw(st.lists(st.floats(-300, 300), min_size=len(gf.CUES),
                                     max_size=len(gf.CUES))))
    eps = draw(st.floats(gf.MIN_SWITCH, gf.MAX_SWITCH))
    theta = np.array(draw(st.lists(st.floats(-5, 5), min_size=3, max_size=3)))
    return items, z, model_of(weights=weights, eps=eps, theta=theta)


@settings(max_examples=60, deadline=None)
@given(scenes_and_measurements())
def test_outputs_are_a_distribution_for_any_scene_and_measurements(case):
    items, z, model = case
    t = np.arange(len(z)) / 30.0
    probabilities, predicted, tta = gf.run_reach(model, items, t, z)
    assert np.all(np.isfinite(probabilities)) and np.all(probabilities >= 0)
    np.testing.assert_allclose(probabilities.sum(axis=1), 1.0, atol=1e-9)
    assert set(predicted.tolist()) <= set(range(-1, len(items)))
    assert np.all(np.isfinite(tta)) and np.all((tta >= 0) | (tta == -1.0))
    assert np.all(tta <= model.max_time_to_arrive)


def test_a_hand_at_rest_and_an_item_at_the_start_stay_finite():
    model = model_of()
    items = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, -0.2], [-0.2, 0.0, -0.2]])
    t = np.arange(20) / 30.0
    for rest in ([0.0, 0.0, 0.0], [0.0, 0.1, 0.3]):  # at item 0, and away from every item
        probabilities, predicted, tta = gf.run_reach(model, items, t, np.tile(rest, (20, 1)))
        np.testing.assert_allclose(probabilities, 1 / 3)  # nothing moved: no evidence
        assert np.all(predicted == -1) and np.all(tta == -1.0)
    z = np.linspace([0.0, 0.0, 0.0], [0.2, 0.0, -0.2], 20)  # from item 0 to item 1
    probabilities, predicted, tta = gf.run_reach(model, items, t, z)
    assert np.all(np.isfinite(probabilities)) and np.all(np.isfinite(tta))
    assert predicted[-1] == 1


def test_coinciding_items_are_refused():
    with pytest.raises(ValueError, match="items 0 and 2 coincide"):
        gf.check_goal_items([[0.1, 0, 0], [0.2, 0, 0], [0.1, 0, 0]])
    with pytest.raises(ValueError, match="coincide"):
        gf.run_reach(model_of(), [[0.1, 0, 0], [0.1, 0, 0]], [0.0], [[0.0, 0.0, 0.0]])


def test_a_dropped_frame_holds_everything():
    model = model_of()
    state = gf.initial_state(model, 2)
    state, _ = gf.step(model, TWO, state, 0.0, [0.0, 0.0, 0.2])
    state, before = gf.step(model, TWO, state, 0.1, [0.02, 0.0, 0.15])
    for t, z, valid in [(0.2, [np.nan] * 3, True), (0.2, [0.5, 0.5, 0.5], False),
                        (math.nan, [0.5, 0.5, 0.5], True)]:
        held, after = gf.step(model, TWO, state, t, z, valid)
        for a, b in zip(held, state, strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(after.item_probabilities, before.item_probabilities)
        assert after[1:] == before[1:]


def test_save_and_load_round_trip(tmp_path):
    model = model_of(training={"subjects": [0, 1], "note": "by hand"}, velocity_frames=4)
    path = model.save(tmp_path / "goal.npz")
    loaded = gf.load_goal_filter(path)
    np.testing.assert_array_equal(loaded.weights, model.weights)
    np.testing.assert_array_equal(loaded.tta_coefficients, model.tta_coefficients)
    assert loaded.cue_names == model.cue_names and loaded.velocity_frames == 4
    assert loaded.switch_probability == model.switch_probability
    assert loaded.training == {"subjects": [0, 1], "note": "by hand"}
    with np.load(path, allow_pickle=False) as npz:
        assert set(npz.files) == {"metadata", "weights", "tta_coefficients"}


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("case, message", [
    ("random", "not an .npz"), ("no_metadata", "no metadata"),
    ("other_format", "not a goal filter model"), ("version", "version 99"),
    ("no_weights", "'weights'"), ("bad_cue", "cue names"), ("short", "one per cue"),
    ("no_key", "lacks"), ("eps", "switch_probability")])
def test_corrupt_files_are_clear_errors(tmp_path, case, message):
    good = tmp_path / "good.npz"
    model_of(("approach",), [1.0]).save(good)
    with np.load(good) as npz:
        arrays = {name: npz[name] for name in npz.files}
    import json
    meta = json.loads(str(arrays["metadata"]))
    path = tmp_path / f"{case}.npz"
    if case == "random":
        path.write_bytes(b"\x00garbage" * 10)
    elif case == "no_metadata":
        _write(path, weights=arrays["weights"])
    elif case == "no_weights":
        _write(path, metadata=arrays["metadata"], tta_coefficients=arrays["tta_coefficients"])
    else:
        edits = {"other_format": {"format": "intentsim-hmm-bank"},
                 "version": {"format_version": 99}, "bad_cue": {"cue_names": ["psychic"]},
                 "short": {"cue_names": ["approach", "progress"]}, "eps": {
                     "switch_probability": 0.9}, "no_key": {}}[case]
        meta.update(edits)
        if case == "no_key":
            del meta["speed_scale"]
        _write(path, **{**arrays, "metadata": np.array(json.dumps(meta))})
    with pytest.raises(ValueError, match=message) as info:
        gf.load_goal_filter(path)
    assert str(path) in str(info.value)


def test_bad_models_are_refused():
    with pytest.raises(ValueError, match="one per cue"):
        model_of(("approach",), [1.0, 2.0])
    with pytest.raises(ValueError, match="velocity_frames"):
        model_of(velocity_frames=0)
    with pytest.raises(ValueError, match="speed_scale"):
        model_of(speed_scale=-1.0)
    with pytest.raises(ValueError, match="finite"):
        model_of(("approach",), [math.nan])
