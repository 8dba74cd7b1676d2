"""The reach recording format (systems/prosthesis/reach_dataset): loader, validation, subset."""

import numpy as np
import pytest

from intentsim.diagrams.prosthesis import dataset as pd
from intentsim.systems.prosthesis import reach_dataset as rd


@pytest.fixture(scope="module")
def small():
    return pd.generate_prosthesis_dataset(num_subjects=2, reaches_per_subject=4, seed=0)


def test_round_trip(tmp_path, small):
    path = tmp_path / "d.npz"
    small.save(path)
    again = rd.load_reach_dataset(path)
    for key, value in small.arrays().items():
        np.testing.assert_array_equal(again.arrays()[key], value)
    with np.load(path, allow_pickle=False) as data:
        assert set(data.files) >= set(rd.REQUIRED)


@pytest.mark.parametrize("change, message", [
    ({"offsets": None}, "missing arrays"),
    ({"label": "big"}, "outside"),
    ({"offsets": "decreasing"}, "increase strictly"),
    ({"z": "short"}, "shape"),
    ({"t": "nan"}, "non-finite"),
    ({"t_arrive": "zero"}, "t_arrive"),
    ({"scene": "bad"}, "bad scene"),
    ({"z": "partial"}, "partly NaN"),
])
def test_validation_errors(small, change, message):
    arrays = dict(small.arrays())
    (key, how), = change.items()
    if how is None:
        del arrays[key]
    elif how == "big":
        arrays[key] = arrays[key].copy()
        arrays[key][0] = 9
    elif how == "decreasing":
        arrays[key] = arrays[key].copy()
        arrays[key][2] = arrays[key][1]
    elif how == "short":
        arrays[key] = arrays[key][:-1]
    elif how == "nan":
        arrays[key] = arrays[key].copy()
        arrays[key][3] = np.nan
    elif how == "zero":
        arrays[key] = np.zeros_like(arrays[key])
    elif how == "bad":
        arrays[key] = np.array("items: [")
    elif how == "partial":
        arrays[key] = arrays[key].copy()
        arrays[key][4, 0] = np.nan
    with pytest.raises(rd.DatasetError, match=message):
        rd.validate(arrays, "test.npz")


def test_loader_rejects_garbage_and_pickles(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip")
    with pytest.raises(rd.DatasetError, match="not an .npz dataset file"):
        rd.load_reach_dataset(garbage)
    with pytest.raises(rd.DatasetError, match="no such"):
        rd.load_reach_dataset(tmp_path / "missing.npz")
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, t=np.array([object()], dtype=object))
    with pytest.raises(rd.DatasetError):
        rd.load_reach_dataset(pickled)


# --- subset -----------------------------------------------------------------------------


def test_subset_takes_the_reaches_in_the_given_order(small):
    sub = small.subset([5, 0, 3])
    assert sub.num_reaches == 3
    lengths = [small.rows(r).stop - small.rows(r).start for r in (5, 0, 3)]
    np.testing.assert_array_equal(sub.offsets, np.cumsum([0] + lengths))
    assert sub.offsets.dtype == np.int64
    for new, old in enumerate((5, 0, 3)):
        t_new, z_new = sub.reach(new)
        t_old, z_old = small.reach(old)
        np.testing.assert_array_equal(t_new, t_old)
        np.testing.assert_array_equal(z_new, z_old)  # NaN rows (dropped frames) included
        np.testing.assert_array_equal(sub.true_position[sub.rows(new)],
                                      small.true_position[small.rows(old)])
        assert sub.label[new] == small.label[old]
        assert sub.subject[new] == small.subject[old]
        assert sub.t_arrive[new] == small.t_arrive[old]
    assert sub.scene is small.scene and sub.scene_yaml == small.scene_yaml
    rd.validate(sub.arrays(), "subset")  # a valid dataset in its own right


def test_subset_of_every_reach_is_the_dataset(small):
    sub = small.subset(range(small.num_reaches))
    for key, value in small.arrays().items():
        np.testing.assert_array_equal(sub.arrays()[key], value)


def test_subset_copies_and_allows_repeats(small):
    sub = small.subset(np.array([1, 1]))
    assert sub.num_reaches == 2
    np.testing.assert_array_equal(sub.reach(0)[0], sub.reach(1)[0])
    sub.t[:] = -1.0
    assert small.t.min() >= 0.0  # the original is untouched


def test_subset_without_true_position_and_saved(small, tmp_path):
    plain = rd.validate({k: v for k, v in small.arrays().items() if k != "true_position"})
    sub = plain.subset([7, 2])
    assert sub.true_position is None
    sub.save(tmp_path / "s.npz")
    again = rd.load_reach_dataset(tmp_path / "s.npz")
    np.testing.assert_array_equal(again.label, small.label[[7, 2]])
    np.testing.assert_array_equal(again.z, sub.z)


@pytest.mark.parametrize("reaches, error, message", [
    ([], ValueError, "non-empty"),
    ([[0, 1]], ValueError, "1-D"),
    ([0.0, 1.0], ValueError, "integer"),
    (np.ones(8, dtype=bool), ValueError, "flatnonzero"),
    ([0, 8], IndexError, "reach 8 out of range: the dataset has 8"),
    ([-1], IndexError, "reach -1 out of range"),
])
def test_subset_rejects_bad_indices(small, reaches, error, message):
    with pytest.raises(error, match=message):
        small.subset(reaches)
