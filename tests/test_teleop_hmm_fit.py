"""Fitting and scoring the phase HMMs, and their bank in the classifier, on known models."""

import numpy as np
import pytest
from hmmlearn import hmm

from intentsim.diagrams.teleop import hmm_fit as tf
from intentsim.systems.teleop.phase_hmm_classifier import PhaseHmmClassifier

M = 32  # symbols of the synthetic models (256 in the paper; fewer keep Baum-Welch fast)


def known_model(offset, seed):
    """A 3-state CategoricalHMM that emits mostly the 8 symbols from ``offset``."""
    rng = np.random.default_rng(seed)
    model = hmm.CategoricalHMM(3, n_features=M)
    model.startprob_ = np.array([0.6, 0.3, 0.1])
    model.transmat_ = np.array([[0.6, 0.3, 0.1], [0.1, 0.6, 0.3], [0.3, 0.1, 0.6]])
    b = np.full((3, M), 1e-4)
    for i in range(3):
        b[i, offset + 3 * i: offset + 3 * i + 8] += rng.dirichlet(np.ones(8))
    model.emissionprob_ = b / b.sum(axis=1, keepdims=True)
    return model


def sample(model, n, seed):
    rng = np.random.default_rng(seed)
    return [model.sample(int(rng.integers(8, 16)), random_state=int(rng.integers(1 << 30)))[0]
            [:, 0] for _ in range(n)]


def known_sequences():
    """Sequences of both phases from known models, the models, and models fitted to them."""
    transport, positioning = known_model(0, 1), known_model(6, 2)  # overlapping symbols
    sequences = {0: sample(transport, 30, 3), 1: sample(positioning, 30, 4)}
    fitted = [tf.fit_phase_hmm(sequences[p], 3, M, seed=p, restarts=1)[0] for p in (0, 1)]
    return sequences, (transport, positioning), fitted


@pytest.fixture(scope="module")
def known():
    return known_sequences()


def test_fit_recovers_likelihood_and_rejects_bad_symbols(known):
    sequences, (transport, _), (model, _) = known
    X = np.concatenate(sequences[0])[:, None]
    lengths = [len(s) for s in sequences[0]]
    assert model.score(X, lengths) >= transport.score(X, lengths) - 1.0  # as good as the truth
    with pytest.raises(ValueError, match="symbols must be in"):
        tf.fit_phase_hmm([np.array([1, 300])], 3, M, seed=0)
    with pytest.raises(ValueError, match="none empty"):
        tf.fit_phase_hmm([], 3, M, seed=0)


def test_classifier_on_sequences_from_known_models(known):
    """The bank in the PhaseHmmClassifier (windows 8/10/12) recognises fresh sequences."""
    _, (transport, positioning), models = known
    classifier = PhaseHmmClassifier(tf.make_bank(models))
    correct = 0
    tests = [(0, s) for s in sample(transport, 10, 5)] + [
        (1, s) for s in sample(positioning, 10, 6)]
    for phase, sequence in tests:
        context = classifier.CreateDefaultContext()
        values = classifier.AllocateDiscreteVariables()
        for count, symbol in enumerate(sequence, start=1):
            classifier.GetInputPort("symbol").FixValue(context, [float(symbol)])
            classifier.GetInputPort("symbol_count").FixValue(context, [float(count)])
            classifier.CalcForcedDiscreteVariableUpdate(context, values)
            context.SetDiscreteState(values)
        correct += classifier.GetOutputPort("predicted_phase").Eval(context)[0] == phase
    assert correct >= 18
    # An out-of-range symbol is a clear error; an unseen (valid) one is finite.
    context = classifier.CreateDefaultContext()
    classifier.GetInputPort("symbol").FixValue(context, [float(M - 1)])
    classifier.GetInputPort("symbol_count").FixValue(context, [1.0])
    classifier.CalcForcedDiscreteVariableUpdate(context, values)
    assert np.all(np.isfinite(values.get_vector(1).value()))
    classifier.GetInputPort("symbol").FixValue(context, [float(M)])
    with pytest.raises(ValueError, match=f"bad symbol {M}"):
        classifier.CalcForcedDiscreteVariableUpdate(context, values)


def test_make_bank_and_score_sequences(known):
    sequences, _, models = known
    bank = tf.make_bank(models, {"note": 1})
    assert bank.classes == ("transport", "positioning") and bank.training == {"note": 1}
    assert bank.emission_pseudocount == 1e-3
    scores = tf.score_sequences(bank, sequences[0][:3])
    assert scores.shape == (3, 2) and np.all(np.isfinite(scores))
