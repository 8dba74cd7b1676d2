"""Tests of the prosthesis item bank: construction, features, scoring, files, the shipped model."""

import dataclasses
import json

import numpy as np
import pytest
from hmmlearn import hmm

from intentsim.models import model_path, read_text
from intentsim.systems.prosthesis import item_hmm_bank as ib
from intentsim.systems.prosthesis.hmm_features import FEATURE_DIMENSIONS, batch_features
from intentsim.systems.prosthesis.scene import make_scene, scene_from_yaml
from intentsim.systems.shared import hmm_bank as hb

ITEMS = np.array([[-0.2, 0.06, -0.08], [0.0, 0.06, -0.08], [0.2, 0.06, -0.08]])
NAMES = ("left", "middle", "right")


def gaussian_models(rng, n_states=3, n_features=6, layout="diag", count=3):
    models = []
    for _ in range(count):
        m = hmm.GaussianHMM(n_states, covariance_type=layout)
        m.n_features = n_features
        m.startprob_ = rng.dirichlet(np.ones(n_states))
        m.transmat_ = rng.dirichlet(np.ones(n_states), size=n_states)
        m.means_ = rng.normal(size=(n_states, n_features))
        if layout == "diag":
            m.covars_ = rng.uniform(0.3, 1.5, size=(n_states, n_features))
        else:
            root = rng.normal(size=(n_states, n_features, n_features))
            m.covars_ = root @ root.transpose(0, 2, 1) + 0.3 * np.eye(n_features)
        models.append(m)
    return models


def gaussian_bank(seed=0, feature_set=3, layout="diag"):
    rng = np.random.default_rng(seed)
    d = 6 if feature_set in (3, 4) else 3
    return ib.ItemHmmBank.from_hmmlearn(
        gaussian_models(rng, n_features=d, layout=layout),
        NAMES,
        feature_set=feature_set,
        scaler_mean=rng.normal(size=(3, d)) * 0.01,
        scaler_scale=rng.uniform(0.02, 0.2, size=(3, d)),
        item_positions=ITEMS,
        training={"note": "test"},
    )


def scene(n_items=3):
    return make_scene(NAMES[:n_items] if n_items <= 3 else [f"i{k}" for k in range(n_items)],
                      [[-0.2 + 0.2 * k, 0.06, -0.08] for k in range(n_items)])


def online_log_likelihoods(bank, items, z):
    """The online state's log-likelihoods after each valid sample of ``z``, (K, T'), and the
    last state."""
    state = ib.initial_online_state(bank, len(items))
    rows = []
    for sample in z:
        new = ib.prosthesis_step(bank, items, state, sample)
        if new is not state:
            rows.append(new.log_likelihoods)
        state = new
    return np.array(rows).T, state


# ------------------------------------------------------------------ scoring


@pytest.mark.parametrize("layout", ["diag", "full"])
def test_prefix_log_likelihoods_are_hmmlearn_scores_plus_jacobian(layout):
    bank = gaussian_bank(layout=layout)
    rng = np.random.default_rng(3)
    z = ITEMS[1] + np.cumsum(rng.normal(scale=0.01, size=(40, 3)), axis=0)
    prefixes = ib.prefix_log_likelihoods(bank, z)
    feats = batch_features(z, ITEMS, 3)
    for k in range(3):
        x = bank.scale(k, feats[k])
        for t in (1, 5, 40):
            ref = bank.to_hmmlearn(k).score(x[:t]) + t * bank.log_jacobian[k]
            assert prefixes[k, t - 1] == pytest.approx(ref, rel=1e-9)
    np.testing.assert_allclose(bank.log_jacobian, -np.log(bank.scaler_scale).sum(axis=1))


@pytest.mark.parametrize("layout", ["diag", "full"])  # stacked fast path, per-class path
def test_streaming_steps_equal_prefix_log_likelihoods_and_skip_nan(layout):
    bank = gaussian_bank(feature_set=2, layout=layout)
    assert (ib._stacked(bank) is None) == (layout == "full")
    rng = np.random.default_rng(4)
    z = ITEMS[0] + np.cumsum(rng.normal(scale=0.01, size=(25, 3)), axis=0)
    z[[3, 11]] = np.nan
    prefixes = ib.prefix_log_likelihoods(bank, z)
    assert prefixes.shape == (3, 23)
    got, state = online_log_likelihoods(bank, ITEMS, z)
    assert state.count == 23
    np.testing.assert_allclose(got, prefixes, rtol=1e-12)
    assert ib.prefix_log_likelihoods(bank, np.full((4, 3), np.nan)).shape == (3, 0)


def test_gaussian_bank_classifies_sequences_drawn_from_its_models():
    bank = gaussian_bank(seed=7, feature_set=1)
    correct = 0
    for k in range(3):
        for rep in range(5):
            x, _ = bank.to_hmmlearn(k).sample(60, random_state=100 * k + rep)
            z = x * bank.scaler_scale[k] + bank.scaler_mean[k] + ITEMS[k]
            correct += int(np.argmax(ib.prefix_log_likelihoods(bank, z)[:, -1]) == k)
    assert correct >= 14


# ------------------------------------------------------------------ construction


def test_item_bank_validation():
    good = gaussian_bank()
    fields = {"scaler_mean": good.scaler_mean, "scaler_scale": good.scaler_scale,
              "item_positions": ITEMS}
    with pytest.raises(ValueError, match="needs scaler_mean"):
        ib.ItemHmmBank.from_models(NAMES, good.models, feature_set=3, scaler_mean=None,
                                   scaler_scale=good.scaler_scale, item_positions=ITEMS)
    with pytest.raises(ValueError, match="feature set 1 has 3 features"):
        ib.ItemHmmBank.from_models(NAMES, good.models, feature_set=1, **fields)
    with pytest.raises(ValueError, match="feature_set must be one of"):
        ib.ItemHmmBank.from_models(NAMES, good.models, feature_set=7, **fields)
    with pytest.raises(ValueError, match="moving_average_window"):
        ib.ItemHmmBank.from_models(NAMES, good.models, feature_set=3,
                                   moving_average_window=0, **fields)
    with pytest.raises(ValueError, match="3 classes but 2 models"):
        ib.ItemHmmBank.from_models(NAMES, good.models[:2], feature_set=3, **fields)
    with pytest.raises(ValueError, match="scaler_scale must be positive"):
        ib.ItemHmmBank.from_models(NAMES, good.models, feature_set=3,
                                   scaler_mean=good.scaler_mean,
                                   scaler_scale=-good.scaler_scale, item_positions=ITEMS)
    with pytest.raises(ValueError, match=r"item_positions must be finite with shape \(3, 3\)"):
        ib.ItemHmmBank.from_models(NAMES, good.models, feature_set=3,
                                   scaler_mean=good.scaler_mean,
                                   scaler_scale=good.scaler_scale, item_positions=ITEMS[:2])
    m = hmm.CategoricalHMM(1, n_features=2)
    m.startprob_, m.transmat_, m.emissionprob_ = [1.0], [[1.0]], [[0.5, 0.5]]
    with pytest.raises(ValueError, match="needs Gaussian HMMs, got categorical"):
        ib.ItemHmmBank(hb.HmmBank.from_hmmlearn([m, m, m], NAMES))
    with pytest.raises(TypeError, match="HmmBank"):
        ib.ItemHmmBank("bank.npz")


def test_items_for_a_scene():
    bank = gaussian_bank()
    np.testing.assert_array_equal(bank.items_for(), ITEMS)
    np.testing.assert_allclose(bank.items_for(scene(3)), scene(3).item_positions)
    with pytest.raises(ValueError, match="3 classes .* 4 items"):
        bank.items_for(scene(4))


def test_with_training_keeps_the_models():
    bank = gaussian_bank()
    other = bank.with_training({"n_restarts": 4})
    assert other.n_restarts == 4 and bank.n_restarts is None
    assert other.models is bank.models and other.feature_set == bank.feature_set
    np.testing.assert_array_equal(other.scaler_scale, bank.scaler_scale)


# ------------------------------------------------------------------ files


@pytest.mark.parametrize("make", [gaussian_bank,
                                  lambda: gaussian_bank(feature_set=2, layout="full")])
def test_save_load_round_trip(tmp_path, make):
    bank = make()
    path = bank.save(tmp_path / "bank.npz")
    loaded = ib.load_item_bank(path)
    assert loaded.classes == bank.classes and loaded.training == bank.training
    assert loaded.feature_set == bank.feature_set
    assert loaded.moving_average_window == bank.moving_average_window
    for name in ("scaler_mean", "scaler_scale", "item_positions"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(bank, name))
    for a, b in zip(loaded.models, bank.models, strict=True):
        np.testing.assert_array_equal(a.emissions.means, b.emissions.means)
        np.testing.assert_array_equal(a.emissions.covars, b.emissions.covars)
    z = ITEMS[2] + np.cumsum(np.random.default_rng(1).normal(scale=0.01, size=(9, 3)), axis=0)
    np.testing.assert_array_equal(ib.prefix_log_likelihoods(loaded, z),
                                  ib.prefix_log_likelihoods(bank, z))
    with np.load(path, allow_pickle=False) as npz:
        meta = json.loads(str(npz["metadata"]))
    assert meta["kind"] == "gaussian" and meta["feature_set"] == bank.feature_set


def test_rejects_wrong_item_count_and_invalid_item_data(tmp_path):
    saved = gaussian_bank().save(tmp_path / "good.npz")
    ib.load_item_bank(saved, scene=scene(3))
    with pytest.raises(ValueError, match=r"good.npz.*3 classes.*4 items"):
        ib.load_item_bank(saved, scene=scene(4))
    with np.load(saved, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "scaler_scale"}
    with open(tmp_path / "noscale.npz", "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(ValueError, match=r"noscale.npz: invalid HMM bank file: .*scaler_scale"):
        ib.load_item_bank(tmp_path / "noscale.npz")
    teleop = model_path("teleop_hmm.npz")
    with pytest.raises(ValueError, match="categorical HMM bank, expected a gaussian"):
        ib.load_item_bank(teleop)


def test_the_shipped_prosthesis_model_fits_the_default_scene():
    default = scene_from_yaml(read_text("prosthesis_scene.yaml"))
    bank = ib.load_item_bank(model_path("prosthesis_hmm.npz"), scene=default)
    assert bank.classes == default.item_names
    np.testing.assert_allclose(bank.item_positions, default.item_positions)
    assert bank.n_restarts == 15 and set(bank.training["cv_test_error"]) == {"100", "75", "50"}
    # The file predates the split: its unused categorical key is kept, and ignored.
    assert bank.bank.metadata["emission_pseudocount"] == 1e-3
    # A reach that ends on item 3 is classified as item 3 at the end.
    start, goal = np.array([0.0, 0.03, 0.4]), default.item_positions[2]
    s = np.linspace(0, 1, 90)[:, None]
    z = start + (10 * s**3 - 15 * s**4 + 6 * s**5) * (goal - start)
    assert np.argmax(ib.prefix_log_likelihoods(bank, z)[:, -1]) == 2


# ------------------------------------------------------------------ candidate bank (O(5))


def candidate_bank(seed=0, n_states=2, **fields):
    rng = np.random.default_rng(seed)
    d = FEATURE_DIMENSIONS[5]
    models = gaussian_models(rng, n_states, d, count=len(ib.CANDIDATE_CLASSES))
    return ib.CandidateHmmBank.from_hmmlearn(
        models, scaler_mean=rng.normal(size=(2, d)) * 0.01,
        scaler_scale=rng.uniform(0.02, 0.2, size=(2, d)), training={"note": "test"}, **fields)


def hmmlearn_ratio(bank, feats, t):
    """log p(O_1..O_t | target) - log p(O_1..O_t | other) by hmmlearn, unscaled units."""
    if t == 0:
        return 0.0
    return sum(sign * (bank.to_hmmlearn(c).score(bank.scale(c, feats[:t]))
                       + t * bank.log_jacobian[c]) for c, sign in ((0, 1), (1, -1)))


@pytest.mark.parametrize("n_items", [2, 3, 6])
def test_candidate_scores_are_the_two_models_ratio_online_and_in_batch(n_items):
    bank = candidate_bank(forgetting=1.0)
    rng = np.random.default_rng(n_items)
    items = rng.normal(0, 0.3, (n_items, 3))
    z = np.cumsum(rng.normal(0, 0.01, (15, 3)), axis=0)
    z[4] = np.nan
    prefix = ib.prefix_log_likelihoods(bank, z, items)
    assert prefix.shape == (n_items, 14)
    feats = batch_features(z, items, 5)
    for k in range(n_items):  # s_k = log p(O^k | target) - log p(O^k | other), unscaled units
        assert prefix[k, -1] == pytest.approx(hmmlearn_ratio(bank, feats[k], 14), rel=1e-9)
    online, _ = online_log_likelihoods(bank, items, z)
    np.testing.assert_allclose(online, prefix, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("n_items", [2, 5])
def test_candidate_scores_forget_old_frames_online_and_in_batch(n_items):
    """s_k(t) = gamma s_k(t-1) + the ratio's increment of frame t (each increment the
    difference of hmmlearn's prefix scores); a dropped frame neither adds nor fades."""
    bank = candidate_bank(seed=3)
    assert bank.forgetting == ib.DEFAULT_FORGETTING < 1.0
    rng = np.random.default_rng(10 + n_items)
    items = rng.normal(0, 0.3, (n_items, 3))
    z = np.cumsum(rng.normal(0, 0.01, (12, 3)), axis=0)
    z[6] = np.nan
    prefix = ib.prefix_log_likelihoods(bank, z, items)
    feats = batch_features(z, items, 5)
    for k in range(n_items):
        s = 0.0
        for t in range(1, 12):
            s = bank.forgetting * s + (hmmlearn_ratio(bank, feats[k], t)
                                       - hmmlearn_ratio(bank, feats[k], t - 1))
            assert prefix[k, t - 1] == pytest.approx(s, rel=1e-9, abs=1e-9)
    online, _ = online_log_likelihoods(bank, items, z)
    np.testing.assert_allclose(online, prefix, rtol=1e-9, atol=1e-9)


def test_candidate_bank_files_and_validation(tmp_path):
    bank = candidate_bank()
    path = bank.save(tmp_path / "candidate.npz")
    loaded = ib.load_item_bank(path, scene=scene(3))  # any scene: it holds no items
    assert isinstance(loaded, ib.CandidateHmmBank) and loaded.classes == ib.CANDIDATE_CLASSES
    six = make_scene([f"i{k}" for k in range(6)], [[0.15 * k, 0.06, -0.08] for k in range(6)])
    np.testing.assert_array_equal(loaded.items_for(six), six.item_positions)
    with pytest.raises(ValueError, match="holds no item positions"):
        loaded.items_for(None)
    with pytest.raises(ValueError, match="needs the number of items"):
        ib.initial_online_state(loaded)
    with pytest.raises(ValueError, match="CandidateHmmBank"):
        ib.ItemHmmBank(loaded.bank)
    with pytest.raises(ValueError, match="feature set 5"):
        ib.CandidateHmmBank(gaussian_bank(feature_set=1).bank)
    assert loaded.forgetting == bank.forgetting == ib.DEFAULT_FORGETTING
    for gamma in (0.0, 1.5, True, "0.5"):
        with pytest.raises(ValueError, match="forgetting"):
            candidate_bank(forgetting=gamma)
    # A file without the key (made before it) scores the whole prefix ratio, gamma = 1.
    metadata = {k: v for k, v in bank.bank.metadata.items() if k != "forgetting"}
    older = ib.CandidateHmmBank(dataclasses.replace(bank.bank, metadata=metadata))
    assert older.forgetting == 1.0
