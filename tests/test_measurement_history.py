"""Measurement history and curve fits (Sharif et al., eqs. 12-16 and 19): fits, crossings."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from reach_histories import DT, T, history_of, straight

from intentsim.systems.prosthesis import measurement_history as mh
from intentsim.systems.prosthesis.measurement_history import (
    INWARDS,
    PARALLEL,
    CurveFeatures,
    curve_features,
    instant_features,
    region_index,
)


def test_straight_reach_fits_are_exact_and_both_crossings_agree():
    h = history_of(straight)
    f = h.curve_features(T, 1)
    assert f.fitted[0]
    np.testing.assert_allclose(f.velocities[0], [-0.05, -0.02, -0.2], rtol=1e-9)
    np.testing.assert_allclose(f.linear_crossing[0], [0.0, 0.11], atol=1e-9)
    np.testing.assert_allclose(f.quadratic_crossing[0], [0.0, 0.11], atol=1e-9)
    assert f.linear_ok[0] and f.quadratic_ok[0]
    assert f.regimes(0.03)[0] == INWARDS


def test_decelerating_reach_keeps_the_entry_not_the_exit():
    # z = 0.3 - 0.3 t + 0.05 t^2 meets Γ at t = 1.268 (entering) and 4.732 (leaving)
    h = history_of(lambda t: (0.2 * t, 0.1, 0.3 - 0.3 * t + 0.05 * t * t))
    f = h.curve_features(T, 1)
    t_in = (0.3 - math.sqrt(0.03)) / 0.1
    np.testing.assert_allclose(f.quadratic_crossing[0], [0.2 * t_in, 0.1], atol=1e-9)
    np.testing.assert_allclose(f.velocities[0, 2], -0.3 + 0.1 * 19 * DT, atol=1e-9)


def test_accelerating_reach_takes_the_root_in_the_direction_of_motion():
    # z = 0.3 - 0.1 t - 0.1 t^2: roots t = 1.303 (ahead) and -2.303 (behind)
    h = history_of(lambda t: (0.1 * t, 0.1, 0.3 - 0.1 * t - 0.1 * t * t))
    f = h.curve_features(T, 1)
    t_ahead = (-0.1 + math.sqrt(0.13)) / 0.2
    np.testing.assert_allclose(f.quadratic_crossing[0], [0.1 * t_ahead, 0.1], atol=1e-9)


def test_oldest_instants_without_a_full_window_are_unfitted():
    f = history_of(straight, n=T + 2).curve_features(T, 6)
    np.testing.assert_array_equal(f.fitted, [True, True, True, False, False, False])


@pytest.mark.parametrize("times", [np.zeros(T), np.repeat(DT * np.arange(T // 2), 2)])
def test_duplicate_times_give_finite_features_never_an_exception(times):
    points = np.array([straight(t) for t in times])
    row = instant_features(times, points, T)
    assert np.all(np.isfinite(row))
    if np.ptp(times) == 0:
        np.testing.assert_array_equal(row[5:8], 0.0)  # no time span: stationary


def test_stationary_hand_is_parallel():
    h = history_of(lambda t: (0.05, 0.1, 0.3), n=T + 5)
    f = h.curve_features(T, 6)
    np.testing.assert_allclose(f.velocities, 0.0, atol=1e-12)
    assert np.all(f.regimes(0.03) == PARALLEL)


@settings(max_examples=100, deadline=None)
@given(hnp.arrays(float, (T, 3), elements=st.floats(-1.0, 1.0)),
       hnp.arrays(float, T, elements=st.floats(0.0, 0.05)))
def test_any_finite_window_gives_finite_features(points, gaps):
    row = instant_features(np.cumsum(gaps), points, T)
    assert np.all(np.isfinite(row))


def test_curve_features_match_instant_features_row_by_row():
    h = history_of(lambda t: (0.1 * np.sin(t), 0.1, 0.4 - 0.1 * t - 0.05 * t * t), n=T + 5)
    f = curve_features(h.times, h.points, T, 6)
    for i in range(6):
        end = h.size - i
        np.testing.assert_array_equal(
            f.array[i], instant_features(h.times[:end], h.points[:end], T))
    assert isinstance(CurveFeatures.from_rows(f.array), CurveFeatures)
    assert f.rows[0] == f.array[0].tolist()


def test_region_index(scene):
    centre = scene.to_plane(scene.item_positions[2])
    assert region_index(scene, centre) == 2
    assert region_index(scene, centre + [0.0, 0.0, scene.region_radius * 0.99]) == 2
    assert region_index(scene, centre + [0.0, 0.0, scene.region_radius * 1.01]) == -1
    assert region_index(scene, [np.nan, 0.0, 0.0]) == -1
    assert region_index(scene, None) == -1


def test_column_names_index_the_rows_as_the_properties_do():
    # the cues' scalar code reads rows through the COL_* names: one layout
    h = history_of(straight, n=T + 1)
    f = h.curve_features(T, 2)
    row = f.rows[0]
    assert len(row) == mh.FEATURE_COLUMNS
    assert row[mh.COL_TIME] == f.times[0]
    assert row[mh.COL_POSITION] == f.positions[0].tolist()
    assert row[mh.COL_PROJECTION] == f.positions[0, :2].tolist()
    assert row[mh.COL_DEPTH] == f.positions[0, 2]
    assert row[mh.COL_VELOCITY] == f.velocities[0].tolist()
    assert row[mh.COL_NORMAL_VELOCITY] == f.velocities[0, 2]
    assert row[mh.COL_LINEAR_CROSSING] == f.linear_crossing[0].tolist()
    assert row[mh.COL_QUADRATIC_CROSSING] == f.quadratic_crossing[0].tolist()
    assert [row[mh.COL_FITTED], row[mh.COL_LINEAR_OK], row[mh.COL_QUADRATIC_OK],
            row[mh.COL_FILLED]] == [1.0, 1.0, 1.0, 1.0]
    # the named columns cover the row once each
    covered = []
    for name in ("COL_TIME", "COL_POSITION", "COL_FITTED", "COL_VELOCITY", "COL_LINEAR_CROSSING",
                 "COL_LINEAR_OK", "COL_QUADRATIC_CROSSING", "COL_QUADRATIC_OK", "COL_FILLED"):
        col = getattr(mh, name)
        covered += list(range(col.start, col.stop)) if isinstance(col, slice) else [col]
    assert sorted(covered) == list(range(mh.FEATURE_COLUMNS))
