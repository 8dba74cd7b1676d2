"""Tests of the kind-free HMM bank and its file format: construction, files, every rejection."""

import json
import pickle
import zipfile

import numpy as np
import pytest
from test_item_hmm_bank import NAMES, gaussian_bank
from test_phase_hmm_bank import categorical_bank

from intentsim.systems.shared import hmm_bank as hb
from intentsim.systems.shared.output_files import default_file_mode


def test_bank_validation():
    good = gaussian_bank().bank
    phase = categorical_bank().bank
    with pytest.raises(ValueError, match="at least 2 classes"):
        hb.HmmBank(("a",), good.models[:1])
    with pytest.raises(ValueError, match="3 classes but 2 models"):
        hb.HmmBank(NAMES, good.models[:2])
    with pytest.raises(ValueError, match="unique"):
        hb.HmmBank(("a", "a", "b"), good.models)
    with pytest.raises(ValueError, match="all Gaussian or all categorical"):
        hb.HmmBank(("a", "b"), (good.models[0], phase.models[0]))
    with pytest.raises(ValueError, match="not an HmmParameters"):
        hb.HmmBank(("a", "b"), ("x", "y"))
    with pytest.raises(ValueError, match="file format's own"):
        hb.HmmBank(("a", "b"), phase.models, metadata={"kind": "gaussian"})
    with pytest.raises(ValueError, match="JSON-serialisable"):
        hb.HmmBank(("a", "b"), phase.models, metadata={"x": object()})
    with pytest.raises(ValueError, match="taken by the file format"):
        hb.HmmBank(("a", "b"), phase.models, arrays={"k0_means": np.zeros(2)})
    with pytest.raises(ValueError, match="must be numeric"):
        hb.HmmBank(("a", "b"), phase.models, arrays={"x": np.array(["a"])})
    assert good.kind == "gaussian" and phase.kind == "categorical"
    assert good.covariance_layout == "diag" and phase.covariance_layout is None


# ------------------------------------------------------------------ files


@pytest.mark.parametrize("make", [lambda: gaussian_bank().bank, lambda: categorical_bank().bank,
                                  lambda: gaussian_bank(feature_set=2, layout="full").bank])
def test_save_load_round_trip(tmp_path, make):
    bank = make()
    path = hb.save_bank(bank, tmp_path / "bank.npz")
    assert path == tmp_path / "bank.npz" and path.is_file()
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    assert path.stat().st_mode & 0o777 == default_file_mode()  # not mkstemp's 0600
    loaded = hb.load_bank(path, kind=bank.kind)
    assert loaded.kind == bank.kind and loaded.classes == bank.classes
    assert loaded.training == bank.training and loaded.metadata == bank.metadata
    assert sorted(loaded.arrays) == sorted(bank.arrays)
    for name, value in bank.arrays.items():
        np.testing.assert_array_equal(loaded.arrays[name], value)
    for a, b in zip(loaded.models, bank.models, strict=True):
        np.testing.assert_array_equal(a.startprob, b.startprob)
        np.testing.assert_array_equal(a.transmat, b.transmat)
        if bank.kind == "gaussian":
            np.testing.assert_array_equal(a.emissions.means, b.emissions.means)
            np.testing.assert_array_equal(a.emissions.covars, b.emissions.covars)
        else:
            np.testing.assert_array_equal(a.emissions.emissionprob, b.emissions.emissionprob)
    # The file is plain numeric arrays + JSON text.
    with np.load(path, allow_pickle=False) as npz:
        assert all(npz[name].dtype != object for name in npz.files)
        meta = json.loads(str(npz["metadata"]))
    assert set(hb.RESERVED_KEYS) <= set(meta)


def rewrite(path, out, drop=(), metadata=None, extra=None):
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files if k not in drop}
    if metadata is not None:
        meta = json.loads(str(arrays["metadata"]))
        meta.update(metadata)
        arrays["metadata"] = np.array(json.dumps(meta))
    arrays.update(extra or {})
    with open(out, "wb") as f:
        np.savez(f, **arrays)
    return out


@pytest.fixture
def saved(tmp_path):
    return gaussian_bank().save(tmp_path / "good.npz")


def test_rejects_corrupt_file(tmp_path):
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(ValueError, match="corrupt.npz"):
        hb.load_bank(bad)


def test_rejects_truncated_file(saved, tmp_path):
    data = saved.read_bytes()
    for cut in (len(data) // 2, len(data) - 30, 40):
        bad = tmp_path / f"truncated{cut}.npz"
        bad.write_bytes(data[:cut])
        with pytest.raises(ValueError, match=f"truncated{cut}.npz"):
            hb.load_bank(bad)


def test_rejects_a_missing_array(saved, tmp_path):
    bad = rewrite(saved, tmp_path / "missing.npz", drop=("k1_transmat",))
    with pytest.raises(ValueError, match=r"missing.npz.*k1_transmat"):
        hb.load_bank(bad)


def test_rejects_wrong_version(saved, tmp_path):
    bad = rewrite(saved, tmp_path / "v2.npz", metadata={"format_version": 2})
    with pytest.raises(ValueError, match=r"v2.npz.*version 2"):
        hb.load_bank(bad)


def test_rejects_wrong_kind(saved, tmp_path):
    with pytest.raises(ValueError, match=r"good.npz.*gaussian HMM bank, expected a categorical"):
        hb.load_bank(saved, kind="categorical")
    teleop = categorical_bank().save(tmp_path / "teleop.npz")
    with pytest.raises(ValueError, match=r"teleop.npz.*categorical HMM bank, expected a gaussian"):
        hb.load_bank(teleop, kind="gaussian")
    with pytest.raises(ValueError, match="kind must be one of"):
        hb.load_bank(saved, kind="discrete")
    bad = rewrite(saved, tmp_path / "poisson.npz", metadata={"kind": "poisson"})
    with pytest.raises(ValueError, match=r"poisson.npz.*unknown HMM bank kind"):
        hb.load_bank(bad)


def test_convert_errors_name_the_file(saved):
    def reject(bank):
        raise ValueError("not my kind of bank")

    with pytest.raises(ValueError, match=r"good.npz: invalid HMM bank file: not my kind"):
        hb.load_bank(saved, convert=reject)
    assert hb.load_bank(saved, convert=lambda bank: bank.classes) == NAMES


def test_rejects_pickle_requiring_files(saved, tmp_path):
    obj = rewrite(saved, tmp_path / "object.npz", extra={"scaler_mean": np.array([{"a": 1}])})
    with pytest.raises(ValueError, match=r"object.npz.*pickled"):
        hb.load_bank(obj)
    raw = tmp_path / "pickle.npz"
    raw.write_bytes(pickle.dumps({"metadata": "x"}))
    with pytest.raises(ValueError, match="pickle.npz"):
        hb.load_bank(raw)


def test_rejects_other_files(saved, tmp_path):
    npy = tmp_path / "array.npz"
    with open(npy, "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(ValueError, match=r"array.npz.*not an .npz"):
        hb.load_bank(npy)
    other = tmp_path / "other.npz"
    with open(other, "wb") as f:
        np.savez(f, x=np.zeros(3))
    with pytest.raises(ValueError, match=r"other.npz.*no metadata"):
        hb.load_bank(other)
    notjson = rewrite(saved, tmp_path / "notjson.npz", extra={"metadata": np.array("{oops")})
    with pytest.raises(ValueError, match=r"notjson.npz.*JSON"):
        hb.load_bank(notjson)
    inconsistent = rewrite(saved, tmp_path / "inconsistent.npz", metadata={"n_states": [1, 1, 1]})
    with pytest.raises(ValueError, match=r"inconsistent.npz.*disagree"):
        hb.load_bank(inconsistent)
    bad_matrix = rewrite(saved, tmp_path / "badmatrix.npz",
                         extra={"k0_transmat": np.full((3, 3), 0.5)})
    with pytest.raises(ValueError, match=r"badmatrix.npz.*transmat must sum"):
        hb.load_bank(bad_matrix)
    text = rewrite(saved, tmp_path / "text.npz", extra={"notes": np.array(["a", "b"])})
    with pytest.raises(ValueError, match=r"text.npz.*'notes' must be numeric"):
        hb.load_bank(text)
    with pytest.raises(ValueError, match=r"nothing.npz: no such HMM bank file"):
        hb.load_bank(tmp_path / "nothing.npz")
    assert zipfile.is_zipfile(saved)
