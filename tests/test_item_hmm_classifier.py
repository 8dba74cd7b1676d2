"""Tests of the ItemHmmClassifier LeafSystem in isolation."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from test_item_hmm_bank import ITEMS, candidate_bank, gaussian_bank, scene
from test_phase_hmm_bank import categorical_bank

from intentsim.systems.prosthesis import item_hmm_bank as ib
from intentsim.systems.prosthesis.item_hmm_classifier import ItemHmmClassifier
from intentsim.systems.prosthesis.scene import make_scene


def outputs(system, context):
    return {
        system.get_output_port(i).get_name(): system.get_output_port(i).Eval(context).copy()
        for i in range(system.num_output_ports())
    }


def step(system, context):
    """One forced update (the same handler as the periodic one)."""
    state = system.AllocateDiscreteVariables()
    system.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)


def reach(seed, n=30, item=1):
    rng = np.random.default_rng(seed)
    return ITEMS[item] + np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0)


def test_prosthesis_ports_and_initial_outputs():
    system = ItemHmmClassifier(gaussian_bank())
    assert system.period == pytest.approx(1 / 30)
    names = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    assert names == ["measurement", "measurement_valid"]
    context = system.CreateDefaultContext()
    out = outputs(system, context)
    assert list(out) == ["item_probabilities", "predicted_item", "time_to_arrive",
                         "log_likelihoods"]
    np.testing.assert_allclose(out["item_probabilities"], [1 / 3] * 3)
    assert out["predicted_item"][0] == -1 and out["time_to_arrive"][0] == -1
    np.testing.assert_array_equal(out["log_likelihoods"], np.zeros(3))
    assert not system.HasAnyDirectFeedthrough()


def test_prosthesis_forced_steps_equal_the_pure_core():
    bank = gaussian_bank()
    system = ItemHmmClassifier(bank)
    context = system.CreateDefaultContext()
    z = reach(1)
    prefixes = ib.prefix_log_likelihoods(bank, z)
    for t, sample in enumerate(z):
        system.get_input_port(0).FixValue(context, sample)
        step(system, context)
        out = outputs(system, context)
        np.testing.assert_allclose(out["log_likelihoods"], prefixes[:, t], rtol=1e-12)
        expected = np.exp(prefixes[:, t] - prefixes[:, t].max())
        np.testing.assert_allclose(out["item_probabilities"], expected / expected.sum())
        assert out["predicted_item"][0] == np.argmax(prefixes[:, t])
    assert system.observation_count(context) == len(z)


def test_prosthesis_skips_nan_and_invalid_samples():
    bank = gaussian_bank()
    system = ItemHmmClassifier(bank)
    context = system.CreateDefaultContext()
    z = reach(2, n=6)
    system.get_input_port(1).FixValue(context, [1.0])
    for sample in z[:3]:
        system.get_input_port(0).FixValue(context, sample)
        step(system, context)
    before = outputs(system, context)
    system.get_input_port(0).FixValue(context, [np.nan, 0.0, 0.0])
    step(system, context)
    system.get_input_port(0).FixValue(context, z[3] + 1.0)
    system.get_input_port(1).FixValue(context, [0.0])  # the tracker lost the hand
    step(system, context)
    after = outputs(system, context)
    for name in before:
        np.testing.assert_array_equal(after[name], before[name])
    assert system.observation_count(context) == 3
    assert np.all(np.isfinite(after["log_likelihoods"]))
    system.get_input_port(1).FixValue(context, [1.0])
    for sample in z[3:]:
        system.get_input_port(0).FixValue(context, sample)
        step(system, context)
    np.testing.assert_allclose(outputs(system, context)["log_likelihoods"],
                               ib.prefix_log_likelihoods(bank, z)[:, -1], rtol=1e-12)


def test_prosthesis_undecided_steps_and_simulator_period():
    bank = gaussian_bank()
    system = ItemHmmClassifier(bank, undecided_steps=25)
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, ITEMS[2])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(24.5 / 30)  # samples at 0, 1/30, ..., 24/30: 25 of them
    assert system.observation_count(context) == 25
    assert outputs(system, context)["predicted_item"][0] == -1
    simulator.AdvanceTo(25.5 / 30)
    assert system.observation_count(context) == 26
    prefixes = ib.prefix_log_likelihoods(bank, np.tile(ITEMS[2], (26, 1)))
    assert outputs(system, context)["predicted_item"][0] == np.argmax(prefixes[:, -1])


def test_prosthesis_undecided_steps_count_frames_not_valid_samples():
    # Like the particle filter, the decision starts at frame 26 whatever the dropouts.
    system = ItemHmmClassifier(gaussian_bank(), undecided_steps=25)
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, ITEMS[2])
    for k in range(26):
        system.get_input_port(1).FixValue(context, [0.0 if k % 5 == 0 else 1.0])
        step(system, context)
        decided = outputs(system, context)["predicted_item"][0] >= 0
        assert decided == (k >= 25)
    assert system.observation_count(context) == 20
    lost = system.CreateDefaultContext()  # never a valid sample: never a decision
    system.get_input_port(0).FixValue(lost, ITEMS[2])
    system.get_input_port(1).FixValue(lost, [0.0])
    for _ in range(30):
        step(system, lost)
    assert outputs(system, lost)["predicted_item"][0] == -1


def test_prosthesis_uses_the_scene_items_and_checks_their_count():
    bank = gaussian_bank()
    moved = scene(3)
    system = ItemHmmClassifier(bank, scene=moved)
    context = system.CreateDefaultContext()
    z = reach(3, n=5)
    for sample in z:
        system.get_input_port(0).FixValue(context, sample)
        step(system, context)
    np.testing.assert_allclose(
        outputs(system, context)["log_likelihoods"],
        ib.prefix_log_likelihoods(bank, z, items=moved.item_positions)[:, -1], rtol=1e-12)
    with pytest.raises(ValueError, match="4 items"):
        ItemHmmClassifier(bank, scene=scene(4))


def test_prosthesis_classifies_draws_from_known_models_in_a_diagram():
    bank = gaussian_bank(seed=7, feature_set=1)
    for k in range(3):
        x, _ = bank.to_hmmlearn(k).sample(1, random_state=k)
        z = x[0] * bank.scaler_scale[k] + bank.scaler_mean[k] + ITEMS[k]
        builder = DiagramBuilder()
        source = builder.AddSystem(ConstantVectorSource(z))
        classifier = builder.AddSystem(ItemHmmClassifier(bank))
        builder.Connect(source.get_output_port(), classifier.GetInputPort("measurement"))
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.AdvanceTo(0.5)
        sub = classifier.GetMyContextFromRoot(simulator.get_context())
        probs = classifier.GetOutputPort("item_probabilities").Eval(sub)
        assert probs.sum() == pytest.approx(1.0)
        assert classifier.GetOutputPort("predicted_item").Eval(sub)[0] == np.argmax(probs)


def test_constructor_errors():
    with pytest.raises(TypeError, match="ItemHmmBank"):
        ItemHmmClassifier("model.npz")
    with pytest.raises(TypeError, match="ItemHmmBank"):
        ItemHmmClassifier(categorical_bank())
    with pytest.raises(ValueError, match="period"):
        ItemHmmClassifier(gaussian_bank(), period=0.0)
    with pytest.raises(ValueError, match="period"):
        ItemHmmClassifier(gaussian_bank(), period=float("inf"))
    with pytest.raises(ValueError, match="offset"):
        ItemHmmClassifier(gaussian_bank(), offset=-0.01)
    with pytest.raises(ValueError, match="undecided_steps"):
        ItemHmmClassifier(gaussian_bank(), undecided_steps=-1)
    with pytest.raises(ValueError, match="undecided_steps"):
        ItemHmmClassifier(gaussian_bank(), undecided_steps=True)
    with pytest.raises(TypeError, match="windows"):  # a phase classifier's argument
        ItemHmmClassifier(gaussian_bank(), windows=(8,))


def test_warmup_frames_are_the_undecided_steps():
    assert ItemHmmClassifier(gaussian_bank(), undecided_steps=25).warmup_frames == 25
    assert ItemHmmClassifier(gaussian_bank()).warmup_frames == 0


def test_a_candidate_bank_judges_no_item_when_no_candidate_is_target_like():
    """K + 1 probabilities: softmax of [s_1, ..., s_K, 0]; −2 while every s_k < 0."""
    bank = candidate_bank(seed=1)
    toy = make_scene(["a", "b", "c"], [[-0.2, 0.0, -0.1], [0.0, 0.0, -0.1], [0.2, 0.0, -0.1]])
    system = ItemHmmClassifier(bank, scene=toy, no_item=True)
    assert system.GetOutputPort("item_probabilities").size() == 4
    context = system.CreateDefaultContext()
    for z in reach(3, n=12):
        system.GetInputPort("measurement").FixValue(context, z)
        step(system, context)
        out = outputs(system, context)
        s = out["log_likelihoods"]
        e = np.exp(np.append(s, 0.0) - max(s.max(), 0.0))
        np.testing.assert_allclose(out["item_probabilities"], e / e.sum())
        expected = -2 if s.max() < 0 else int(np.argmax(s))
        assert out["predicted_item"][0] == expected
    with pytest.raises(ValueError, match="only a candidate bank"):
        ItemHmmClassifier(gaussian_bank(), no_item=True)
