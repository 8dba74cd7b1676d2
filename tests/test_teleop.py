"""The teleoperation diagram end to end (short runs)."""

import dataclasses

import numpy as np
import pytest

from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import (
    build_teleop_diagram,
    logged_signal_names,
    phase_segments,
    simulate_teleop,
    symbol_events,
)
from intentsim.systems.teleop import symbolize as sym


@pytest.fixture(scope="module")
def short_run():
    scenario = dataclasses.replace(ts.TeleopScenario(), duration=4.0, log_period=0.001)
    return simulate_teleop(build_teleop_diagram(scenario))


def test_builds_with_named_ports_and_no_algebraic_loop():
    built = build_teleop_diagram(ts.TeleopScenario())
    diagram, loggers = built.diagram, built.loggers
    names = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    assert {"hand_force", "sensors", "device_state", "object_state", "true_phase", "task",
            "task_index", "symbol", "symbol_count", "phase_probabilities", "predicted_phase",
            "log_likelihoods"} <= names
    assert set(loggers) == {"signals", "symbols"}
    layout = dict(logged_signal_names(diagram))
    assert layout["sensors"] == 4 and layout["predicted_phase"] == 1
    assert sum(layout.values()) == loggers["signals"].get_input_port().size()
    assert "classifier" in diagram.GetGraphvizString()
    context = diagram.CreateDefaultContext()
    diagram.GetOutputPort("hand_force").Eval(context)  # evaluates without a loop


def test_end_to_end(short_run):
    run = short_run
    assert run.times[0] == 0.0 and run.times[-1] == pytest.approx(4.0)
    assert run.symbols.size > 10
    assert np.all(np.diff(run.symbol_times) > 0)
    assert np.all((run.symbols >= 0) & (run.symbols < 256))
    # The symbols are those of the logged sensors (the symbolizer reads the previous tick;
    # the last logged row, at the end time, is never classified: no update runs there).
    expected = sym.symbolize(run.times[:-1], run["sensors"][:-1], sym.TABLE_I_THRESHOLDS,
                             sym.TABLE_I_HYSTERESIS, relative_position=0)
    np.testing.assert_array_equal(run.symbols, [s for _, s in expected])
    predicted = run["predicted_phase"]
    assert set(np.unique(predicted)) <= {-1.0, 0.0, 1.0}
    # Undecided until the shortest window (the paper's 8 symbols) has arrived, decided from
    # then on (the decision is logged two ticks after the symbol). How often it is right is
    # the evaluation's business (tests/test_teleop_evaluation.py, 3 minutes).
    shortest = min(run.scenario.classifier.windows)
    assert shortest == 8
    first = run.symbol_times[shortest - 1] + 0.002
    decided = predicted >= 0
    np.testing.assert_array_equal(decided, run.times >= first - 1e-9)
    assert np.any(predicted[decided] == run["true_phase"][decided])
    assert np.all(np.isfinite(run["log_likelihoods"]))
    np.testing.assert_allclose(run["phase_probabilities"].sum(axis=1), 1.0)
    # The object moved and the device followed it.
    x = run["object_state"][:, 0]
    assert np.ptp(x) > 0.1
    assert np.max(np.abs(run["device_state"][:, 0] - x)) < 5e-3


def test_seeded_and_reproducible():
    base = dataclasses.replace(ts.TeleopScenario(), duration=1.5,
                               classifier=ts.NoClassifier())
    a = simulate_teleop(build_teleop_diagram(base))
    built = build_teleop_diagram(base)
    b = simulate_teleop(built)
    c = simulate_teleop(built, seed=9)  # reseeded diagram
    np.testing.assert_array_equal(a["sensors"], b["sensors"])
    np.testing.assert_array_equal(a.symbols, b.symbols)
    assert not np.array_equal(a["sensors"], c["sensors"])
    assert "predicted_phase" not in a.signals
    assert a["device_state"].shape == (a.times.size, 2) and a["task_index"].ndim == 1


def test_without_signal_loggers_symbols_are_still_recorded():
    scenario = dataclasses.replace(ts.TeleopScenario(), duration=1.0, log_period=0.0,
                                   classifier=ts.NoClassifier())
    built = build_teleop_diagram(scenario)
    loggers = built.loggers
    assert set(loggers) == {"symbols"}
    run = simulate_teleop(built)
    assert run.signals == {} and run.symbols.size > 0


def test_motion_only_symbols_have_no_force_bits():
    base = ts.TeleopScenario()
    scenario = dataclasses.replace(base, duration=2.0,
                                   symbolizer=base.symbolizer.motion_only())
    run = simulate_teleop(build_teleop_diagram(scenario))
    assert run.symbols.size and np.all(run.symbols < 64)


def test_model_symbol_mismatch_is_an_error(tmp_path):
    from intentsim.models import model_path

    base = ts.TeleopScenario()
    scenario = dataclasses.replace(
        base, classifier=ts.HmmBank(model=str(model_path(ts.DEFAULT_MOTION_ONLY_MODEL))))
    with pytest.raises(ValueError, match="knows 64 symbols"):
        build_teleop_diagram(scenario)


def test_phase_segments_and_symbol_events():
    t = np.arange(6.0)
    assert phase_segments(t, np.array([0, 0, 1, 1, 1, 0])) == [(0.0, 2.0, 0), (2.0, 5.0, 1),
                                                             (5.0, 5.0, 0)]
    assert phase_segments(np.zeros(0), np.zeros(0)) == []
    log = np.array([[0.0, 0.001, 0.002, 0.003], [0, 64, 64, 128], [1, 2, 2, 3]])
    times, symbols = symbol_events(log)
    np.testing.assert_array_equal(times, [0.0, 0.001, 0.003])
    np.testing.assert_array_equal(symbols, [0, 64, 128])


def test_with_meshcat():
    from intentsim.diagrams.shared.meshcat_playback import make_meshcat

    meshcat = make_meshcat(port=0)
    scenario = dataclasses.replace(ts.TeleopScenario(), duration=0.2)
    built = build_teleop_diagram(scenario, meshcat=meshcat)
    diagram = built.diagram
    assert diagram.HasSubsystemNamed("visualizer")
    run = simulate_teleop(built)
    assert run.times.size
