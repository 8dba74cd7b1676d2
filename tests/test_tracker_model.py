import numpy as np
import pytest

from intentsim.systems.prosthesis import tracker_model as tm


def run(params, positions, seed=0):
    layout = tm.state_layout(params)
    state = tm.initial_state(params, seed)
    out = []
    for p in positions:
        state = tm.step(state, p, seed, params)
        out.append((state[layout.output].copy(), state[layout.valid]))
    return out, state, layout


def quiet(**kw):
    base = dict(bias_scatter=0.0, noise_std=[0, 0, 0], drop_probability=0.0)
    return tm.TrackerParams(**(base | kw))


def test_latency_in_whole_frames():
    params = quiet(latency=2 / 30)
    positions = [np.array([0.01 * k, 0, 0]) for k in range(6)]
    out, _, _ = run(params, positions)
    xs = [o[0][0] for o in out]
    np.testing.assert_allclose(xs, [0, 0, 0, 0.01, 0.02, 0.03], atol=1e-12)


def test_fast_motion_lags_at_max_speed():
    params = quiet(latency=0.0, max_speed=0.3)
    positions = [np.array([0.0, 0, 0])] + [np.array([1.0, 0, 0])] * 3
    out, _, _ = run(params, positions)
    step = 0.3 / 30
    np.testing.assert_allclose([o[0][0] for o in out], [0, step, 2 * step, 3 * step])


def test_noise_and_bias_statistics():
    params = tm.TrackerParams(latency=0.0, drop_probability=0.0, bias=[0.01, 0, 0],
                              bias_scatter=0.0, noise_std=[0.004, 0.006, 0.002])
    out, _, _ = run(params, [np.zeros(3)] * 4000)
    z = np.array([o[0] for o in out])
    np.testing.assert_allclose(z.mean(axis=0), [0.01, 0, 0], atol=4e-4)
    np.testing.assert_allclose(z.std(axis=0), [0.004, 0.006, 0.002], rtol=0.06)


def test_dropouts_hold_the_last_value_and_match_the_gilbert_rate():
    params = quiet(latency=0.0, drop_probability=0.05, mean_dropout_frames=3)
    positions = [np.array([0.001 * k, 0, 0]) for k in range(20000)]
    out, _, _ = run(params, positions)
    valid = np.array([o[1] for o in out])
    expected = 0.05 / (0.05 + 1 / 3)  # stationary dropout fraction
    assert np.mean(valid < 0.5) == pytest.approx(expected, rel=0.1)
    # Bursts, not single frames: a dropout lasts mean_dropout_frames on average.
    edges = np.diff(np.concatenate([[0], (valid < 0.5).astype(int), [0]]))
    lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert lengths.mean() == pytest.approx(3.0, rel=0.1)
    k = int(np.flatnonzero(valid < 0.5)[5])
    last_valid = max(i for i in range(k) if valid[i] > 0.5)
    # Every dropped frame up to k holds what the last valid one measured (the hand's
    # position then: a quiet tracker), not where the hand has gone since.
    for j in range(last_valid + 1, k + 1):
        np.testing.assert_array_equal(out[j][0], out[last_valid][0])
    np.testing.assert_allclose(out[last_valid][0], positions[last_valid], rtol=0, atol=1e-12)
    assert out[k][0][0] < positions[k][0]


def test_nan_input_is_an_invalid_frame_not_a_nan_output():
    params = quiet(latency=0.0)
    out, state, layout = run(params, [np.zeros(3), np.full(3, np.nan), np.ones(3) * 0.001])
    assert out[1][1] == 0.0 and np.all(np.isfinite(out[1][0]))
    assert out[2][1] == 1.0 and np.all(np.isfinite(state))


def test_same_seed_same_measurements_other_seed_other():
    params = tm.TrackerParams()
    a = run(params, [np.zeros(3)] * 30, seed=1)[0]
    b = run(params, [np.zeros(3)] * 30, seed=1)[0]
    c = run(params, [np.zeros(3)] * 30, seed=2)[0]
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(a, c, strict=True))


@pytest.mark.parametrize("kwargs", [{"frame_rate": 0}, {"max_speed": 0},
                                    {"drop_probability": 1.0}, {"noise_std": [1, 2]},
                                    {"mean_dropout_frames": 0.5}])
def test_bad_parameters(kwargs):
    with pytest.raises(ValueError, match="tracker"):
        tm.TrackerParams(**kwargs).validate()


# --- The skeleton-wrist preset and correlated noise (issue 12) --------------------

def test_skeleton_wrist_preset():
    params = tm.skeleton_wrist_tracker()
    params.validate()
    assert 20 <= params.frame_rate <= 30
    assert params.latency_frames == 3
    total = np.hypot(np.asarray(params.noise_std), params.bias_scatter)  # per axis
    assert np.all((0.01 <= total) & (total <= 0.02))  # Kinect-class 1–2 cm
    dropped = params.drop_probability / (params.drop_probability + 1 / params.mean_dropout_frames)
    assert 0.01 < dropped < 0.1
    assert set(tm.TRACKER_PRESETS) == {"depth_palm", "skeleton_wrist"}
    assert tm.TRACKER_PRESETS["depth_palm"]() == tm.TrackerParams()
    assert tm.TrackerParams().noise_correlation == 0.0  # the paper world stays white


def _noise_series(params, frames, seed=3):
    out, _, _ = run(params, [np.zeros(3)] * frames, seed=seed)
    return np.array([o[0] for o in out])


def _lag_correlation(x, lag):
    x = x - x.mean(axis=0)
    return float(np.mean([np.corrcoef(x[:-lag, i], x[lag:, i])[0, 1] for i in range(3)]))


def test_correlated_noise_matches_its_time_constant():
    preset = tm.skeleton_wrist_tracker()
    params = tm.TrackerParams(**(vars(preset) | dict(
        latency=0.0, bias_scatter=0.0, drop_probability=0.0, jitter_std=[0.0, 0.0, 0.0])))
    e = _noise_series(params, 20000)
    rho1 = _lag_correlation(e, 1)
    assert rho1 == pytest.approx(params.noise_correlation, abs=0.004)
    tau = -params.period / np.log(rho1)
    assert tau == pytest.approx(preset.noise_correlation_time, rel=0.25)
    # One correlation time later the correlation has fallen to about 1/e.
    lag = int(round(preset.noise_correlation_time * params.frame_rate))
    assert _lag_correlation(e, lag) == pytest.approx(np.exp(-1), abs=0.15)
    # The stationary standard deviation is still noise_std.
    np.testing.assert_allclose(e.std(axis=0), params.noise_std, rtol=0.15)


def test_correlation_time_zero_is_white_and_jitter_adds_white_noise():
    params = quiet(latency=0.0, noise_std=[0.004, 0.004, 0.004])
    assert abs(_lag_correlation(_noise_series(params, 4000), 1)) < 0.05
    jitter = quiet(latency=0.0, jitter_std=[0.002, 0.002, 0.002])
    e = _noise_series(jitter, 4000)
    np.testing.assert_allclose(e.std(axis=0), 0.002, rtol=0.08)
    assert abs(_lag_correlation(e, 1)) < 0.05


def test_correlated_noise_increments_are_small():
    # What makes a skeleton tracker's paths straighter than the paper tracker's at a
    # larger error: frame-to-frame steps of sqrt(2 (1 - rho)) sigma, not sqrt(2) sigma.
    params = tm.TrackerParams(**(vars(tm.skeleton_wrist_tracker()) | dict(
        latency=0.0, bias_scatter=0.0, drop_probability=0.0)))
    e = _noise_series(params, 3000)
    step = np.diff(e, axis=0).std(axis=0)
    rho = params.noise_correlation
    expected = np.sqrt(2 * (1 - rho) * np.square(params.noise_std)
                       + 2 * np.square(params.jitter_std))
    np.testing.assert_allclose(step, expected, rtol=0.1)


@pytest.mark.parametrize("kwargs", [{"noise_correlation_time": -1.0},
                                    {"jitter_std": [0.0, 0.0]},
                                    {"jitter_std": [-1.0, 0.0, 0.0]}])
def test_bad_noise_parameters(kwargs):
    with pytest.raises(ValueError, match="tracker"):
        tm.TrackerParams(**kwargs).validate()
