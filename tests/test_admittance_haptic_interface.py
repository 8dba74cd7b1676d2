"""AdmittanceHapticInterface in isolation."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from intentsim.systems.teleop import haptic_friction as hf
from intentsim.systems.teleop.admittance_haptic_interface import AdmittanceHapticInterface


def step(system, context, force):
    system.get_input_port(0).FixValue(context, [force])
    values = system.AllocateDiscreteVariables()
    system.CalcForcedDiscreteVariableUpdate(context, values)
    context.SetDiscreteState(values)


def test_ports_and_default_state():
    system = AdmittanceHapticInterface(initial_position=0.1)
    assert [system.get_input_port(i).get_name() for i in range(system.num_input_ports())] == [
        "hand_force", "assistance"]
    assert [system.get_output_port(i).get_name()
            for i in range(system.num_output_ports())] == ["sensors", "device_state",
                                                          "object_state"]
    context = system.CreateDefaultContext()
    np.testing.assert_allclose(system.GetOutputPort("sensors").Eval(context), [0.1, 0, 0, 0])
    np.testing.assert_allclose(system.GetOutputPort("device_state").Eval(context), [0.1, 0])
    np.testing.assert_allclose(system.GetOutputPort("object_state").Eval(context), [0.1, 0])
    # State outputs only: no direct feedthrough, so a hand may close the loop.
    assert not system.HasAnyDirectFeedthrough()


def test_update_matches_the_pure_tick():
    system = AdmittanceHapticInterface(seed=7)
    context = system.CreateDefaultContext()
    state = hf.initial_tick_state(0.0)
    noise = np.random.default_rng([7, 1, 0]).standard_normal((1000, 2))
    for k in range(5):
        context.SetTime(k * 1e-3)
        step(system, context, 20.0)
        state, sample = hf.admittance_tick(state, 20.0, noise[k, 0], noise[k, 1],
                                           system.params)
        np.testing.assert_array_equal(system.GetOutputPort("sensors").Eval(context), sample)
        np.testing.assert_array_equal(system.GetOutputPort("object_state").Eval(context),
                                      state[3:5])


def test_seed_changes_the_noise_only():
    a, b = AdmittanceHapticInterface(seed=1), AdmittanceHapticInterface(seed=1)
    ca, cb = a.CreateDefaultContext(), b.CreateDefaultContext()
    b.set_seed(cb, 2)
    step(a, ca, 1.0)
    step(b, cb, 1.0)
    sa, sb = a.GetOutputPort("sensors").Eval(ca), b.GetOutputPort("sensors").Eval(cb)
    assert sa[3] != sb[3]  # force noise differs
    assert sa[0] == sb[0]  # the encoder has no noise
    assert b.seed(cb) == 2


def simulate(force, duration, **kwargs):
    builder = DiagramBuilder()
    interface = builder.AddSystem(AdmittanceHapticInterface(**kwargs))
    source = builder.AddSystem(ConstantVectorSource([force]))
    builder.Connect(source.get_output_port(), interface.get_input_port(0))
    logs = {name: LogVectorOutput(interface.GetOutputPort(name), builder, 1e-3)
            for name in ("sensors", "device_state", "object_state")}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    return {name: log.FindLog(simulator.get_context()).data().T for name, log in logs.items()}


def test_stuck_below_breakaway_in_closed_loop():
    logs = simulate(10.0, 0.5)
    assert np.all(logs["object_state"] == 0.0)
    assert np.max(np.abs(logs["device_state"][:, 0])) < 1e-3  # the PD holds it (10 N / Kp)


def test_device_tracks_the_sliding_object():
    logs = simulate(20.0, 0.4)  # up to 1.9 m/s, faster than any hand
    accel = (20.0 - hf.FrictionParameters().kinetic_force) / 3.0
    obj = logs["object_state"]
    assert obj[-1, 1] == pytest.approx(accel * 0.4, rel=0.01)  # noisy force sensor
    # The PD loop's transient after the breakaway jump (~1.2 mm), then its damping error
    # b·v/Kp = 0.5 mm per m/s plus about a tick of motion.
    lag = np.abs(logs["device_state"][:, 0] - obj[:, 0])
    assert np.all(lag < 1.5e-3 + 0.5e-3 * np.abs(obj[:, 1]))
    sensors = logs["sensors"]
    assert np.mean(sensors[100:, 2]) == pytest.approx(accel, rel=0.02)  # accelerometer
    assert np.mean(sensors[100:, 3]) == pytest.approx(20.0, abs=0.02)  # force sensor
    # The encoder is quantised to 1 µm.
    np.testing.assert_allclose(sensors[:, 0] * 1e6, np.round(sensors[:, 0] * 1e6), atol=1e-6)


def test_non_finite_force_is_an_error():
    system = AdmittanceHapticInterface()
    context = system.CreateDefaultContext()
    with pytest.raises(ValueError, match="hand force is nan"):
        step(system, context, math.nan)


def test_set_initial_position_and_tick_state():
    system = AdmittanceHapticInterface(seed=3)
    context = system.CreateDefaultContext()
    step(system, context, 20.0)
    system.set_initial_position(context, 0.25)
    assert system.tick_state(context) == hf.initial_tick_state(0.25)
    assert system.seed(context) == 3  # kept
    np.testing.assert_array_equal(system.GetOutputPort("sensors").Eval(context),
                                  [0.25, 0, 0, 0])
    np.testing.assert_array_equal(system.GetOutputPort("device_state").Eval(context), [0.25, 0])
    np.testing.assert_array_equal(system.GetOutputPort("object_state").Eval(context), [0.25, 0])
    # The outputs follow the tick state after an update too.
    step(system, context, 20.0)
    state = system.tick_state(context)
    np.testing.assert_array_equal(system.GetOutputPort("device_state").Eval(context), state[:2])
    np.testing.assert_array_equal(system.GetOutputPort("object_state").Eval(context),
                                  state[3:5])
    assert system.GetOutputPort("sensors").Eval(context)[0] == state[6]


def test_contexts_simulated_at_once_do_not_share_state():
    """Issue 13: one system, two contexts with other seeds, stepped in turn and in two
    threads, give the runs each gives alone; the system object keeps no run state."""
    import threading

    system = AdmittanceHapticInterface()
    attributes = {k: id(v) for k, v in vars(system).items()}  # (ids: no extra references)

    def run_alone(seed, ticks=2500):
        context = system.CreateDefaultContext()
        system.set_seed(context, seed)
        rows = []
        for k in range(ticks):
            context.SetTime(k * 1e-3)
            step(system, context, 18.0 * math.sin(k / 200.0))
            rows.append(system.GetOutputPort("sensors").Eval(context).copy())
        return np.array(rows)

    alone = {seed: run_alone(seed) for seed in (1, 2)}
    # Interleaved: tick k of seed 1, tick k of seed 2, ... (crossing noise blocks at 1000).
    contexts = {seed: system.CreateDefaultContext() for seed in (1, 2)}
    rows = {1: [], 2: []}
    for seed, context in contexts.items():
        system.set_seed(context, seed)
    for k in range(2500):
        for seed, context in contexts.items():
            context.SetTime(k * 1e-3)
            step(system, context, 18.0 * math.sin(k / 200.0))
            rows[seed].append(system.GetOutputPort("sensors").Eval(context).copy())
    for seed in (1, 2):
        np.testing.assert_array_equal(np.array(rows[seed]), alone[seed])
    results = {}
    threads = [threading.Thread(target=lambda s=s: results.__setitem__(s, run_alone(s)))
               for s in (1, 2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for seed in (1, 2):
        np.testing.assert_array_equal(results[seed], alone[seed])
    assert {k: id(v) for k, v in vars(system).items()} == attributes


def test_two_forced_updates_at_one_time_draw_two_noise_samples():
    """The noise is indexed by the update counter, not by the time: a second update at
    the same time takes the next sample (the old round(t / period) reused the first)."""
    system = AdmittanceHapticInterface(seed=7)
    context = system.CreateDefaultContext()
    noise = np.random.default_rng([7, 1, 0]).standard_normal((2, 2))
    state = hf.initial_tick_state(0.0)
    forces = []
    for k in range(2):  # both at t = 0
        step(system, context, 20.0)
        state, sample = hf.admittance_tick(state, 20.0, noise[k, 0], noise[k, 1],
                                           system.params)
        np.testing.assert_array_equal(system.GetOutputPort("sensors").Eval(context), sample)
        forces.append(sample[3])
    assert forces[0] != forces[1]  # the force sensor saw two noise samples
    assert system.updates(context) == 2


def test_a_periodic_run_counts_updates_as_time_over_period():
    """In a simulation from t = 0 the counter is round(t / period) at every update, so the
    noise sequence is the one the time-indexed noise gave (across a noise block too)."""
    builder = DiagramBuilder()
    interface = builder.AddSystem(AdmittanceHapticInterface(seed=5))
    source = builder.AddSystem(ConstantVectorSource([16.0]))
    builder.Connect(source.get_output_port(), interface.get_input_port(0))
    log = LogVectorOutput(interface.GetOutputPort("sensors"), builder, 1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    period = interface.params.period
    off = []  # steps whose end time t does not have round(t / period) updates behind it

    def monitor(root):
        t = root.get_time()
        if interface.updates(root) != round(t / period):
            off.append(t)
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(1.2)
    context = simulator.get_context()
    ticks = round(1.2 / period)  # the updates at 0, 1 ms, ..., 1.199 s
    assert interface.updates(context) == ticks and not off
    state, samples = hf.initial_tick_state(0.0), []
    for k in range(ticks):
        state, sample = hf.admittance_tick(state, 16.0, *AdmittanceHapticInterface.noise(5, k),
                                           interface.params)
        samples.append(sample)
    logged = log.FindLog(context).data().T
    # the sample logged at k ms shows k updates
    np.testing.assert_array_equal(logged[1:], np.array(samples[:len(logged) - 1]))
    assert interface.tick_state(interface.GetMyContextFromRoot(context)) == state


def test_unconnected_and_zero_assistance_run_alike_in_a_diagram():
    runs = {}
    for connect in (False, True):
        builder = DiagramBuilder()
        interface = builder.AddSystem(AdmittanceHapticInterface(seed=2))
        hand = builder.AddSystem(ConstantVectorSource([18.0]))
        builder.Connect(hand.get_output_port(), interface.GetInputPort("hand_force"))
        if connect:
            zero = builder.AddSystem(ConstantVectorSource([0.0, 0.0]))
            builder.Connect(zero.get_output_port(), interface.GetInputPort("assistance"))
        log = LogVectorOutput(interface.GetOutputPort("sensors"), builder, 1e-3)
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(0.3)
        runs[connect] = log.FindLog(simulator.get_context()).data()
    np.testing.assert_array_equal(runs[False], runs[True])
    assert np.ptp(runs[False][0]) > 0.01  # it moved: the run did something


def test_set_seed_takes_either_context_a_generator_and_restarts_the_noise():
    from pydrake.common import RandomGenerator

    builder = DiagramBuilder()
    system = builder.AddSystem(AdmittanceHapticInterface(seed=1))
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    own = system.GetMyMutableContextFromRoot(root)
    system.get_input_port(0).FixValue(own, [1.0])
    step(system, own, 1.0)
    assert system.updates(root) == 1
    system.set_seed(root, 9)  # the root context is accepted
    assert system.seed(own) == 9 and system.updates(own) == 0
    system.set_seed(own, RandomGenerator(4))  # one draw is the seed
    assert system.seed(own) == RandomGenerator(4)()
    # The next update takes the new seed's first sample, as a fresh context's first does.
    fresh_system = AdmittanceHapticInterface(seed=RandomGenerator(4)())
    fresh = fresh_system.CreateDefaultContext()
    step(system, own, 1.0)
    step(fresh_system, fresh, 1.0)
    force_sensor = [s.GetOutputPort("sensors").Eval(c)[3]
                    for s, c in ((system, own), (fresh_system, fresh))]
    assert force_sensor[0] == force_sensor[1]
    for bad in (-1, 2**53, 1.5, True):
        with pytest.raises(ValueError, match="seed"):
            system.set_seed(own, bad)
    with pytest.raises(ValueError, match="seed"):
        AdmittanceHapticInterface(seed=-1)
