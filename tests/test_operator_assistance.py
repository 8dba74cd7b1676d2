"""The operator's response to an assisted object (issue 15): what it feels, pure core."""

import dataclasses
import math

import pytest

from intentsim.systems.teleop import operator_planning as op

P = op.OperatorParameters()


def transport_seed():
    return next(s for s in range(100) if op.sample_task(s, 0, 0.0, P)["phase"] == op.TRANSPORT)


def test_an_early_slip_is_felt_as_less_friction_and_the_push_lightens():
    seed = transport_seed()
    s = op.initial_state(seed, 0.0, 0.0, P)
    d = math.copysign(1.0, s.task.goal)
    assert s.friction_scale == 1.0
    t = 0.04  # the push has crept to a few newtons only
    push = abs(op.intended_push(s, t))
    assert push < P.surprise_ratio * P.breakaway_force
    s = op.planner_step(s, seed, t, 0.0, 0.05 * d, P)  # and yet it slips
    assert s.mode == op.MODE_SLIP
    assert s.friction_scale == pytest.approx(push / P.breakaway_force)
    assert s.push.level == pytest.approx(s.task.push_target * s.friction_scale)
    s = op.planner_step(s, seed, s.mode_end, 0.001 * d, 0.1 * d, P)
    missing = (1.0 - s.friction_scale) * s.friction_estimate
    assert s.mode == op.MODE_SUSTAIN
    assert s.push.level == pytest.approx(s.task.sustain_force - missing)


def test_a_normal_slip_surprises_nobody():
    seed = transport_seed()
    s = op.initial_state(seed, 0.0, 0.0, P)
    s = op.planner_step(s, seed, 1.0, 0.0, 0.05 * math.copysign(1.0, s.task.goal), P)
    assert s.mode == op.MODE_SLIP and s.friction_scale == 1.0
    assert s.push.level == s.task.push_target


def test_felt_friction_is_mean_push_less_mass_times_acceleration():
    s = dataclasses.replace(op.initial_state(0, 0.0, 0.0, P), mass_estimate=3.0,
                            felt=op.FeltWindow(t0=1.0, v0=0.2, push_sum=40.0, samples=5.0))
    # mean push 8 N, acceleration (0.3 - 0.2) / 0.1 = 1 m/s²: 8 - 3 = 5 N
    assert op.felt_friction(s, 1.1, 0.3, 1.0) == pytest.approx(5.0)
    assert op.felt_friction(s, 1.1, -0.3, -1.0) == pytest.approx(8.0 - 3.0 * (0.5 / 0.1))


def test_sliding_with_little_friction_rescales_and_back():
    seed = transport_seed()
    s = op.initial_state(seed, 0.0, 0.0, P)
    d = math.copysign(1.0, s.task.goal)
    s = op.planner_step(s, seed, 1.0, 0.0, 0.05 * d, P)  # a normal slip
    t, v = s.mode_end, 0.1
    s = op.planner_step(s, seed, t, 0.001 * d, v * d, P)  # sustain: the window starts
    push = s.task.sustain_force
    for _ in range(40):  # it accelerates as if friction were ~1 N: slippery
        t += 0.005
        v += 0.005 * (push - 1.0) / 3.0
        s = op.planner_step(s, seed, t, 0.01 * d, v * d, P)
        if s.friction_scale != 1.0:
            break
    assert s.friction_scale < P.surprise_ratio
