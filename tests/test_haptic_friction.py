"""Stick–slip friction, the virtual object, the device loop and the sensors (pure core)."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intentsim.systems.teleop import haptic_friction as hf

P = hf.FrictionParameters()
DT = 1e-3
G = 9.81


def test_paper_values():
    assert P.normal_force == pytest.approx(3.0 * G)
    assert P.breakaway_force == pytest.approx(0.5 * 3.0 * G)  # 14.715 N
    assert P.kinetic_force == pytest.approx(0.2 * 3.0 * G)  # 5.886 N


@pytest.mark.parametrize("force", [0.0, 5.0, -10.0, 14.7, -14.71])
def test_stuck_below_breakaway(force):
    x, v = 0.2, 0.0
    for _ in range(1000):
        x, v, a = hf.step_virtual_object(x, v, force, DT, P)
    assert (x, v, a) == (0.2, 0.0, 0.0)
    assert hf.friction_force(force, 0.0, P) == -force  # static friction cancels the push


def test_slides_above_breakaway_with_kinetic_friction():
    # From rest, 20 N: a = (20 - 5.886) / 3 exactly, x = a t²/2.
    x, v, a = 0.0, 0.0, 0.0
    for _ in range(100):
        x, v, a = hf.step_virtual_object(x, v, 20.0, DT, P)
    accel = (20.0 - 0.2 * 3 * G) / 3.0
    assert a == pytest.approx(accel)
    assert v == pytest.approx(accel * 0.1)
    assert x == pytest.approx(0.5 * accel * 0.1**2)
    assert hf.friction_force(20.0, v, P) == pytest.approx(-0.2 * 3 * G)


def test_breakaway_is_at_the_threshold():
    x, v, _ = hf.step_virtual_object(0.0, 0.0, P.breakaway_force, DT, P)
    assert v > 0  # the paper's f_st = 0 for f_h >= μs f_N
    x, v, _ = hf.step_virtual_object(0.0, 0.0, -P.breakaway_force, DT, P)
    assert v < 0


def test_stops_within_a_step_and_sticks():
    # Sliding at 0.1 m/s with no push: decelerates at μk g, stops after v/(μk g).
    v0 = 0.1
    decel = 0.2 * G
    t_stop = v0 / decel
    x, v = 0.0, v0
    steps = 0
    while v != 0.0:
        x, v, _ = hf.step_virtual_object(x, v, 0.0, DT, P)
        steps += 1
        assert v >= 0.0  # never reverses: no chattering around zero
    assert steps == math.ceil(t_stop / DT)
    assert x == pytest.approx(v0**2 / (2 * decel), rel=1e-12)  # exact stopping distance
    for _ in range(100):  # and stays stuck
        x2, v, _ = hf.step_virtual_object(x, 0.0, 3.0, DT, P)
        assert (x2, v) == (x, 0.0)


def test_reverses_when_the_push_exceeds_breakaway_against_the_motion():
    # Moving at +1 mm/s, pushed with -20 N: stops within the step, then slides back.
    x, v, a = hf.step_virtual_object(0.0, 1e-3, -20.0, DT, P)
    assert v < 0
    t_stop = 1e-3 * 3.0 / (20.0 + P.kinetic_force)
    back = (-20.0 + P.kinetic_force) / 3.0  # acceleration after the reversal
    expected_v = back * (DT - t_stop)
    assert v == pytest.approx(expected_v, rel=1e-9)
    assert a == pytest.approx((v - 1e-3) / DT)


def test_viscous_term_terminal_velocity():
    params = hf.FrictionParameters(viscous_coefficient=30.0)
    x, v = 0.0, 0.0
    for _ in range(5000):  # 5 s >> m/c = 0.1 s
        x, v, _ = hf.step_virtual_object(x, v, 20.0, DT, params)
    assert v == pytest.approx((20.0 - params.kinetic_force) / 30.0, rel=1e-9)
    assert hf.friction_force(20.0, v, params) == pytest.approx(-20.0)


def test_viscous_stop_time_closed_form():
    # m v' = -f_k - c v from v0: stops at t = (m/c) ln(1 + c v0 / f_k).
    params = hf.FrictionParameters(viscous_coefficient=50.0)
    v0 = 0.5
    expected = 3.0 / 50.0 * math.log1p(50.0 * v0 / params.kinetic_force)
    assert hf.time_to_stop(v0, -params.kinetic_force, 50.0, 3.0) == pytest.approx(expected)
    assert hf.time_to_stop(v0, 1.0, 50.0, 3.0) == math.inf
    # A force tiny against b|v| (the ratio overflows): the closed form's own limit, not NaN.
    tiny = 5e-324
    assert hf.time_to_stop(0.5, -tiny, 40.0, 3.0) == pytest.approx(
        3.0 / 40.0 * (math.log(40.0 * 0.5) - math.log(tiny)))
    assert hf.time_to_stop(0.5, -1e-3, 40.0, 3.0) == pytest.approx(
        3.0 / 40.0 * math.log1p(40.0 * 0.5 / 1e-3))


def test_constant_force_motion_hand_values():
    dx, v = hf.constant_force_motion(1.0, 6.0, 0.0, 3.0, 0.5)  # a = 2
    assert (dx, v) == (pytest.approx(0.5 + 0.25), pytest.approx(2.0))
    # Damped: v = v_inf + (v0 - v_inf) e^{-ct/m}, x = v_inf t + (m/c)(v0 - v_inf)(1 - e^{-ct/m})
    dx, v = hf.constant_force_motion(1.0, 6.0, 3.0, 3.0, 0.5)
    e = math.exp(-0.5)
    assert v == pytest.approx(2.0 + (1.0 - 2.0) * e)
    assert dx == pytest.approx(2.0 * 0.5 + (1.0 - 2.0) * (1 - e))


def test_bad_arguments():
    with pytest.raises(ValueError, match="kinetic coefficient"):
        hf.FrictionParameters(static_coefficient=0.1, kinetic_coefficient=0.2)
    with pytest.raises(ValueError, match="mass"):
        hf.FrictionParameters(mass=0.0)
    with pytest.raises(ValueError, match="non-finite"):
        hf.step_virtual_object(0.0, 0.0, math.nan, DT, P)
    with pytest.raises(ValueError, match="dt"):
        hf.step_virtual_object(0.0, 0.0, 1.0, 0.0, P)
    with pytest.raises(ValueError, match=">= 0"):
        hf.SensorParameters(force_noise=-1.0)
    with pytest.raises(ValueError, match="hand force"):
        hf.admittance_tick(hf.initial_tick_state(0.0), math.inf, 0.0, 0.0,
                           hf.InterfaceParameters())


@settings(max_examples=200, deadline=None)
@given(v0=st.floats(-2.0, 2.0), force=st.floats(-14.0, 14.0))
def test_below_breakaway_never_reverses(v0, force):
    """A push below the breakaway cannot reverse a sliding object: it stops and sticks."""
    x, v, _ = hf.step_virtual_object(0.0, v0, force, DT, P)
    assert v == 0.0 or math.copysign(1.0, v) == math.copysign(1.0, v0)
    assert math.isfinite(x)


@settings(max_examples=100, deadline=None)
@given(v0=st.floats(-1.0, 1.0), force=st.floats(-40.0, 40.0),
       viscous=st.floats(0.0, 100.0))
def test_energy_balance(v0, force, viscous):
    """Kinetic energy change never exceeds the work of the push (friction only dissipates)."""
    params = hf.FrictionParameters(viscous_coefficient=viscous)
    x, v, _ = hf.step_virtual_object(0.0, v0, force, DT, params)
    work = force * x
    assert 0.5 * 3.0 * (v * v - v0 * v0) <= work + 1e-12


def test_device_step_is_exact():
    params = hf.DeviceParameters()
    x, v, a = hf.step_device(0.0, 0.0, 15.0, 0.0, 0.1, params)
    lam = params.damping * 0.1 / params.mass
    v_inf = 15.0 / params.damping
    assert v == pytest.approx(v_inf * (1 - math.exp(-lam)))
    assert a == pytest.approx(v / 0.1)
    assert hf.position_loop_command(1.0, 0.0, 0.0, 0.0, 0.0, params) == params.force_limit


def test_sensors():
    assert hf.quantize(1.2345678e-3, 1e-6) == pytest.approx(1.235e-3)
    assert hf.quantize(0.123456789, 0.0) == 0.123456789
    assert hf.velocity_filter_gain(0.0, DT) == 1.0
    alpha = hf.velocity_filter_gain(100.0, DT)
    assert alpha == pytest.approx(DT / (DT + 1 / (2 * math.pi * 100)))


def test_admittance_loop_tracks_the_virtual_object():
    """A spring-like hand drags the object; the device follows it within a millimetre."""
    params = hf.InterfaceParameters(sensors=hf.SensorParameters(accelerometer_noise=0.0,
                                                                force_noise=0.0))
    state = hf.initial_tick_state(0.0)
    worst = 0.0
    for k in range(2000):
        target = 0.2 * min(k * DT, 1.0)
        force = 500.0 * (target - state[0]) - 30.0 * state[1]
        state, sample = hf.admittance_tick(state, force, 0.0, 0.0, params)
        worst = max(worst, abs(state[0] - state[3]))
        assert sample[3] == force  # noiseless force sensor
    assert worst < 1e-3
    assert state[3] > 0.15  # the object was dragged (past the 14.7 N breakaway)
    assert state[4] == 0.0  # and is stuck again at the end


def test_tick_coefficients_give_the_same_tick():
    params = hf.InterfaceParameters(sensors=hf.SensorParameters(velocity_cutoff_hz=50.0))
    coefficients = hf.tick_coefficients(params)
    assert coefficients.breakaway_force == params.friction.breakaway_force
    assert coefficients.velocity_alpha == hf.velocity_filter_gain(50.0, params.period)
    a = b = hf.initial_tick_state(0.0)
    for force in (20.0, 20.0, -3.0, 0.0, 16.0):
        (a, sample_a), (b, sample_b) = (hf.admittance_tick(a, force, 0.3, -0.2, params),
                                        hf.admittance_tick(b, force, 0.3, -0.2, coefficients))
        assert a == b and sample_a == sample_b
    params.period = 0.0
    with pytest.raises(ValueError, match="period"):
        hf.tick_coefficients(params)
