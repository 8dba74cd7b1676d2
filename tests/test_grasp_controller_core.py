"""The grasp controller's pure core: hold, pre-shape, close on time, the fallback."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intentsim.systems.prosthesis import grasp_controller_core as core
from intentsim.systems.prosthesis import prosthetic_hand_core as hand
from intentsim.systems.prosthesis.reach_kinematics import minimum_jerk_progress
from intentsim.systems.prosthesis.scene import make_scene

SCENE = make_scene(["cup", "card"], [[-0.1, 0.0, -0.1], [0.1, 0.0, -0.1]],
                   grasps=["power", "lateral"], widths=[0.07, 0.01])
HAND = hand.HandParams()
PLAN = core.GraspPlan.of(SCENE, HAND)
# The open hand's rules (no pre-close: the tests of the pre-close set it)
PARAMS = core.GraspControllerParams(confidence=0.6, closing_margin=0.0, close_distance=0.05,
                                    approach_distance=np.inf, timing="estimate",
                                    preclose_clearance=np.inf)
FAR = [0.0, 0.0, 0.3]


def test_plan_lead_times_are_the_hands():
    # from 0.10 to 0.07 + 5 mm: 0.025 m at full speed minus nothing (tolerance < knee)
    expected = (0.03 - 0.00625) / 0.125 + 0.05 * math.log(0.00625 / 0.005)
    assert PLAN.leads[0] == pytest.approx(expected)
    assert list(PLAN.grasps) == [0, 2]


def run(stream, params=PARAMS):
    state, out = core.ControllerState(), []
    for p, k, tta, palm in stream:
        state = core.controller_step(state, p, [k], tta, palm, PLAN, params)
        out.append(core.commands(state, PLAN, params))
    return out


def test_holds_open_and_unshaped_while_undecided():
    stream = [([0.5, 0.5], -1, 1.0, FAR), ([0.55, 0.45], 0, 0.01, FAR),  # below confidence
              ([np.nan, 1.0], 0, 0.01, FAR)]
    assert run(stream) == [(-1.0, 0.1)] * 3


def test_closes_at_the_predicted_time_on_a_hand_made_stream():
    dt = 1 / 30
    lead = PLAN.leads[1]
    times = np.arange(0, 1.5, dt)
    t_arrive = 1.4
    stream = [([0.1, 0.9], 1, t_arrive - t, FAR) for t in times]
    out = run(stream)
    closing = [i for i, (_, a) in enumerate(out) if a < 0.1]
    first = closing[0]
    assert out[0] == (2.0, 0.1)  # pre-shaped at once, still open
    assert t_arrive - times[first] <= lead < t_arrive - times[first - 1]
    assert all(o == (2.0, 0.01) for o in out[first:])  # committed


def test_margin_closes_earlier():
    times = np.arange(0, 1.5, 1 / 30)
    stream = [([0.1, 0.9], 1, 1.4 - t, FAR) for t in times]
    late = next(i for i, (_, a) in enumerate(run(stream)) if a < 0.1)
    early_params = core.GraspControllerParams(0.6, 0.2, 0.05, np.inf, timing="estimate",
                                              preclose_clearance=np.inf)
    early = next(i for i, (_, a) in enumerate(run(stream, early_params)) if a < 0.1)
    assert late - early == 6  # 0.2 s at 30 Hz


def test_approach_gate_waits_for_the_palm():
    gated = core.GraspControllerParams(0.6, 0.0, 0.05, approach_distance=0.1,
                                       timing="estimate", preclose_clearance=np.inf)
    assert run([([0, 1], 1, 0.1, FAR)], gated) == [(2.0, 0.1)]  # due, but 0.3 m away
    near = [0.1, 0.0, -0.1 + 0.09]
    assert run([([0, 1], 1, 0.1, near)], gated) == [(2.0, 0.01)]
    assert run([([0, 1], 1, 0.1, [np.nan] * 3)], gated) == [(2.0, 0.1)]  # fails closed
    # a dropout keeps the gate where the palm was last seen
    stream = [([0, 1], 1, 1.0, near), ([0, 1], 1, 0.1, [np.nan] * 3)]
    assert run(stream, gated) == [(2.0, 0.1), (2.0, 0.01)]
    stream = [([0, 1], 1, 1.0, FAR), ([0, 1], 1, 0.1, [np.nan] * 3)]
    assert run(stream, gated) == [(2.0, 0.1), (2.0, 0.1)]
    # without a gate the timed closure needs no palm (a dropout does not delay it)
    assert run([([0, 1], 1, 0.1, [np.nan] * 3)], PARAMS) == [(2.0, 0.01)]


def test_nan_time_never_closes_and_fallback_closes_by_distance():
    near = [0.1, 0.0, -0.1 + 0.04]  # 4 cm from the card
    assert run([([0, 1], 1, np.nan, near)]) == [(2.0, 0.1)]
    assert run([([0, 1], 1, -1.0, FAR)]) == [(2.0, 0.1)]
    assert run([([0, 1], 1, -1.0, [np.nan] * 3)]) == [(2.0, 0.1)]
    assert run([([0, 1], 1, -1.0, near)]) == [(2.0, 0.01)]


def test_reshapes_to_a_new_leading_item_until_closing():
    stream = [([0.9, 0.1], 0, 5.0, FAR), ([0.5, 0.5], -1, 5.0, FAR),
              ([0.1, 0.9], 1, 5.0, FAR)]
    assert run(stream) == [(0.0, 0.1), (0.0, 0.1), (2.0, 0.1)]


def test_bad_params_name_the_field():
    with pytest.raises(ValueError, match="confidence"):
        core.GraspControllerParams(confidence=1.5).validate()
    with pytest.raises(ValueError, match="close_distance"):
        core.GraspControllerParams(close_distance=-1).validate()


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True), st.sampled_from([-1, 0, 1, 2, np.nan]),
                          st.one_of(st.floats(-2, 5), st.just(np.nan))), max_size=30))
def test_commands_are_never_nan(frames):
    state = core.ControllerState()
    for p0, k, tta in frames:
        state = core.controller_step(state, [p0, 1 - p0 if math.isfinite(p0) else p0], [k],
                                     tta, FAR, PLAN, PARAMS)
        grip, aperture = core.commands(state, PLAN, PARAMS)
        assert grip in (-1.0, 0.0, 2.0) and aperture in (0.1, 0.07, 0.01)


# -- the pre-close and the efference copy ------------------------------------------

PRECLOSE = dataclasses.replace(PARAMS, preclose_clearance=0.02)


def test_preclose_waits_for_the_grip_then_closes_to_the_clearance():
    # confident on the card (lateral grip, 1 cm) and never due: open while the 0.5 s
    # pattern switch runs on the open hand, then the card's width + 2 cm
    stream = [([0.05, 0.95], 1, 5.0, FAR)] * 30
    out = run(stream, PRECLOSE)
    switched = [i for i, (_, aperture) in enumerate(out) if aperture < 0.1]
    assert out[0] == (2.0, 0.1) and switched and switched[0] == 15  # 15 frames = 0.5 s
    assert all(aperture == pytest.approx(0.03) for _, aperture in out[15:])
    assert run(stream, PARAMS)[-1] == (2.0, 0.1)  # .inf: open until it closes


def test_the_efference_copy_is_the_hand_under_the_held_commands():
    stream = [([0.05, 0.95], 1, 5.0, FAR)] * 25 + [([0.95, 0.05], 0, 5.0, FAR)] * 30
    state, held, real = core.ControllerState(), (-1.0, 0.1), hand.open_hand(HAND)
    for p, k, tta, palm in stream:
        state = core.controller_step(state, p, [k], tta, palm, PLAN, PRECLOSE)
        real = hand.step(real, *held, PLAN.period, HAND)
        held = core.commands(state, PLAN, PRECLOSE)
        assert state.hand_state == real
    # the switch to the cup's power grip reopened the hand first, then pre-closed it
    assert real.grip == 0 and held == (0.0, pytest.approx(0.09))


def test_a_preclosed_hand_closes_later_by_its_shorter_lead():
    # t_a counts down from 2 s: pre-closed, the close starts when t_a reaches the lead
    # from 3 cm to within 5 mm of the card's 1 cm, not the open hand's
    frames = 60
    stream = [([0.05, 0.95], 1, 2.0 - i / 30, FAR) for i in range(frames)]
    due = {}
    for name, params in (("open", PARAMS), ("preclosed", PRECLOSE)):
        state = core.ControllerState()
        for i, (p, k, tta, palm) in enumerate(stream):
            before = state.hand_state
            state = core.controller_step(state, p, [k], tta, palm, PLAN, params)
            if state.closing_item == 1:
                due[name] = (i, before)
                break
    lead = hand.time_to_reach(0.03, 0.01, core.CLOSED_TOLERANCE, HAND)
    assert lead < PLAN.leads[1] / 2
    i, _ = due["preclosed"]
    assert 2.0 - i / 30 <= lead < 2.0 - (i - 1) / 30
    i, _ = due["open"]
    assert 2.0 - i / 30 <= PLAN.leads[1] < 2.0 - (i - 1) / 30


def test_preclose_clearance_is_validated():
    core.GraspControllerParams(preclose_clearance=math.inf).validate()
    for bad in (0.0, core.CLOSED_TOLERANCE, -0.01, math.nan):
        with pytest.raises(ValueError, match="preclose_clearance"):
            core.GraspControllerParams(preclose_clearance=bad).validate()


# -- the kinematic timing (Lee's tau) ----------------------------------------------

CARD = np.array([0.1, 0.0, -0.1])


def approach(speed, start_gap, frames, dt=1 / 30, direction=(0.0, 0.0, 1.0)):
    """Palms moving at constant ``speed`` straight at the card, ``start_gap`` away."""
    u = np.asarray(direction) / np.linalg.norm(direction)
    return [CARD + u * (start_gap - speed * dt * i) for i in range(frames)]


def test_tau_of_a_constant_speed_approach_is_distance_over_speed():
    palms = approach(0.5, 0.30, 6)  # 0.5 m/s from 0.30 m; now 0.30 - 5/60 away
    d = 0.30 - 0.5 * 5 / 30
    assert core.time_to_contact(palms, CARD, 1 / 30) == pytest.approx(d / 0.5, rel=1e-12)
    # the gap to the object's face: contact_distance off the distance
    assert core.time_to_contact(palms, CARD, 1 / 30, 0.04) == pytest.approx((d - 0.04) / 0.5)
    sideways = approach(0.25, 0.2, 4, direction=(1.0, 0.5, 2.0))
    assert core.time_to_contact(sideways, CARD, 1 / 30) == pytest.approx(
        (0.2 - 0.25 * 3 / 30) / 0.25)


def test_tau_without_approach_or_data():
    receding = approach(-0.2, 0.3, 5)
    assert core.time_to_contact(receding, CARD, 1 / 30) == math.inf
    assert core.time_to_contact(approach(0.0, 0.3, 5), CARD, 1 / 30) == math.inf
    assert math.isnan(core.time_to_contact(approach(0.5, 0.3, 1), CARD, 1 / 30))
    touching = approach(0.5, 0.05, 4)  # past the face: the gap is closed
    assert core.time_to_contact(touching, CARD, 1 / 30, 0.04) == 0.0


def test_tau_skips_dropouts_and_holds_on_a_dropout_now():
    palms = approach(0.5, 0.30, 6)
    with_gap = [p if i not in (1, 3) else np.full(3, np.nan) for i, p in enumerate(palms)]
    assert core.time_to_contact(with_gap, CARD, 1 / 30) == pytest.approx(
        core.time_to_contact(palms, CARD, 1 / 30))
    assert math.isnan(core.time_to_contact(palms[:-1] + [np.full(3, np.nan)], CARD, 1 / 30))
    only_now = [np.full(3, np.nan)] * 5 + palms[-1:]
    assert math.isnan(core.time_to_contact(only_now, CARD, 1 / 30))


KINEMATIC = core.GraspControllerParams(confidence=0.6, closing_margin=0.0,
                                       close_distance=0.05, approach_distance=np.inf,
                                       timing="kinematic", tau_window=4, tau_gain=1.0,
                                       contact_distance=0.0, preclose_clearance=np.inf)


def test_kinematic_timing_closes_on_tau_not_on_the_estimate():
    dt, speed = 1 / 30, 0.3
    lead = PLAN.leads[1]  # the card: the longest lead
    palms = approach(speed, 0.5, 60)
    # the estimate says "far" (5 s) or "not estimated" (-1): only tau decides
    for tta in (5.0, -1.0):
        out = run([([0.1, 0.9], 1, tta, p) for p in palms], KINEMATIC)
        first = next(i for i, (_, a) in enumerate(out) if a < 0.1)
        gap = [0.5 - speed * dt * i for i in range(60)]
        assert gap[first] / speed <= lead < gap[first - 1] / speed
        assert first >= KINEMATIC.tau_window - 1  # needs its window of frames
        assert all(o == (2.0, 0.01) for o in out[first:])
    decelerating = dataclasses.replace(KINEMATIC, tau_gain=2.0)  # arrives at 2 tau: later
    out2 = run([([0.1, 0.9], 1, 5.0, p) for p in palms], decelerating)
    assert next(i for i, (_, a) in enumerate(out2) if a < 0.1) > first


def test_kinematic_never_closes_on_nan_and_holds_through_dropouts():
    palms = approach(0.3, 0.5, 60)
    nan_tta = [([0.1, 0.9], 1, np.nan, p) for p in palms]
    assert all(a == 0.1 for _, a in run(nan_tta, KINEMATIC))
    blind = [([0.1, 0.9], 1, 5.0, np.full(3, np.nan)) for _ in palms]
    assert all(a == 0.1 for _, a in run(blind, KINEMATIC))
    # a dropout on every other frame: still closes, on a finite frame, near the same time
    clean = run([([0.1, 0.9], 1, 5.0, p) for p in palms], KINEMATIC)
    holey = run([([0.1, 0.9], 1, 5.0, p if i % 2 else np.full(3, np.nan))
                 for i, p in enumerate(palms)], KINEMATIC)
    first = next(i for i, (_, a) in enumerate(clean) if a < 0.1)
    first_holey = next(i for i, (_, a) in enumerate(holey) if a < 0.1)
    assert first_holey % 2 == 1 and abs(first_holey - first) <= 1


def test_fused_takes_the_later_of_estimate_and_tau():
    fused = dataclasses.replace(KINEMATIC, timing="fused")
    palms = approach(0.3, 0.5, 60)
    tau_only = next(i for i, (_, a) in enumerate(
        run([([0.1, 0.9], 1, -1.0, p) for p in palms], fused)) if a < 0.1)
    late_estimate = next(i for i, (_, a) in enumerate(
        run([([0.1, 0.9], 1, 5.0, p) for p in palms[:40]] +
            [([0.1, 0.9], 1, 0.0, p) for p in palms[40:]], fused)) if a < 0.1)
    assert late_estimate == max(tau_only, 40)  # the estimate holds it until frame 40
    early_estimate = next(i for i, (_, a) in enumerate(
        run([([0.1, 0.9], 1, 0.0, p) for p in palms], fused)) if a < 0.1)
    assert early_estimate == tau_only  # tau holds it although the estimate says "now"


def test_bad_timing_params_name_the_field():
    for field, value in (("timing", "psychic"), ("tau_window", 1), ("tau_gain", 0.0),
                         ("contact_distance", -0.1)):
        with pytest.raises(ValueError, match=field):
            dataclasses.replace(core.GraspControllerParams(), **{field: value}).validate()


def test_kinematic_backstop_closes_a_hand_at_rest_by_the_object():
    at_rest = [CARD + [0.0, 0.0, 0.045]] * 5  # stopped 5 mm short of contact: tau = inf
    assert core.time_to_contact(at_rest, CARD, 1 / 30, 0.04) == math.inf
    assert run([([0.1, 0.9], 1, 5.0, p) for p in at_rest], KINEMATIC)[-1] == (2.0, 0.01)
    far = [CARD + [0.0, 0.0, 0.2]] * 5
    assert run([([0.1, 0.9], 1, 5.0, p) for p in far], KINEMATIC)[-1] == (2.0, 0.1)


# -- the minimum-jerk timing ------------------------------------------------------

def test_minimum_jerk_progress_hand_values():
    s = minimum_jerk_progress(np.array([0.0, 0.25, 0.5, 1.0]))
    # 0.25^3 (10 - 3.75 + 0.375) = 0.015625 * 6.625
    np.testing.assert_allclose(s, [0.0, 0.103515625, 0.5, 1.0])


def minimum_jerk_palms(onset, duration, standoff, amplitude, frames, period=1 / 30,
                       direction=(0.0, 0.6, 0.8)):
    """Palms of a straight minimum-jerk reach toward the origin, stopping ``standoff``
    short of it, from rest (``amplitude`` farther) at time ``onset``."""
    times = np.arange(frames) * period
    phase = np.clip((times - onset) / duration, 0.0, 1.0)
    gap = standoff + amplitude * (1.0 - minimum_jerk_progress(phase))
    return gap[:, None] * np.asarray(direction)


@settings(max_examples=25, deadline=None)
@given(onset=st.floats(0.0, 0.5), duration=st.floats(1.0, 4.0),
       standoff=st.floats(0.02, 0.06), amplitude=st.floats(0.2, 0.5),
       phase=st.floats(0.4, 0.95))
def test_minimum_jerk_fit_of_an_exact_reach_is_its_time_to_arrive(onset, duration, standoff,
                                                                  amplitude, phase):
    now = int(round((onset + phase * duration) * 30))
    palms = minimum_jerk_palms(onset, duration, standoff, amplitude, now + 1)[-90:]
    expected = onset + duration - now / 30
    assert core.minimum_jerk_time_to_arrive(palms, [0, 0, 0], 1 / 30) == pytest.approx(
        expected, abs=2e-3)


def test_minimum_jerk_fit_skips_dropouts_and_knows_when_it_cannot_tell():
    palms = minimum_jerk_palms(0.2, 2.0, 0.04, 0.4, 61)
    clean = core.minimum_jerk_time_to_arrive(palms, [0, 0, 0], 1 / 30)
    assert clean == pytest.approx(0.2, abs=2e-3)
    holed = palms.copy()
    holed[[20, 21, 40]] = np.nan
    assert core.minimum_jerk_time_to_arrive(holed, [0, 0, 0], 1 / 30) == pytest.approx(
        0.2, abs=2e-3)
    holed[-1] = np.nan  # no palm now: the fit of the frames before still says when
    assert core.minimum_jerk_time_to_arrive(holed, [0, 0, 0], 1 / 30) == pytest.approx(
        0.2, abs=2e-3)
    assert math.isnan(core.minimum_jerk_time_to_arrive(palms[-9:], [0, 0, 0], 1 / 30))
    still = np.repeat(palms[:1], 30, axis=0)  # at rest, not approaching
    assert math.isnan(core.minimum_jerk_time_to_arrive(still, [0, 0, 0], 1 / 30))
    arrived = minimum_jerk_palms(0.0, 1.0, 0.04, 0.4, 60)  # at rest at the object
    assert core.minimum_jerk_time_to_arrive(arrived, [0, 0, 0], 1 / 30) == pytest.approx(
        0.0, abs=1e-6)


def test_minimum_jerk_timing_closes_at_the_lead_and_has_no_distance_backstop():
    card = PLAN.positions[1]
    params = dataclasses.replace(PARAMS, timing="minimum_jerk", fit_window=90,
                                 close_distance=0.5)  # a backstop that would close at once
    reach = card + minimum_jerk_palms(0.0, 2.0, 0.04, 0.4, 61)
    state, closed_at = core.ControllerState(), None
    for i, palm in enumerate(reach):
        state = core.controller_step(state, [0.05, 0.95], [1], -1.0, palm, PLAN, params)
        if closed_at is None and state.closing_item == 1:
            closed_at = i
    assert len(state.palms) == closed_at + 1  # the whole reach so far (< 90 frames)
    remaining = 2.0 - closed_at / 30
    assert remaining <= PLAN.leads[1] < remaining + 1 / 30 + 2e-3


def test_fit_window_is_validated_and_sets_the_history():
    assert core.GraspControllerParams(timing="minimum_jerk", fit_window=45).history_frames == 45
    assert core.GraspControllerParams(timing="kinematic", tau_window=6).history_frames == 6
    for bad in (9, 10.5, True):
        with pytest.raises(ValueError, match="fit_window"):
            core.GraspControllerParams(fit_window=bad).validate()


def test_an_item_wider_than_the_hand_opens_is_a_clear_error():
    wide = make_scene(["crate", "card"], [[-0.1, 0.0, -0.1], [0.1, 0.0, -0.1]],
                      grasps=["power", "lateral"], widths=[0.12, 0.01])
    with pytest.raises(ValueError, match=r"'crate' is 0.120 m wide.*max_aperture 0.100"):
        core.GraspPlan.of(wide, HAND)
    assert core.GraspPlan.of(wide, dataclasses.replace(HAND, max_aperture=0.15)).widths[0] == 0.12


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.one_of(st.floats(-1.0, 1.0), st.just(math.nan), st.just(math.inf)),
                         min_size=3, max_size=3), min_size=0, max_size=40))
def test_minimum_jerk_fit_of_any_palms_is_nan_or_a_time_within_bounds(palms):
    value = core.minimum_jerk_time_to_arrive(np.array(palms, dtype=float).reshape(-1, 3),
                                             [0.0, 0.0, 0.0], 1 / 30)
    assert math.isnan(value) or 0.0 <= value <= 10.0


def test_a_close_committed_on_a_preclosed_hand_of_another_grip_reopens_switches_closes():
    # pre-closed on the card (lateral), then the cup (power) is due at once: the hand must
    # reopen to the switch's aperture, switch, and close on the cup (not stall half open)
    params = dataclasses.replace(PARAMS, preclose_clearance=0.05)
    stream = [([0.05, 0.95], 1, 5.0, FAR)] * 45 + [([0.95, 0.05], 0, 0.1, FAR)] * 60
    state, held, real = core.ControllerState(), (-1.0, 0.1), hand.open_hand(HAND)
    committed = None
    for i, (p, k, tta, palm) in enumerate(stream):
        state = core.controller_step(state, p, [k], tta, palm, PLAN, params)
        real = hand.step(real, *held, PLAN.period, HAND)
        held = core.commands(state, PLAN, params)
        assert state.hand_state == real  # the copy follows the hand after the commit too
        if committed is None and state.closing_item == 0:
            committed = i
            assert real.aperture < HAND.switch_min_aperture  # committed while pre-closed
    assert committed is not None
    assert real.grip == 0 and real.aperture == pytest.approx(0.07, abs=core.CLOSED_TOLERANCE)


def test_the_lead_of_a_preclosed_hand_of_another_grip_counts_the_reopening_and_switch():
    preclosed = hand.HandState(aperture=0.06, grip=2)  # lateral, pre-closed on the card
    lead = PLAN.lead(0, preclosed)  # the cup: power
    reopen = hand.time_to_reach(0.06, 0.1, 0.1 - HAND.switch_min_aperture, HAND)
    close = hand.time_to_reach(HAND.switch_min_aperture, 0.07, core.CLOSED_TOLERANCE, HAND)
    assert lead == pytest.approx(reopen + HAND.switch_time + close)
    assert PLAN.lead(1, preclosed) == pytest.approx(
        hand.time_to_reach(0.06, 0.01, core.CLOSED_TOLERANCE, HAND))
