"""Meshcat helpers: localhost server, recordings, self-contained HTML, real-time runs."""

import io
import re

import numpy as np
import pytest
from meshcat_decoder import recorded_animation
from pydrake.systems.analysis import Simulator

from intentsim.diagrams.shared import meshcat_playback as mp
from intentsim.systems.teleop.teleop_visualizer import TeleopVisualizer


@pytest.fixture(scope="module")
def meshcat():
    return mp.make_meshcat(port=0)


def teleop_simulator(meshcat, period=0.1):
    """A TeleopVisualizer on fixed inputs: the smallest diagram that draws something."""
    viz = TeleopVisualizer(meshcat, period=period)
    context = viz.CreateDefaultContext()
    for name, value in [("object_position", [0.1]), ("device_position", [0.1]),
                        ("hand_force", [5.0]), ("task", [0.0, 0.3]), ("true_phase", [0.0]),
                        ("predicted_phase", [0.0])]:
        viz.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
    return viz, Simulator(viz, context)


def knob_frames(meshcat):
    return [f for f, _ in recorded_animation(meshcat.StaticHtml())["tracks"][
        ("/teleop/knob", ".position")]]


def test_make_meshcat_listens_on_localhost_only():
    default = mp.make_meshcat()
    assert re.fullmatch(r"http://localhost:7\d\d\d", default.web_url())
    assert 7000 <= default.port() <= 7999
    ephemeral = mp.make_meshcat(port=0)
    assert ephemeral.port() > 0 and ephemeral.port() != default.port()
    assert ephemeral.web_url().startswith("http://localhost:")


def test_record_keeps_one_frame_per_publish(meshcat):
    _, simulator = teleop_simulator(meshcat)
    mp.record(meshcat, simulator, 1.0, frames_per_second=10.0)
    assert simulator.get_context().get_time() == pytest.approx(1.0)
    assert knob_frames(meshcat) == list(range(11))
    assert recorded_animation(meshcat.StaticHtml())["fps"] == 10.0


def test_a_second_recording_replaces_the_first_and_starts_at_zero(meshcat):
    _, simulator = teleop_simulator(meshcat)
    mp.record(meshcat, simulator, 1.0, frames_per_second=10.0)
    mp.record(meshcat, simulator, 0.5, frames_per_second=10.0)
    # publishes at 1.0 .. 1.5 s, as frames 0 .. 5 of the new recording (the publish at
    # 1.0 s happened in the first recording: the second sees 1.1 .. 1.5 s)
    assert knob_frames(meshcat) == [1, 2, 3, 4, 5]


def test_start_and_stop_recording(meshcat):
    _, simulator = teleop_simulator(meshcat)
    mp.start_recording(meshcat, 10.0)
    simulator.AdvanceTo(0.35)  # publishes at 0, 0.1, 0.2, 0.3 (3 x 0.1 is just above 0.3)
    mp.stop_recording(meshcat)
    simulator.AdvanceTo(0.6)  # not recorded
    assert knob_frames(meshcat) == [0, 1, 2, 3]


def test_write_html_is_one_self_contained_file(meshcat, tmp_path):
    _, simulator = teleop_simulator(meshcat)
    mp.record(meshcat, simulator, 0.2, frames_per_second=10.0)
    path = tmp_path / "nested" / "run.html"
    size = mp.write_html(meshcat, path)
    assert size == path.stat().st_size and size > 1_000_000  # the viewer's script is inline
    html = path.read_text()
    assert html.lstrip().startswith("<!DOCTYPE html>")
    assert not re.search(r"<script[^>]+src=", html)  # no external script to fetch
    assert ("/teleop/knob", ".position") in recorded_animation(html)["tracks"]


def test_write_html_reports_unwritable_paths(meshcat, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(OSError):
        mp.write_html(meshcat, blocker / "run.html")


def test_run_realtime_prints_the_url_and_paces_the_simulator(meshcat):
    _, simulator = teleop_simulator(meshcat)
    out = io.StringIO()
    mp.run_realtime(simulator, 0.1, meshcat, file=out)
    assert out.getvalue() == f"Meshcat: {meshcat.web_url()}\n"
    assert simulator.get_target_realtime_rate() == 1.0
    assert simulator.get_context().get_time() == pytest.approx(0.1)


def test_run_with_meshcat_records_and_returns_the_run(meshcat, tmp_path):
    viz, _ = teleop_simulator(meshcat)
    seen = {}

    def run(simulator):  # what a scenario runner does with the simulator it is given
        context = simulator.get_mutable_context()
        for name, value in [("object_position", [0.1]), ("device_position", [0.1]),
                            ("hand_force", [3.0]), ("task", [0.0, 0.3]), ("true_phase", [0.0]),
                            ("predicted_phase", [0.0])]:
            viz.GetInputPort(name).FixValue(context, value)
        simulator.AdvanceTo(0.5)
        seen["rate"] = simulator.get_target_realtime_rate()
        return "result"

    out, html = io.StringIO(), tmp_path / "run.html"
    assert mp.run_with_meshcat(meshcat, run, viz, html=html, file=out,
                               frames_per_second=10.0) == "result"
    assert seen["rate"] == 0.0
    assert f"wrote {html}" in out.getvalue() and "Meshcat:" not in out.getvalue()
    assert knob_frames(meshcat) == list(range(6))
    assert html.stat().st_size > 1_000_000
    out = io.StringIO()
    mp.run_with_meshcat(meshcat, run, viz, realtime=True, file=out)
    assert seen["rate"] == 1.0
    assert out.getvalue() == f"Meshcat: {meshcat.web_url()}\n"


@pytest.mark.parametrize("call, message", [
    (lambda m, s: mp.start_recording(m, 0.0), "frames_per_second"),
    (lambda m, s: mp.record(m, s, -1.0), "duration"),
    (lambda m, s: mp.run_realtime(s, 1.0, m, rate=0.0), "rate"),
])
def test_bad_arguments_are_refused(meshcat, call, message):
    _, simulator = teleop_simulator(meshcat)
    with pytest.raises(ValueError, match=message):
        call(meshcat, simulator)
