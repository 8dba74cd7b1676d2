"""The prosthetic hand (issue 15) in a recorded playback: its grip and aperture replay.

The closed-loop diagram (oracle -> GraspController -> ProstheticHand) is recorded
with :func:`intentsim.diagrams.shared.meshcat_playback.run_with_meshcat`, as ``simulate
prosthesis --html`` does. The recorded animation is decoded without a browser
(the hand's tracks hold one key per frame and end at the logged aperture and
grip); the browser part reuses the fixtures and helpers of
``test_browser_playback`` (it skips without chromium and playwright, fails in CI).
"""

import numpy as np
import pytest
from meshcat_decoder import recorded_animation
from test_browser_playback import (  # noqa: F401  (browser is a fixture)
    FPS,
    JS_MISSING,
    JS_POSITION,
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

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import (
    VISUALIZER_OFFSET,
    build_prosthesis_diagram,
    simulate_prosthesis,
)
from intentsim.diagrams.shared import meshcat_playback as mp
from intentsim.systems.prosthesis.scene import GRASPS

SCENARIO = ("estimator: !Oracle {}\nprefilter: !NoPrefilter {}\n"
            "controller: !GraspController {}\nsource: !ReachingHuman {intended_item: 2}\n")
HAND_PATHS = ["prosthesis/hand/thumb/bar", "prosthesis/hand/finger/bar"] + [
    f"prosthesis/hand/grip/{g}" for g in ("neutral", *GRASPS)]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    meshcat = mp.make_meshcat(port=0)
    built = build_prosthesis_diagram(ps.load_prosthesis_scenario(text=SCENARIO),
                                     meshcat=meshcat)
    html = tmp_path_factory.mktemp("grasp") / "grasp.html"
    run, end = record_run(meshcat, built.diagram,
                          lambda simulator: simulate_prosthesis(built, simulator=simulator),
                          html)
    return built, run, end, html


def test_recording_animates_the_hand(recording):
    built, run, end, html = recording
    frames = expected_frames(end, VISUALIZER_OFFSET)
    tracks = recorded_animation(html.read_text())["tracks"]
    thumb = dict(tracks[("/prosthesis/hand/thumb", ".position")])
    assert len(thumb) == frames
    last = thumb[max(thumb)]
    assert last[0] == pytest.approx(-run["aperture"][-1] / 2, abs=1e-6)
    grip = GRASPS[int(run["grip"][-1])]
    shown = dict(tracks[(f"/prosthesis/hand/grip/{grip}", ".visible")])
    assert shown[max(shown)] is True


def test_hand_plays_in_the_browser(browser, recording):  # noqa: F811
    built, run, end, html = recording
    frames = expected_frames(end, VISUALIZER_OFFSET)
    view = open_playback(browser, html)
    check_page(view, frames, HAND_PATHS)
    assert view.js(JS_TRACKS, "prosthesis/hand/thumb")[".position"]["keys"] == frames
    for k in (0, frames - 2):
        view.js(JS_SEEK, k / FPS)
        np.testing.assert_allclose(view.js(JS_POSITION, "prosthesis/hand/thumb"),
                                   [-run["aperture"][k] / 2, 0, 0], atol=1e-6)
    grip = int(run["grip"][frames - 2])
    shown = GRASPS[grip] if grip >= 0 else "neutral"
    assert view.js(JS_VISIBLE, f"prosthesis/hand/grip/{shown}") is True
    assert view.js(JS_MISSING, HAND_PATHS) == []
    screenshot(view, "prosthesis_grasp", (frames - 2) / FPS)
    assert view.problems == []
