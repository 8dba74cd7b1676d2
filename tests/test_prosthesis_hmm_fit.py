"""Tests of fitting the prosthesis item bank (train_bank, fit_class_hmm, the scalers)."""

import numpy as np
import pytest

from intentsim.diagrams.prosthesis import hmm_fit as fit
from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset
from intentsim.diagrams.prosthesis.hmm_cv import ReachData
from intentsim.diagrams.prosthesis.hmm_scoring import classification_error
from intentsim.models import read_text
from intentsim.systems.prosthesis.hmm_features import batch_features
from intentsim.systems.prosthesis.item_hmm_bank import CandidateHmmBank, prefix_log_likelihoods
from intentsim.systems.prosthesis.scene import scene_from_yaml

FAST = fit.TrainingOptions(n_iter=8)


def synthetic_reaches(scene, per_item=5, length=36, seed=0, dropout=0.03):
    """Noisy minimum-jerk reaches from a rest position to each item (NaN = dropped frame)."""
    rng = np.random.default_rng(seed)
    t_all, z_all, labels = [], [], []
    for item in range(scene.num_items):
        for _ in range(per_item):
            n = length + int(rng.integers(-5, 6))
            s = np.linspace(0.0, 1.0, n)
            progress = 10 * s**3 - 15 * s**4 + 6 * s**5
            start = np.array([0.0, 0.03, 0.40]) + rng.normal(scale=[0.04, 0.005, 0.03])
            goal = scene.item_positions[item] + rng.normal(scale=0.01, size=3)
            bow = np.sin(np.pi * progress)[:, None] * np.array([0.0, 0.06, 0.0])
            z = start + progress[:, None] * (goal - start) + bow
            z += rng.normal(scale=0.004, size=z.shape)
            z[rng.random(n) < dropout] = np.nan
            t_all.append(np.arange(n) / 30.0)
            z_all.append(z)
            labels.append(item)
    return t_all, z_all, np.array(labels)


def default_scene():
    return scene_from_yaml(read_text("prosthesis_scene.yaml"))


def synthetic_data(scene):
    """The synthetic reaches as training data, subjects 0, 1, 2, 0, 1, 2, ..."""
    t, z, labels = synthetic_reaches(scene)
    return ReachData(t, z, labels, np.arange(len(labels)) % 3, scene, "synthetic-0")


def small_bank(data):
    return fit.train_bank(data.t, data.z, data.labels, data.scene, 3, 2, 2, seed=1,
                          options=FAST)


@pytest.fixture(scope="module")
def scene():
    return default_scene()


@pytest.fixture(scope="module")
def data(scene):
    return synthetic_data(scene)


@pytest.fixture(scope="module")
def bank(data):
    return small_bank(data)


def test_train_bank_structure_and_scalers(bank, data, scene):
    assert bank.bank.kind == "gaussian" and bank.classes == scene.item_names
    assert bank.feature_set == 3 and bank.n_states == (2, 2, 2, 2) and bank.n_restarts == 2
    np.testing.assert_array_equal(bank.item_positions, scene.item_positions)
    # Class κ's scaler comes from class κ's reaches, features relative to item κ only.
    for k in range(scene.num_items):
        feats = np.concatenate([batch_features(data.z[r], scene.item_positions[k:k + 1], 3)[0]
                                for r in np.flatnonzero(data.labels == k)])
        np.testing.assert_allclose(bank.scaler_mean[k], feats.mean(axis=0))
        np.testing.assert_allclose(bank.scaler_scale[k], feats.std(axis=0))
    assert all(c["failed_restarts"] == 0 for c in bank.training["classes"])


def test_class_log_likelihoods_are_densities_of_the_unscaled_features(bank, data, scene):
    # Per-class scalers + log Jacobian must equal each model rewritten in unscaled units,
    # so eq. 23 compares densities of the same variables across classes.
    reach = data.z[7]
    prefixes = prefix_log_likelihoods(bank, reach)
    feats = batch_features(reach, scene.item_positions, 3)
    assert not np.allclose(bank.scaler_scale[0], bank.scaler_scale[1])
    for k in range(scene.num_items):
        model = bank.to_hmmlearn(k)
        model.means_ = model.means_ * bank.scaler_scale[k] + bank.scaler_mean[k]
        variances = np.diagonal(model.covars_, axis1=1, axis2=2)
        model.covars_ = variances * bank.scaler_scale[k] ** 2
        for n in (1, 10, feats.shape[1]):
            assert prefixes[k, n - 1] == pytest.approx(model.score(feats[k][:n]), rel=1e-9)


@pytest.mark.parametrize("scaler", ["relative", "pooled"])
def test_alternative_scalers(data, scene, scaler):
    options = fit.TrainingOptions(n_iter=2, scaler=scaler)
    bank = fit.train_bank(data.t, data.z, data.labels, scene, 3, 1, 1, seed=1, options=options)
    feats = [batch_features(z, scene.item_positions, 3) for z in data.z]
    for k in range(scene.num_items):
        if scaler == "relative":  # every training reach, w.r.t. item k
            basis = np.concatenate([f[k] for f in feats])
        else:  # every reach w.r.t. its own item, the same for all classes
            basis = np.concatenate([f[label] for f, label in zip(feats, data.labels,
                                                                   strict=True)])
        np.testing.assert_allclose(bank.scaler_mean[k], basis.mean(axis=0))
        np.testing.assert_allclose(bank.scaler_scale[k], basis.std(axis=0))
    # Relative positions differ by a constant per item, so their spread is shared.
    np.testing.assert_allclose(bank.scaler_scale, np.tile(bank.scaler_scale[0], (4, 1)))
    assert bank.training["options"]["scaler"] == scaler


def test_scaler_option():
    with pytest.raises(ValueError, match="scaler must be one of"):
        fit.TrainingOptions(scaler="global")
    assert fit.DEFAULT_OPTIONS == fit.TrainingOptions()


def test_training_is_deterministic_in_the_seed(bank, data, scene):
    again = fit.train_bank(data.t, data.z, data.labels, scene, 3, 2, 2, seed=1, options=FAST)
    other = fit.train_bank(data.t, data.z, data.labels, scene, 3, 2, 2, seed=2, options=FAST)
    for a, b in zip(bank.models, again.models, strict=True):
        np.testing.assert_array_equal(a.transmat, b.transmat)
        np.testing.assert_array_equal(a.emissions.means, b.emissions.means)
    assert any(not np.allclose(a.transmat, b.transmat)
               for a, b in zip(bank.models, other.models, strict=True))


def test_more_restarts_never_lower_the_training_likelihood(data, scene):
    seqs = [batch_features(data.z[r], scene.item_positions[:1], 1)[0]
            for r in np.flatnonzero(data.labels == 0)]
    _, one, _ = fit.fit_class_hmm(seqs, 3, 1, seed=5, options=FAST)
    _, three, _ = fit.fit_class_hmm(seqs, 3, 3, seed=5, options=FAST)
    assert three >= one


def test_train_bank_errors(data, scene):
    with pytest.raises(ValueError, match="no training reach for item 'item4'"):
        fit.train_bank(data.t[:15], data.z[:15], data.labels[:15], scene, 1, 1, 1, options=FAST)
    with pytest.raises(ValueError, match="one of each per reach"):
        fit.train_bank(data.t[:3], data.z, data.labels, scene, 1, 1, 1, options=FAST)
    with pytest.raises(ValueError, match="n_restarts"):
        fit.train_bank(data.t, data.z, data.labels, scene, 1, 1, 0, options=FAST)
    with pytest.raises(ValueError, match="feature_set"):
        fit.train_bank(data.t, data.z, data.labels, scene, 7, 1, 1, options=FAST)
    with pytest.raises(ValueError, match="labels must be item indices"):
        fit.train_bank(data.t, data.z, np.where(data.labels == 3, 4, data.labels), scene, 1, 1,
                       1, options=FAST)
    with pytest.raises(ValueError, match="cannot support"):
        fit.fit_class_hmm([np.zeros((3, 3))], 5, 1, seed=0)


def random_gaussian_hmm(rng, n, d):
    from hmmlearn import hmm

    model = hmm.GaussianHMM(n, covariance_type="diag", init_params="")
    model.startprob_ = rng.dirichlet(np.ones(n))
    model.transmat_ = rng.dirichlet(np.ones(n), size=n)
    model.means_ = rng.normal(size=(n, d))
    model.covars_ = rng.uniform(0.05, 1.5, size=(n, d))
    model.n_features = d
    return model


@pytest.mark.parametrize("n_states", [3, 14])  # hmmlearn's compiled recursion / time-major
def test_batched_estep_equals_hmmlearns(n_states, monkeypatch):
    rng = np.random.default_rng(n_states)
    lengths = [40, 1, 13, 77, 2, 13]
    X = rng.normal(size=(sum(lengths), 4)) * 2
    X[3] += 40.0  # a frame far from every state: its densities underflow without the shift
    model = random_gaussian_hmm(rng, n_states, 4)
    want, want_log_prob = model._do_estep(X, lengths)
    frames = fit.TimeMajor.from_sequences(X, lengths)
    for threshold in (1, 1000):  # both recursions give the same statistics
        monkeypatch.setattr(fit, "TIME_MAJOR_MIN_STATES", threshold)
        got, log_prob = fit.batched_estep(model, frames, X, lengths)
        assert log_prob == pytest.approx(want_log_prob, rel=1e-13)
        for key, value in want.items():
            np.testing.assert_allclose(got[key], value, rtol=1e-10, atol=1e-10, err_msg=key)
    np.testing.assert_array_equal(frames.X[np.argsort(frames.order)], X)
    with pytest.raises(ValueError, match="do not split"):
        fit.TimeMajor.from_sequences(X, [5, 5])


def test_batched_estep_falls_back_to_log_space(monkeypatch):
    rng = np.random.default_rng(3)
    model = random_gaussian_hmm(rng, 3, 2)
    model.transmat_ = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    model.startprob_ = np.array([1.0, 0.0, 0.0])
    model.means_ = np.array([[0.0, 0.0], [500.0, 500.0], [-500.0, 0.0]])
    X = np.array([[0.0, 0.0], [500.0, 500.0], [0.0, 0.1]])  # frame 1 impossible in state 0
    frames = fit.TimeMajor.from_sequences(X, [3])
    want = model._do_estep(X, [3])
    got = fit.batched_estep(model, frames, X, [3])
    assert got[1] == want[1]  # hmmlearn's log-space step, as it is


def test_estep_options_fit_the_same_models(data, scene):
    seqs = [batch_features(data.z[r], scene.item_positions[:1], 3)[0]
            for r in np.flatnonzero(data.labels == 0)]
    models = {estep: fit.fit_class_hmm(seqs, 4, 2, seed=5,
                                       options=fit.TrainingOptions(n_iter=20, estep=estep))
              for estep in fit.ESTEPS}
    log_model, log_score, _ = models["log"]
    batched_model, batched_score, _ = models["batched"]
    assert batched_score == pytest.approx(log_score, rel=1e-10)
    np.testing.assert_allclose(batched_model.means_, log_model.means_, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(batched_model.transmat_, log_model.transmat_, atol=1e-8)
    assert "_do_estep" not in vars(batched_model)  # the instance is a plain GaussianHMM again
    with pytest.raises(ValueError, match="estep must be one of"):
        fit.TrainingOptions(estep="fast")


def test_a_candidate_bank_learnt_on_four_items_names_one_of_six():
    """O(5)'s two shared models know no layout: learnt on 8 reaches of the paper's four-item
    table, they name the intended one of six items all around the hand on the second half
    of reaches they never saw far above chance (1/6), from their features only."""
    paper = generate_prosthesis_dataset(num_subjects=2, reaches_per_subject=4, seed=0)
    six = generate_prosthesis_dataset(world="surround", num_subjects=1, reaches_per_subject=6,
                                      seed=1)
    bank = fit.train_bank([paper.reach(r)[0] for r in range(8)],
                          [paper.reach(r)[1] for r in range(8)], paper.label, paper.scene,
                          5, 2, 1, seed=0)
    assert isinstance(bank, CandidateHmmBank) and bank.training["n_states"] == [2, 2]
    sequences = bank.training["classes"]  # the target once per reach, the others K - 1 times
    assert [c["n_sequences"] for c in sequences] == [8, 24]
    error = classification_error(bank, [six.reach(r)[1] for r in range(6)], six.label,
                                 six.scene.item_positions, warmup=5)
    assert error["50"] < 0.5
