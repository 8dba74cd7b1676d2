"""The paper's metrics (diagrams/prosthesis/metrics) against hand-computed values.

The toy dataset: K = 3 items, skip = 1 frame, three reaches. Frames are listed
0-based; "·" marks a frame the basis does not count. Counted frames of a basis
with fraction f on a reach of S frames: k >= max(floor((1 - f) S), skip).

reach 0: label 0, S = 6, duration 2.5 s
    100 %: first = max(floor(0), 1) = 1   -> frames 1..5
     75 %: first = max(floor(1.5), 1) = 1 -> frames 1..5
     50 %: first = max(floor(3), 1) = 3   -> frames 3..5
reach 1: label 1, S = 8, duration 4.0 s
    100 %: frames 1..7; 75 %: max(floor(2), 1) = 2 -> 2..7; 50 %: floor(4) = 4 -> 4..7
reach 2: label 0, S = 4, duration 1.0 s
    100 %: frames 1..3; 75 %: max(floor(1), 1) = 1 -> 1..3; 50 %: floor(2) = 2 -> 2..3
"""

import math

import numpy as np
import pytest

from intentsim.diagrams.prosthesis import metrics

K = 3
SKIP = 1

REACHES = [
    {   # reach 0
        "label": 0, "duration": 2.5,
        "predicted": [-1, 0, 1, 0, 0, 0],
        "tta_true": [2.5, 2.0, 1.5, 1.0, 0.5, 0.0],
        "tta_est": [-1.0, 2.5, 1.5, 1.0, 0.5, 0.0],   # error +0.5 at frame 1 only
    },
    {   # reach 1
        "label": 1, "duration": 4.0,
        "predicted": [-1, -1, 1, 1, 2, 1, -1, 1],
        "tta_true": [3.5, 3.0, 2.5, 2.0, 1.5, 1.0, 0.5, 0.0],
        "tta_est": [-1.0, 5.0, 2.5, 2.0, 1.5, 1.0, 1.5, 0.0],  # +2 at frame 1, +1 at frame 6
    },
    {   # reach 2
        "label": 0, "duration": 1.0,
        "predicted": [-1, 2, 2, 0],
        "tta_true": [1.0, 0.75, 0.5, 0.25],
        "tta_est": [-1.0, 0.75, 1.0, 0.25],  # +0.5 at frame 2
    },
]

# Per reach, by hand (the frame 0 of every reach, -1 everywhere, is never counted):
#
# reach 0, predictions on frames 1..5 = [0, 1, 0, 0, 0] (label 0)
#   100 % and 75 %: 4 of 5 right = 0.8; distribution item0 4/5, item1 1/5
#   50 % (frames 3..5 = [0, 0, 0]): 3 of 3 = 1.0; distribution item0 1
#   tta errors on frames 1..5 = [0.5, 0, 0, 0, 0]: RMSE = sqrt(0.25 / 5) = sqrt(0.05)
#   nRMSE 100 % = 75 % = sqrt(0.05) / 2.5 ≈ 0.0894; 50 %: frames 3..5 have no error -> 0
#
# reach 1 (label 1)
#   100 % frames 1..7 = [-1, 1, 1, 2, 1, -1, 1]: 4 of 7 right (-1 inside the window is
#          wrong); distribution item1 4/7, item2 1/7, none 2/7
#   75 %  frames 2..7 = [1, 1, 2, 1, -1, 1]: 4 of 6 = 2/3; item1 4/6, item2 1/6, none 1/6
#   50 %  frames 4..7 = [2, 1, -1, 1]: 2 of 4 = 0.5; item1 2/4, item2 1/4, none 1/4
#   tta squared errors: frames 1..7 [4, 0, 0, 0, 0, 1, 0] -> sqrt(5/7) / 4 ≈ 0.2113
#                       frames 2..7 [0, 0, 0, 0, 1, 0]    -> sqrt(1/6) / 4 ≈ 0.1021
#                       frames 4..7 [0, 0, 1, 0]          -> sqrt(1/4) / 4 = 0.125
#
# reach 2 (label 0)
#   100 % and 75 % frames 1..3 = [2, 2, 0]: 1 of 3; distribution item0 1/3, item2 2/3
#   50 % frames 2..3 = [2, 0]: 1 of 2; distribution item0 1/2, item2 1/2
#   tta squared errors: frames 1..3 [0, 0.25, 0] -> sqrt(0.25/3) / 1 = sqrt(1/12) ≈ 0.2887
#                       frames 2..3 [0.25, 0]    -> sqrt(0.25/2) / 1 = sqrt(1/8)  ≈ 0.3536

PER_REACH = {  # [(accuracy, nRMSE) of reaches 0, 1, 2] per basis
    "100": [(0.8, math.sqrt(0.05) / 2.5), (4 / 7, math.sqrt(5 / 7) / 4),
            (1 / 3, math.sqrt(1 / 12))],
    "75": [(0.8, math.sqrt(0.05) / 2.5), (2 / 3, math.sqrt(1 / 6) / 4),
           (1 / 3, math.sqrt(1 / 12))],
    "50": [(1.0, 0.0), (0.5, 0.125), (0.5, math.sqrt(1 / 8))],
}

# Dataset level: means over the three reaches, each weighing one.
ACCURACY = {
    "100": (0.8 + 4 / 7 + 1 / 3) / 3,   # ≈ 0.5683
    "75": (0.8 + 2 / 3 + 1 / 3) / 3,    # = 0.6
    "50": (1.0 + 0.5 + 0.5) / 3,        # = 2/3
}
NRMSE = {
    "100": (math.sqrt(0.05) / 2.5 + math.sqrt(5 / 7) / 4 + math.sqrt(1 / 12)) / 3,  # ≈ 0.1965
    "75": (math.sqrt(0.05) / 2.5 + math.sqrt(1 / 6) / 4 + math.sqrt(1 / 12)) / 3,  # ≈ 0.1601
    "50": (0.0 + 0.125 + math.sqrt(1 / 8)) / 3,                                   # ≈ 0.1595
}
# Confusion rows = intended item, columns = item0, item1, item2, none. Row 0 is the mean
# of reaches 0 and 2's distributions (two reaches, each weighing one); row 1 is reach 1's;
# row 2 has no reach and stays zero.
CONFUSION = {
    "100": [[(0.8 + 1 / 3) / 2, 0.2 / 2, (2 / 3) / 2, 0.0],  # [0.5667, 0.1, 0.3333, 0]
            [0.0, 4 / 7, 1 / 7, 2 / 7],
            [0.0, 0.0, 0.0, 0.0]],
    "75": [[(0.8 + 1 / 3) / 2, 0.2 / 2, (2 / 3) / 2, 0.0],
           [0.0, 4 / 6, 1 / 6, 1 / 6],
           [0.0, 0.0, 0.0, 0.0]],
    "50": [[(1.0 + 0.5) / 2, 0.0, 0.5 / 2, 0.0],  # [0.75, 0, 0.25, 0]
           [0.0, 2 / 4, 1 / 4, 1 / 4],
           [0.0, 0.0, 0.0, 0.0]],
}
# Per item: mean accuracy over the reaches of that item; None for an item with no reach.
PER_ITEM = {
    "100": [(0.8 + 1 / 3) / 2, 4 / 7, None],
    "75": [(0.8 + 1 / 3) / 2, 2 / 3, None],
    "50": [(1.0 + 0.5) / 2, 0.5, None],
}


def score(reach, skip=SKIP, with_tta=True):
    return metrics.reach_scores(np.array(reach["predicted"]), reach["label"],
                                np.array(reach["tta_est"]) if with_tta else None,
                                np.array(reach["tta_true"]), reach["duration"], skip)


@pytest.fixture
def scores():
    return [score(r) for r in REACHES]


def labels(reaches=REACHES):
    return np.array([r["label"] for r in reaches])


def test_reach_scores_by_hand(scores):
    for name, expected in PER_REACH.items():
        for r, (accuracy, nrmse) in enumerate(expected):
            assert scores[r][name]["accuracy"] == pytest.approx(accuracy), (name, r)
            assert scores[r][name]["nrmse"] == pytest.approx(nrmse), (name, r)
    # The histogram is the counted predictions themselves.
    np.testing.assert_array_equal(scores[1]["100"]["histogram"], [-1, 1, 1, 2, 1, -1, 1])
    np.testing.assert_array_equal(scores[1]["75"]["histogram"], [1, 1, 2, 1, -1, 1])
    np.testing.assert_array_equal(scores[1]["50"]["histogram"], [2, 1, -1, 1])


def test_aggregate_by_hand(scores):
    table = metrics.aggregate(scores, labels(), K)
    assert set(table) == {"accuracy", "tta_nrmse", "confusion", "per_item_accuracy",
                          "reaches_counted"}
    for name in metrics.BASES:
        assert table["accuracy"][name] == pytest.approx(ACCURACY[name]), name
        assert table["tta_nrmse"][name] == pytest.approx(NRMSE[name]), name
        np.testing.assert_allclose(table["confusion"][name], CONFUSION[name], err_msg=name)
        assert table["per_item_accuracy"][name] == pytest.approx(PER_ITEM[name]), name
        assert table["reaches_counted"][name] == 3
    assert table["accuracy"]["75"] == pytest.approx(0.6)
    assert table["accuracy"]["50"] == pytest.approx(2 / 3)
    # Rows with reaches sum to one (row-normalised); the "none" column is the last one.
    for name in metrics.BASES:
        confusion = np.array(table["confusion"][name])
        assert confusion.shape == (K, K + 1)
        np.testing.assert_allclose(confusion.sum(axis=1), [1.0, 1.0, 0.0])
    assert table["confusion"]["100"][1][K] == pytest.approx(2 / 7)


def test_a_reach_too_short_to_count_is_left_out_and_counted(scores):
    # reach 3: label 2, a single frame, not more than skip = 1: no basis counts a frame.
    short = {"label": 2, "duration": 0.5, "predicted": [2], "tta_true": [0.5],
             "tta_est": [0.5]}
    short_scores = score(short)
    for name in metrics.BASES:
        assert math.isnan(short_scores[name]["accuracy"])
        assert math.isnan(short_scores[name]["nrmse"])
        assert short_scores[name]["histogram"] is None
    table = metrics.aggregate(scores + [short_scores], labels(REACHES + [short]), K)
    for name in metrics.BASES:
        assert table["reaches_counted"][name] == 3  # of four reaches
        assert table["accuracy"][name] == pytest.approx(ACCURACY[name])  # unchanged
        assert table["tta_nrmse"][name] == pytest.approx(NRMSE[name])
        np.testing.assert_allclose(table["confusion"][name], CONFUSION[name])  # row 2 empty
        assert table["per_item_accuracy"][name][2] is None  # its only reach did not count
    only_short = metrics.aggregate([short_scores], np.array([2]), K)
    for name in metrics.BASES:
        assert only_short["reaches_counted"][name] == 0
        assert only_short["accuracy"][name] is None and only_short["tta_nrmse"][name] is None
        assert only_short["per_item_accuracy"][name] == [None, None, None]
        assert np.count_nonzero(only_short["confusion"][name]) == 0


def test_no_time_to_arrive_estimate_gives_no_nrmse():
    scores = [score(r, with_tta=False) for r in REACHES]
    assert all(math.isnan(s[name]["nrmse"]) for s in scores for name in metrics.BASES)
    table = metrics.aggregate(scores, labels(), K)
    assert table["tta_nrmse"] == {"100": None, "75": None, "50": None}
    assert table["accuracy"]["75"] == pytest.approx(0.6)  # accuracy does not need it


def test_counted_frames_edges():
    np.testing.assert_array_equal(metrics.counted_frames(10, 1.0, 0), np.arange(10))
    np.testing.assert_array_equal(metrics.counted_frames(10, 0.75, 0), np.arange(2, 10))
    np.testing.assert_array_equal(metrics.counted_frames(10, 0.5, 0), np.arange(5, 10))
    # the later of skip and the basis's first frame wins
    np.testing.assert_array_equal(metrics.counted_frames(10, 0.5, 7), np.arange(7, 10))
    np.testing.assert_array_equal(metrics.counted_frames(10, 0.5, 3), np.arange(5, 10))
    # skip as large as the reach, or larger: nothing counted
    assert metrics.counted_frames(10, 1.0, 10).size == 0
    assert metrics.counted_frames(10, 0.5, 25).size == 0
    assert metrics.counted_frames(0, 1.0, 0).size == 0
    # (1 - 0.9) * 10 is 0.9999999999999998 in floating point: still frame 1, not 0
    np.testing.assert_array_equal(metrics.counted_frames(10, 0.9, 0), np.arange(1, 10))
    # (1 - 0.3) * 10 is 7.000000000000001: frame 7 (three frames, 30 %)
    np.testing.assert_array_equal(metrics.counted_frames(10, 0.3, 0), np.arange(7, 10))
    # a fraction that leaves less than one frame's worth rounds down: 0.75 of 3 frames is all 3
    np.testing.assert_array_equal(metrics.counted_frames(3, 0.75, 0), np.arange(3))
    np.testing.assert_array_equal(metrics.counted_frames(1, 0.5, 0), np.arange(1))
    for bad in (0.0, -0.5, 1.5):
        with pytest.raises(ValueError, match="basis fraction"):
            metrics.counted_frames(10, bad, 0)


# Early prediction on the same three reaches, by hand. The frame read at fraction f of a
# reach of S frames is ceil(f S) - 1:
#   S = 6: f 0.1..1.0 -> frames 0 1 1 2 2 3 4 4 5 5
#   S = 8:               frames 0 1 2 3 3 4 5 6 7 7
#   S = 4:               frames 0 0 1 1 1 2 2 3 3 3
# right (1) or wrong (0) there, per reach:
#   reach 0 (label 0, [-1, 0, 1, 0, 0, 0]):          0 1 1 0 0 1 1 1 1 1
#   reach 1 (label 1, [-1, -1, 1, 1, 2, 1, -1, 1]):  0 0 1 1 1 0 1 0 1 1
#   reach 2 (label 0, [-1, 2, 2, 0]):                0 0 0 0 0 0 0 1 1 1
# Decision: reach 0 is right from frame 3 on -> 4/6; reach 1 from frame 7 -> 8/8; reach 2
# from frame 3 -> 4/4; median 1.0, none unsettled.
# Squared t_a errors over the duration at f = 0.2: reach 0 frame 1 (0.5/2.5)^2 = 0.04,
# reach 1 frame 1 (2/4)^2 = 0.25, reach 2 frame 0 (-2/1)^2 = 4; at f = 0.8: reach 1 frame 6
# (1/4)^2 = 0.0625, the others 0.
EARLY_ACCURACY = [0, 1 / 3, 2 / 3, 1 / 3, 1 / 3, 1 / 3, 2 / 3, 2 / 3, 1, 1]


def test_early_prediction_by_hand():
    early = [metrics.early_scores(np.array(r["predicted"]), r["label"], np.array(r["tta_est"]),
                                  np.array(r["tta_true"]), r["duration"]) for r in REACHES]
    assert [e["decision_fraction"] for e in early] == pytest.approx([4 / 6, 1.0, 1.0])
    table = metrics.aggregate_early(early)
    assert list(table["observed"]) == ["0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7", "0.8",
                                       "0.9", "1.0"]
    assert [v["accuracy"] for v in table["observed"].values()] == pytest.approx(EARLY_ACCURACY)
    assert table["observed"]["0.2"]["tta_nrmse"] == pytest.approx(math.sqrt(4.29 / 3))
    assert table["observed"]["0.8"]["tta_nrmse"] == pytest.approx(math.sqrt(0.0625 / 3))
    assert table["observed"]["1.0"]["tta_nrmse"] == 0.0
    assert table["decision_time"] == {"median_fraction": 1.0, "never_settled": 0.0}


def test_a_reach_wrong_at_its_end_never_settles():
    assert math.isnan(metrics.decision_fraction(np.array([0, 0, 1]), 0))
    assert metrics.decision_fraction(np.array([0, 0, 0]), 0) == pytest.approx(1 / 3)
    early = [metrics.early_scores(np.array(p), 0, None, np.zeros(3), 1.0)
             for p in ([0, 0, 1], [1, 0, 0], [-1, -1, -1], [0, 0, 0])]
    table = metrics.aggregate_early(early)
    assert table["decision_time"] == {"median_fraction": pytest.approx(0.5),
                                      "never_settled": 0.5}
    assert table["observed"]["1.0"] == {"accuracy": 0.5, "tta_nrmse": None}


def test_observed_frame_edges():
    assert [metrics.observed_frame(10, float(k)) for k in metrics.OBSERVED] == list(range(10))
    assert metrics.observed_frame(1, 0.1) == 0
    with pytest.raises(ValueError):
        metrics.observed_frame(0, 0.5)
