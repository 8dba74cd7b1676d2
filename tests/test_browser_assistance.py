"""The assistance state on the teleop playback, in a real browser (issue 15).

Reuses :mod:`test_browser_playback`'s Chromium fixture and helpers: a short teleop run
with the oracle's assistance is recorded to HTML; the page must hold the assistance
bars, animate their visibility every frame, and show the compensation bar exactly
when the run's log has friction compensation on.
"""

import dataclasses

import numpy as np
from test_browser_playback import (  # noqa: F401 (browser: a fixture)
    FPS,
    JS_SEEK,
    JS_TRACKS,
    JS_VISIBLE,
    browser,
    check_page,
    expected_frames,
    open_playback,
    record_run,
    screenshot,
)

from intentsim.diagrams.shared import meshcat_playback as mp
from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import build_teleop_diagram, simulate_teleop

DURATION = 6.0
BARS = ("teleop/object/assistance/compensation", "teleop/object/assistance/damping")


def test_assistance_bars_play_back(browser, tmp_path):  # noqa: F811
    meshcat = mp.make_meshcat(port=0)
    scenario = dataclasses.replace(ts.load_teleop_scenario(), duration=DURATION, seed=21,
                                   assistance=ts.PhaseAssistance(source="true_phase"))
    built = build_teleop_diagram(scenario, meshcat=meshcat)
    html = tmp_path / "teleop_assistance.html"
    run, end = record_run(
        meshcat, built.diagram, lambda simulator: simulate_teleop(built, simulator=simulator),
        html)
    frames = expected_frames(end)
    view = open_playback(browser, html)
    check_page(view, frames, [f"{bar}/box" for bar in BARS])
    tracks = view.js(JS_TRACKS, BARS[0])
    assert tracks[".visible"]["keys"] == frames and tracks[".scale"]["keys"] == frames
    compensation = run["assistance"][:, 0]
    checked = 0
    for k in range(0, frames - 1, 10):
        row = int(np.searchsorted(run.times, k / FPS))
        if row >= run.times.size:
            break
        view.js(JS_SEEK, k / FPS)
        assert view.js(JS_VISIBLE, BARS[0]) is bool(compensation[row] > 0), k
        assert view.js(JS_VISIBLE, BARS[1]) is False  # the default gains add no damping
        checked += 1
    assert checked > 10 and compensation.max() > 0
    on = float(run.times[int(np.argmax(compensation))])
    screenshot(view, "teleop_assistance", min(round(on * FPS), frames - 1) / FPS)
    assert view.problems == []
