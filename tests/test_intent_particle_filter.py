import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from intentsim.systems.prosthesis.intent_cues import IntentCue
from intentsim.systems.prosthesis.intent_particle_filter import IntentParticleFilter
from intentsim.systems.prosthesis.particle_filter_core import ParticleFilterParams, default_cues
from intentsim.systems.prosthesis.particle_filter_system import OUTPUT_PORTS

DT = 1.0 / 30.0


def reach(scene, item, duration=2.5, hold=0.3):
    """A straight minimum-jerk reach at 30 Hz (no noise), scene frame."""
    t = np.arange(0.0, duration + hold, DT)
    s = np.clip(t / duration, 0.0, 1.0)
    a = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    start = np.array([0.0, 0.15, 0.40])
    return t, start + a * (scene.item_positions[item] - start)


def simulate(scene, item, seed=None, valid=None, pf=None, duration=2.5):
    t, z = reach(scene, item, duration)
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(t, z.T)))
    pf = builder.AddSystem(pf or IntentParticleFilter(scene, offset=0.0))
    builder.Connect(source.get_output_port(), pf.GetInputPort("measurement"))
    if valid is not None:
        flag = builder.AddSystem(TrajectorySource(
            PiecewisePolynomial.ZeroOrderHold(t, np.asarray(valid, float)[None, :])))
        builder.Connect(flag.get_output_port(), pf.GetInputPort("measurement_valid"))
    logs = {name: LogVectorOutput(pf.GetOutputPort(name), builder, DT) for name in OUTPUT_PORTS}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    if seed is not None:
        pf.set_seed(context, seed)
    simulator.AdvanceTo(t[-1] + 1e-9)
    data = {name: log.FindLog(context).data() for name, log in logs.items()}
    return pf, context, data


def test_ports_follow_the_estimator_contract(scene):
    pf = IntentParticleFilter(scene)
    assert [pf.get_input_port(i).get_name() for i in range(pf.num_input_ports())] == [
        "measurement", "measurement_valid"]
    sizes = {pf.get_output_port(i).get_name(): pf.get_output_port(i).size()
             for i in range(pf.num_output_ports())}
    assert sizes == {"item_probabilities": 4, "predicted_item": 1, "time_to_arrive": 1,
                     "particles": 300, "particle_weights": 100, "skipped_measurements": 1,
                     "item_divergences": 4}
    for i in range(pf.num_input_ports()):
        for j in range(pf.num_output_ports()):
            assert not pf.HasDirectFeedthrough(i, j)


def test_default_context_is_undecided(scene):
    pf = IntentParticleFilter(scene)
    context = pf.CreateDefaultContext()
    assert pf.GetOutputPort("predicted_item").Eval(context)[0] == -1
    np.testing.assert_allclose(pf.GetOutputPort("item_probabilities").Eval(context), 0.25)
    assert pf.GetOutputPort("particle_weights").Eval(context).sum() == pytest.approx(1.0)


def test_a_simulated_reach_ends_on_the_right_item(scene):
    pf, context, data = simulate(scene, 2)
    predicted = data["predicted_item"][0]
    assert np.all(predicted[:25] == -1)  # the sample at k/30 s shows k updates: T+Q = 25
    assert predicted[-1] == 2
    assert np.mean(predicted[-20:] == 2) >= 0.95
    assert data["time_to_arrive"][0, -1] < 0.2
    assert np.all(np.isfinite(data["particles"])) and np.all(data["time_to_arrive"] >= 0.0)
    np.testing.assert_allclose(data["particle_weights"].sum(axis=0), 1.0)
    np.testing.assert_allclose(data["item_probabilities"].sum(axis=0), 1.0)
    assert pf.skipped_measurements(context) == 0


def test_the_system_runs_the_core_bit_for_bit(scene):
    pf, context, _ = simulate(scene, 1, seed=11)
    t, z = reach(scene, 1)
    core = pf.core
    state = core.initial_state(11)
    for i in range(len(t)):
        state = core.step(state, i * pf.period, z[i])
    ours = pf.get_filter_state(context)
    np.testing.assert_array_equal(ours.particles, state.particles)
    np.testing.assert_array_equal(ours.item_probabilities, state.item_probabilities)
    assert ours.step == state.step == len(t)


def test_a_forced_update_is_one_frame_of_the_core(scene):
    pf = IntentParticleFilter(scene, seed=3)
    context = pf.CreateDefaultContext()
    t, z = reach(scene, 2)
    state = pf.core.initial_state(3)
    update = pf.AllocateDiscreteVariables()
    for i in range(30):
        context.SetTime(t[i])
        pf.GetInputPort("measurement").FixValue(context, z[i])
        pf.CalcForcedDiscreteVariableUpdate(context, update)
        context.SetDiscreteState(update)
        state = pf.core.step(state, t[i], z[i])
    ours = pf.get_filter_state(context)
    np.testing.assert_array_equal(ours.particles, state.particles)
    np.testing.assert_array_equal(pf.GetOutputPort("item_probabilities").Eval(context),
                                  state.item_probabilities)
    assert ours.step == 30 and pf.GetOutputPort("predicted_item").Eval(context)[0] >= 0


def test_same_seed_same_outputs_other_seed_other_outputs(scene):
    _, _, a = simulate(scene, 0, seed=3, duration=1.5)
    _, _, b = simulate(scene, 0, seed=3, duration=1.5)
    _, _, c = simulate(scene, 0, seed=4, duration=1.5)
    for name in OUTPUT_PORTS:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["particles"], c["particles"])


def test_measurement_valid_port_skips_and_counts(scene):
    t, _ = reach(scene, 3)
    valid = np.ones(len(t))
    valid[30:40] = 0.0
    pf, context, data = simulate(scene, 3, valid=valid)
    assert pf.skipped_measurements(context) == 10
    assert data["skipped_measurements"][0, -1] == 10
    assert data["predicted_item"][0, -1] == 3


def test_nan_measurement_is_skipped_not_raised(scene):
    builder = DiagramBuilder()
    nan = builder.AddSystem(ConstantVectorSource(np.array([np.nan, 0.1, 0.3])))
    pf = builder.AddSystem(IntentParticleFilter(scene))
    builder.Connect(nan.get_output_port(), pf.GetInputPort("measurement"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    context = simulator.get_context()
    assert pf.skipped_measurements(context) == 30
    ctx = pf.GetMyContextFromRoot(context)
    assert np.all(np.isfinite(pf.GetOutputPort("particles").Eval(ctx)))
    assert pf.GetOutputPort("predicted_item").Eval(ctx)[0] == -1


def test_set_seed_starts_a_new_reach(scene):
    pf, context, _ = simulate(scene, 2, duration=1.5)
    root = context
    own = pf.GetMyMutableContextFromRoot(root)
    assert pf.get_filter_state(root).step > 0
    pf.set_seed(root, 9)  # the root context is accepted
    fresh = pf.core.initial_state(9)
    state = pf.get_filter_state(own)
    np.testing.assert_array_equal(state.particles, fresh.particles)
    assert state.step == 0 and state.received == 0 and state.seed == 9
    pf.set_seed(own, RandomGenerator(42))  # a Drake generator draws the seed
    assert pf.get_filter_state(own).seed == RandomGenerator(42)()
    with pytest.raises(ValueError, match="seed"):
        pf.set_seed(own, -3)


def test_constructor_seed_sets_the_default_context(scene):
    a = IntentParticleFilter(scene, seed=1).CreateDefaultContext()
    b = IntentParticleFilter(scene, seed=2).CreateDefaultContext()
    pa = a.get_discrete_state(0).get_value()
    pb = b.get_discrete_state(0).get_value()
    assert not np.array_equal(pa, pb)


def test_cue_input_ports_are_declared_and_fed(scene):
    seen = []

    class Gaze(IntentCue):
        name = "gaze"
        input_ports = (("gaze_point", 3),)

        def prepare(self, history, scene):
            seen.append(history.inputs["gaze_point"])
            return None

        def log_weight(self, params, particles):  # pragma: no cover - never active
            raise AssertionError

    params = ParticleFilterParams()
    pf = IntentParticleFilter(scene, params, [*default_cues(params), Gaze()])
    assert pf.GetInputPort("gaze_point").size() == 3
    context = pf.CreateDefaultContext()
    pf.GetInputPort("measurement").FixValue(context, [0.0, 0.1, 0.3])
    simulator = Simulator(pf, context)
    simulator.AdvanceTo(0.05)
    assert seen and seen[0] is None  # unconnected: None
    pf.GetInputPort("gaze_point").FixValue(simulator.get_mutable_context(), [0.1, 0.06, -0.08])
    simulator.AdvanceTo(0.1)
    np.testing.assert_allclose(seen[-1], [0.1, 0.06, -0.08])
    clash = IntentCue()
    clash.input_ports = (("measurement", 3),)
    with pytest.raises(ValueError, match="already declared"):
        IntentParticleFilter(scene, params, [clash])


@pytest.mark.parametrize("kwargs, message", [
    (dict(period=0.0), "period"),
    (dict(offset=1.0), "offset"),
    (dict(seed=1.5), "seed"),
    (dict(params=ParticleFilterParams(num_particles=0)), "num_particles"),
])
def test_bad_constructor_arguments(scene, kwargs, message):
    with pytest.raises(ValueError, match=message):
        IntentParticleFilter(scene, **kwargs)


def test_graphviz(scene):
    assert "IntentParticleFilter" in IntentParticleFilter(scene).GetGraphvizString()


def test_a_degenerate_cloud_names_no_item():
    """One particle: every item's divergence is the same, a tie -- "none", not item 0."""
    from intentsim.diagrams.prosthesis import scenario as ps
    from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram, simulate_prosthesis

    scenario = ps.ProsthesisScenario(estimator=ps.ParticleFilter(num_particles=1))
    run = simulate_prosthesis(build_prosthesis_diagram(scenario))
    p = run["item_probabilities"]
    uniform = np.all(np.isclose(p, p[:, :1], rtol=0, atol=1e-12), axis=1)
    assert uniform.any()
    assert np.all(run["predicted_item"][uniform] == -1)


def test_set_filter_state_writes_what_get_filter_state_reads(scene):
    pf = IntentParticleFilter(scene, seed=5)
    context = pf.CreateDefaultContext()
    state = pf.get_filter_state(context)
    state.particles[:, 2] = 1.25
    state.step = 7
    pf.set_filter_state(context, state)
    back = pf.get_filter_state(context)
    np.testing.assert_array_equal(back.particles, state.particles)
    assert back.step == 7
    np.testing.assert_array_equal(pf.GetOutputPort("particles").Eval(context),
                                  state.particles.ravel())
