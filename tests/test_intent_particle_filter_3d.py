"""IntentParticleFilter3D in isolation: ports, forced updates, reaches in every direction."""

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from intentsim.systems.prosthesis.intent_particle_filter import IntentParticleFilter
from intentsim.systems.prosthesis.intent_particle_filter_3d import IntentParticleFilter3D
from intentsim.systems.prosthesis.particle_filter_3d_core import ParticleFilter3DParams
from intentsim.systems.prosthesis.particle_filter_system import OUTPUT_PORTS
from intentsim.systems.prosthesis.scene import SceneError, make_scene

DT = 1.0 / 30.0
REST = np.array([0.0, 0.04, 0.0])


@pytest.fixture(scope="module")
def surround():
    """Objects in front, to both sides, on a shelf and two behind the rest position."""
    return make_scene(
        ["front", "left", "right", "shelf", "near_left", "near_right"],
        [[0.0, 0.06, -0.40], [-0.28, 0.10, -0.16], [0.23, 0.05, -0.19],
         [0.14, 0.25, -0.40], [-0.22, 0.06, 0.13], [0.20, 0.03, 0.14]],
        plane_free=True)


def reach(goal, duration=1.2, hold=0.15, start=REST, bow=(0.0, 0.04, 0.0), noise=0.0, seed=0):
    """A minimum-jerk reach with a lifted bow (30 Hz), stopping 3 cm short of ``goal``."""
    t = np.arange(0.0, duration + hold, DT)
    s = np.clip(t / duration, 0.0, 1.0)
    a = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    end = np.asarray(goal) + 0.03 * (start - goal) / np.linalg.norm(start - goal)
    z = start + a * (end - start) + np.sin(np.pi * a) * np.asarray(bow)
    return t, z + np.random.default_rng(seed).normal(0.0, noise, z.shape)


def fixed_context(pf, measurement, valid=1.0):
    context = pf.CreateDefaultContext()
    pf.GetInputPort("measurement").FixValue(context, np.asarray(measurement, dtype=float))
    pf.GetInputPort("measurement_valid").FixValue(context, [valid])
    return context


def forced_step(pf, context, time):
    """One frame through CalcForcedDiscreteVariableUpdate, written back to the context."""
    context.SetTime(time)
    update = pf.AllocateDiscreteVariables()
    pf.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)


def run_forced(pf, t, z, valid=None, seed=None):
    context = fixed_context(pf, z[0])
    if seed is not None:
        pf.set_seed(context, seed)
    out = {name: [] for name in OUTPUT_PORTS}
    for k in range(len(t)):
        pf.GetInputPort("measurement").FixValue(context, z[k])
        pf.GetInputPort("measurement_valid").FixValue(
            context, [1.0 if valid is None else float(valid[k])])
        forced_step(pf, context, t[k])
        for name in OUTPUT_PORTS:
            out[name].append(pf.GetOutputPort(name).Eval(context).copy())
    return context, {name: np.array(v) for name, v in out.items()}


def test_ports_follow_the_estimator_contract(surround):
    pf = IntentParticleFilter3D(surround)
    assert [pf.get_input_port(i).get_name() for i in range(pf.num_input_ports())] == [
        "measurement", "measurement_valid"]
    sizes = {pf.get_output_port(i).get_name(): pf.get_output_port(i).size()
             for i in range(pf.num_output_ports())}
    assert sizes == {"item_probabilities": 6, "predicted_item": 1, "time_to_arrive": 1,
                     "particles": 300, "particle_weights": 100, "skipped_measurements": 1,
                     "item_divergences": 6}
    for i in range(pf.num_input_ports()):
        for j in range(pf.num_output_ports()):
            assert not pf.HasDirectFeedthrough(i, j)
    p = pf.core.params
    assert pf.warmup_frames == p.warmup == p.fit_points == 5  # the first path fit decides


def test_default_context_is_undecided_with_particles_in_the_prior_box(surround):
    pf = IntentParticleFilter3D(surround)
    context = pf.CreateDefaultContext()
    assert pf.GetOutputPort("predicted_item").Eval(context)[0] == -1
    np.testing.assert_allclose(pf.GetOutputPort("item_probabilities").Eval(context), 1 / 6)
    goals = pf.GetOutputPort("particles").Eval(context).reshape(-1, 3)
    lo, hi = pf.core.state_box()
    assert np.all(goals >= lo[:3]) and np.all(goals <= hi[:3])
    assert pf.GetOutputPort("particle_weights").Eval(context).sum() == pytest.approx(1.0)


def test_one_forced_update_takes_one_measurement(surround):
    pf = IntentParticleFilter3D(surround)
    context = fixed_context(pf, REST)
    forced_step(pf, context, 0.0)
    state = pf.get_filter_state(context)
    assert state.step == 1 and state.received == 1 and state.skipped == 0
    np.testing.assert_allclose(state.history[-1], [0.0, *REST])
    assert pf.GetOutputPort("predicted_item").Eval(context)[0] == -1


@pytest.mark.parametrize("item, what", [(1, "lateral (left)"), (2, "lateral (right)"),
                                        (4, "toward the body"), (5, "toward the body"),
                                        (3, "the farthest, on a shelf"), (0, "straight ahead")])
def test_reaches_in_every_direction_end_on_the_right_object(surround, item, what):
    goal = surround.item_positions[item]
    assert item != 3 or np.argmax(np.linalg.norm(surround.item_positions - REST, axis=1)) == 3
    t, z = reach(goal, noise=0.002, seed=item)
    pf = IntentParticleFilter3D(surround)
    _, out = run_forced(pf, t, z)
    predicted = out["predicted_item"][:, 0]
    warmup = pf.warmup_frames
    assert np.all(predicted[:warmup - 1] == -1)
    assert predicted[-1] == item, what
    assert np.mean(predicted[len(t) // 2:] == item) >= 0.9, what
    assert out["item_probabilities"][-1, item] > 0.8
    assert out["time_to_arrive"][-1, 0] < 0.2
    np.testing.assert_allclose(out["particle_weights"].sum(axis=1), 1.0)
    np.testing.assert_allclose(out["item_probabilities"].sum(axis=1), 1.0)
    # On a clean reach it decides at its warm-up (row warmup - 1 holds the estimate after
    # T frames, its first path fit) and from then on, with a time to arrive: well above
    # zero there (the hand is ~0.9 s away), near zero at the end.
    t, z = reach(goal)
    _, clean = run_forced(IntentParticleFilter3D(surround), t, z)
    assert np.all(clean["predicted_item"][:warmup - 1, 0] == -1)
    assert np.all(clean["predicted_item"][warmup - 1:, 0] >= 0), what
    assert clean["predicted_item"][-1, 0] == item, what
    tta = clean["time_to_arrive"][warmup - 1:, 0]
    assert np.all(np.isfinite(tta)) and np.all(tta >= 0.0)
    assert tta[0] > 0.2 and tta[-1] < 0.2


def test_periodic_updates_in_a_diagram_match_forced_ones(surround):
    t, z = reach(surround.item_positions[2])
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(t, z.T)))
    pf = builder.AddSystem(IntentParticleFilter3D(surround, offset=0.0))
    builder.Connect(source.get_output_port(), pf.GetInputPort("measurement"))
    log = LogVectorOutput(pf.GetOutputPort("predicted_item"), builder, DT)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t[-1] + 1e-9)
    logged = log.FindLog(simulator.get_context()).data()[0]
    _, forced = run_forced(IntentParticleFilter3D(surround), t, z)
    # the log at k/30 s shows k updates: row k+1 holds the estimate after frame k
    np.testing.assert_array_equal(logged[1:], forced["predicted_item"][:len(logged) - 1, 0])


def test_deterministic_per_seed(surround):
    t, z = reach(surround.item_positions[0], noise=0.003)
    _, a = run_forced(IntentParticleFilter3D(surround), t, z, seed=11)
    _, b = run_forced(IntentParticleFilter3D(surround), t, z, seed=11)
    _, c = run_forced(IntentParticleFilter3D(surround), t, z, seed=12)
    for name in OUTPUT_PORTS:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["particles"], c["particles"])
    pf = IntentParticleFilter3D(surround, seed=5)
    context = pf.CreateDefaultContext()
    pf.set_seed(context, RandomGenerator(3))  # one draw of the generator is the seed
    assert pf.get_filter_state(context).seed == RandomGenerator(3)()
    with pytest.raises(ValueError, match="seed"):
        IntentParticleFilter3D(surround, seed=-1)


def test_nan_and_invalid_measurements_are_skipped(surround):
    t, z = reach(surround.item_positions[5])
    z = z.copy()
    z[3] = [np.nan, 0.0, 0.0]
    valid = np.ones(len(t))
    valid[[7, 8]] = 0.0
    z[8] = [1e3, 1e3, 1e3]  # garbage under an invalid flag is never used
    pf = IntentParticleFilter3D(surround)
    context, out = run_forced(pf, t, z, valid=valid)
    assert pf.skipped_measurements(context) == 3
    assert out["skipped_measurements"][-1, 0] == 3
    assert np.all(np.isfinite(out["particles"])) and np.all(out["time_to_arrive"] >= 0)
    assert out["predicted_item"][-1, 0] == 5
    assert not np.any(np.abs(pf.get_filter_state(context).history[:, 1:]) > 10)


def test_a_tie_is_undecided(surround):
    """Half the particles on each of two objects, equal weights: a tie, so −1."""
    params = ParticleFilter3DParams(transition_std=[0.0, 0.0, 0.0, 0.0], motion_gain=0.0)
    pf = IntentParticleFilter3D(surround, params)
    context = fixed_context(pf, REST, valid=0.0)  # invalid: prediction only (here: none)
    state = pf.get_filter_state(context)
    m = state.weights.size
    state.particles[: m // 2, :3] = surround.item_positions[1]
    state.particles[m // 2:, :3] = surround.item_positions[2]
    state.weights[:] = 1.0 / m
    state.step, state.received = 50, 50
    pf.set_filter_state(context, state)
    forced_step(pf, context, 2.0)
    divergences = pf.GetOutputPort("item_divergences").Eval(context)
    assert divergences[1] == pytest.approx(divergences[2])
    assert pf.GetOutputPort("predicted_item").Eval(context)[0] == -1


def test_bad_timing_is_rejected(surround):
    with pytest.raises(ValueError, match="period"):
        IntentParticleFilter3D(surround, period=0.0)
    with pytest.raises(ValueError, match="offset"):
        IntentParticleFilter3D(surround, offset=0.05)


def test_the_paper_filter_rejects_a_plane_free_scene(surround):
    with pytest.raises(SceneError, match="needs a plane Γ.*pf3d") as error:
        IntentParticleFilter(surround)
    assert isinstance(error.value, ValueError)
