"""Meshcat helpers for the simulate commands: a localhost Meshcat, recordings, HTML, real time.

Typical use (what ``intentsim simulate prosthesis|teleop --html FILE [--realtime]`` does)::

    meshcat = make_meshcat()                      # before building: visualisers draw into it
    built = build_..._diagram(scenario, meshcat=meshcat)
    result = run_with_meshcat(meshcat, lambda simulator: run(built, simulator=simulator),
                              built.diagram, html="reach.html", realtime=False)

or, step by step, ``record(meshcat, simulator, duration)`` then
``write_html(meshcat, path)``, or ``run_realtime(simulator, duration, meshcat)``.

A recording keeps what the visualisers publish (transforms and properties);
the objects themselves are in the scene already (the visualisers create them
in their constructors), so :func:`write_html` captures both in one
self-contained file (``Meshcat.StaticHtml()``: the viewer's JavaScript and the
scene inline, no network needed to open it).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.systems.analysis import Simulator

from intentsim.systems.shared.output_files import open_output

#: Recording rate: the visualisers' default publish rate, so each publish is one frame.
DEFAULT_FRAMES_PER_SECOND = 30.0

T = TypeVar("T")


def make_meshcat(port: int | None = None, *, announce: bool = True) -> Meshcat:
    """A Meshcat server listening on localhost only.

    ``port`` None takes the first free port from 7000 (Drake's default search,
    up to 7999, so a browser tab can be reloaded on a familiar URL); 0 takes
    any free (ephemeral) port. ``announce`` False keeps Drake's "Meshcat
    listening at ..." line quiet, for a server nobody is meant to open (one that
    only records a playback file).
    """
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    if not announce:
        drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(host="localhost", port=port))
    finally:
        drake_log.setLevel(level)


def start_recording(meshcat: Meshcat, frames_per_second: float = DEFAULT_FRAMES_PER_SECOND,
                    start_time: float = 0.0) -> None:
    """Discard any previous recording and record what is published from now on.

    ``start_time`` (simulation time, s) becomes the animation's t = 0, so a
    recording of a simulator that has already run starts playing at once.
    Published frames also go to connected browsers while recording.
    """
    if not frames_per_second > 0:
        raise ValueError(f"frames_per_second must be > 0, got {frames_per_second!r}")
    meshcat.DeleteRecording()
    meshcat.StartRecording(frames_per_second, True)
    meshcat.get_mutable_recording().set_start_time(start_time)


def stop_recording(meshcat: Meshcat) -> None:
    """Stop recording and publish the recording as the scene's animation (so it is
    part of :func:`write_html`'s file and plays in connected browsers)."""
    meshcat.StopRecording()
    meshcat.PublishRecording()


def record(meshcat: Meshcat, simulator: Simulator, duration: float,
           frames_per_second: float = DEFAULT_FRAMES_PER_SECOND) -> None:
    """Advance ``simulator`` by ``duration`` seconds while recording ``meshcat``.

    A simulator not yet initialised is initialised by ``AdvanceTo`` inside the
    recording, so the visualisers' publish at the start time is frame 0.
    """
    if not duration >= 0:
        raise ValueError(f"duration must be >= 0, got {duration!r}")
    start = simulator.get_context().get_time()
    start_recording(meshcat, frames_per_second, start)
    try:
        simulator.AdvanceTo(start + duration)
    finally:
        stop_recording(meshcat)


def write_html(meshcat: Meshcat, path: str | Path) -> int:
    """Write ``meshcat``'s scene and animation as one self-contained HTML file.

    Creates missing parent folders; returns the number of bytes written.
    """
    path = Path(path)
    data = meshcat.StaticHtml().encode("utf-8")
    path.parent.mkdir(parents=True, exist_ok=True)
    with open_output(path, "wb") as f:
        f.write(data)
    return len(data)


def run_realtime(simulator: Simulator, duration: float, meshcat: Meshcat,
                 rate: float = 1.0, file=None) -> None:
    """Advance ``simulator`` by ``duration`` at ``rate`` x real time, live in Meshcat.

    Prints the viewer's URL first (to ``file``, default stdout) so a browser can
    be pointed at it while the simulation runs.
    """
    if not rate > 0:
        raise ValueError(f"rate must be > 0, got {rate!r}")
    print(f"Meshcat: {meshcat.web_url()}", file=file or sys.stdout, flush=True)
    simulator.set_target_realtime_rate(rate)
    simulator.AdvanceTo(simulator.get_context().get_time() + duration)


def hold_server(meshcat: Meshcat, seconds: float | None, file=None) -> None:
    """Keep serving ``meshcat`` after a run: ``seconds`` (None: until Ctrl-C)."""
    out = file or sys.stdout
    if seconds is None:
        print(f"serving {meshcat.web_url()} until Ctrl-C", file=out, flush=True)
        try:
            while True:
                time.sleep(0.5)
        except KeyboardInterrupt:
            print("stopped", file=out, flush=True)
    elif seconds > 0:
        time.sleep(seconds)


def run_with_meshcat(meshcat: Meshcat, run: Callable[[Simulator], T], diagram, *,
                     html: str | Path | None = None, realtime: bool = False,
                     hold: float | None = 0.0,
                     frames_per_second: float = DEFAULT_FRAMES_PER_SECOND,
                     file=None) -> T:
    """Run ``run(simulator)`` on a new simulator of ``diagram``, with Meshcat options.

    ``realtime`` prints the URL, paces the simulator at 1x real time and then
    keeps serving for ``hold`` seconds (None: until Ctrl-C; the ``--realtime``
    commands' default, so the page can be opened and replayed); ``html`` records
    the whole run and writes it to that file (the size goes to ``file``, default
    stdout). ``run`` does the
    simulating (it may ``Initialize`` and ``AdvanceTo`` as it likes) and its
    result is returned.
    """
    out = file or sys.stdout
    simulator = Simulator(diagram)
    if realtime:
        print(f"Meshcat: {meshcat.web_url()}", file=out, flush=True)
        simulator.set_target_realtime_rate(1.0)
    if html is not None:
        start_recording(meshcat, frames_per_second, simulator.get_context().get_time())
    try:
        result = run(simulator)
    finally:
        if html is not None:
            stop_recording(meshcat)
    if html is not None:
        size = write_html(meshcat, html)
        print(f"wrote {html} ({size / 1e6:.1f} MB)", file=out, flush=True)
    if realtime:
        hold_server(meshcat, hold, out)
    return result
