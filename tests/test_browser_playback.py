"""Playback HTML in a real browser: headless Chromium (Debian's ``chromium``) via Playwright.

Each scenario is built through its public builder, recorded with
:func:`intentsim.diagrams.shared.meshcat_playback.run_with_meshcat` (what
``intentsim simulate ... --html`` does), written as one HTML file, and opened
from disk with every network request refused. The test reads the viewer's
JavaScript state: no console or page errors, the scene tree holds the
visualiser's objects, the animation has the run's duration and one key per
published frame, and seeking it puts the palm / knob where the run's log says.

Screenshots go to ``artifacts/browser/`` (with the HTML files); with
``INTENTSIM_UPDATE_DOCS=1`` they are also copied to ``docs/prosthesis.png``
and ``docs/teleop.png``. Without chromium or playwright the test skips
locally and fails under CI (``CI=true``).
"""

import dataclasses
import io
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from intentsim.diagrams.shared import meshcat_playback as mp
from intentsim.models import model_path

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
REPO = Path(__file__).resolve().parents[1]
ARTIFACTS = REPO / "artifacts" / "browser"
FPS = mp.DEFAULT_FRAMES_PER_SECOND
TELEOP_DURATION = 10.0  # s: enough for several tasks, quick at 1 kHz

#: Scene-tree lookups that never create nodes (``scene_tree.find`` would).
JS_NODE = """(path) => {
    let node = viewer.scene_tree;
    for (const name of path.split('/').filter(n => n.length > 0)) {
        node = node.children[name];
        if (node === undefined) return null;
    }
    return node;
}"""
JS_MISSING = f"""(paths) => {{ const node = {JS_NODE};
    return paths.filter(p => {{ const n = node(p);
        return n === null || n.children['<object>'] === undefined; }}); }}"""
JS_CHILD_COUNT = f"(path) => Object.keys(({JS_NODE})(path).children).length"
JS_TRACKS = f"""(path) => {{ const object = ({JS_NODE})(path).object;
    const action = viewer.animator.actions.find(a => a.getRoot() === object);
    if (action === undefined) return null;
    return Object.fromEntries(action.getClip().tracks.map(
        t => [t.name, {{keys: t.times.length, first: t.times[0],
                        last: t.times[t.times.length - 1]}}])); }}"""
JS_ANIMATION = """() => ({duration: viewer.animator.duration,
    actions: viewer.animator.actions.length,
    frames: Math.max(...viewer.animator.actions.flatMap(
        a => a.getClip().tracks.map(t => t.times.length)))})"""
JS_SEEK = """(t) => { viewer.animator.pause(); viewer.animator.seek(t); }"""
JS_POSITION = f"(path) => ({JS_NODE})(path).object.position.toArray()"
JS_VISIBLE = f"(path) => ({JS_NODE})(path).object.visible"


def _missing(what: str, install: str):
    message = f"{what} is not installed ({install})"
    if os.environ.get("CI") == "true":
        pytest.fail(f"browser test cannot run in CI: {message}")
    pytest.skip(message)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("the Python package playwright", "pip install playwright")
    if not CHROMIUM.exists():
        _missing(str(CHROMIUM), "apt-get install -y chromium")
    with sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=str(CHROMIUM),
            headless=True, args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 800})
        try:
            yield context
        finally:
            context.close()


@dataclasses.dataclass
class Page:
    page: object
    problems: list  # console errors, THREE.js warnings, page errors
    blocked: list  # requests to anything but the file itself

    def js(self, script, arg=None):
        return self.page.evaluate(script, arg)


def open_playback(browser, html: Path) -> Page:
    page = browser.new_page()
    problems, blocked = [], []

    def on_console(message):
        if message.type == "error" or (message.type == "warning"
                                       and message.text.startswith("THREE.")):
            problems.append(f"console.{message.type}: {message.text}")

    def on_route(route):
        url = route.request.url
        if url.startswith(("data:", "blob:")) or url == html.as_uri():
            route.continue_()
        else:
            blocked.append(url)
            route.abort()

    page.on("console", on_console)
    page.on("pageerror", lambda error: problems.append(f"page error: {error}"))
    page.route("**/*", on_route)
    page.goto(html.as_uri())
    page.wait_for_function("window.viewer !== undefined && viewer.animator.actions.length > 0",
                           timeout=60_000)
    return Page(page, problems, blocked)


def screenshot(view: Page, name: str, time: float) -> Path:
    view.js(JS_SEEK, time)
    view.js("() => viewer.render()")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    view.page.screenshot(path=str(path))
    assert path.stat().st_size > 10_000  # a rendered scene, not a blank page
    if os.environ.get("INTENTSIM_UPDATE_DOCS") == "1":
        shutil.copyfile(path, REPO / "docs" / f"{name}.png")
    return path


def expected_frames(end_time: float, offset: float = 0.0) -> int:
    """Publishes at offset + k / FPS for k = 0 .. floor((end_time - offset) * FPS)."""
    return math.floor((end_time - offset) * FPS + 1e-6) + 1


def record_run(meshcat, diagram, run, html: Path):
    final = {}

    def run_and_note_time(simulator):
        result = run(simulator)
        final["time"] = simulator.get_context().get_time()
        return result

    result = mp.run_with_meshcat(meshcat, run_and_note_time, diagram, html=html,
                                 file=io.StringIO())
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(html, ARTIFACTS / html.name)
    return result, final["time"]


def check_page(view: Page, frames: int, paths: list[str]):
    assert view.problems == []
    assert view.blocked == []
    animation = view.js(JS_ANIMATION)
    assert animation["frames"] == frames
    assert animation["duration"] == pytest.approx((frames - 1) / FPS, abs=1e-4)
    assert view.js(JS_MISSING, paths) == []


def test_prosthesis_playback(browser, tmp_path):
    from intentsim.diagrams.prosthesis import scenario as ps
    from intentsim.diagrams.prosthesis.diagram import (
        VISUALIZER_OFFSET,
        build_prosthesis_diagram,
        simulate_prosthesis,
    )

    meshcat = mp.make_meshcat(port=0)
    scenario = ps.ProsthesisScenario()  # the paper's PF (100 particles), one full reach
    built = build_prosthesis_diagram(scenario, meshcat=meshcat)
    m = scenario.estimator.num_particles
    html = tmp_path / "prosthesis.html"
    run, end = record_run(meshcat, built.diagram,
                          lambda simulator: simulate_prosthesis(built, simulator=simulator), html)
    frames = expected_frames(end, VISUALIZER_OFFSET)
    view = open_playback(browser, html)
    names = built.scene.item_names
    paths = (["prosthesis/table/board", "prosthesis/gamma/patch/sheet",
              "prosthesis/true_palm/ball", "prosthesis/measured_palm/ball",
              "prosthesis/time_to_arrive/estimate/fill/box"]
             + [f"prosthesis/items/{n}/{c}" for n in names
                for c in ("model/body", "bar/fill/box", "predicted", "intended")]
             + [f"prosthesis/particles/{k}/c0" for k in range(m)])
    check_page(view, frames, paths)
    assert view.js(JS_CHILD_COUNT, "prosthesis/particles") == m
    palm = view.js(JS_TRACKS, "prosthesis/true_palm")
    assert palm[".position"]["keys"] == frames
    assert palm[".position"]["last"] == pytest.approx((frames - 1) / FPS, abs=1e-4)
    assert view.js(JS_TRACKS, f"prosthesis/particles/{m - 1}/c4")[".visible"]["keys"] == frames
    # seeking replays the run: the palm at frame k is the logged true palm at t_k
    for k in (0, frames // 2, frames - 2):
        assert run.times[k] == pytest.approx(k / FPS)
        view.js(JS_SEEK, k / FPS)
        np.testing.assert_allclose(view.js(JS_POSITION, "prosthesis/true_palm"),
                                   run["true_palm"][k], atol=1e-6)
    # at the end the estimate is drawn: the predicted item's gold bar is shown
    final = int(run["predicted_item"][-1])
    view.js(JS_SEEK, (frames - 1) / FPS)
    for k, name in enumerate(names):
        assert view.js(JS_VISIBLE, f"prosthesis/items/{name}/bar/fill/box_predicted") is (
            k == final)
    screenshot(view, "prosthesis", round(0.5 * (frames - 1)) / FPS)  # mid-reach
    assert view.problems == []


def test_surround_scenario_html_plays(browser, tmp_path):
    """``intentsim simulate prosthesis --scenario models/surround_scenario.yaml --html``:
    the plane-free world with pf3d's 3D cloud plays, with no Γ drawn."""
    from intentsim.diagrams.commands import cli

    html = tmp_path / "surround.html"
    scenario = model_path("surround_scenario.yaml")
    assert cli.main(["simulate", "prosthesis", "--scenario", str(scenario), "--html",
                     str(html)]) == 0
    view = open_playback(browser, html)
    assert view.problems == [] and view.blocked == []
    assert view.js(JS_CHILD_COUNT, "prosthesis/particles") == 100
    assert view.js(JS_MISSING, ["prosthesis/true_palm/ball",
                                "prosthesis/particles/0/c0"]) == []
    assert view.js(JS_MISSING, ["prosthesis/gamma/patch/sheet"]) == [
        "prosthesis/gamma/patch/sheet"]
    assert view.js(JS_ANIMATION)["frames"] > 20


def test_teleop_playback(browser, tmp_path):
    from intentsim.diagrams.teleop import scenario as ts
    from intentsim.diagrams.teleop.diagram import build_teleop_diagram, simulate_teleop

    meshcat = mp.make_meshcat(port=0)
    scenario = dataclasses.replace(ts.load_teleop_scenario(), duration=TELEOP_DURATION)
    built = build_teleop_diagram(scenario, meshcat=meshcat)
    html = tmp_path / "teleop.html"
    run, end = record_run(
        meshcat, built.diagram, lambda simulator: simulate_teleop(built, simulator=simulator),
        html)
    frames = expected_frames(end)
    assert frames == expected_frames(TELEOP_DURATION)
    view = open_playback(browser, html)
    paths = ["teleop/rail/beam", "teleop/knob/ball", "teleop/surface/board",
             "teleop/object/recognised/transport/block",
             "teleop/object/recognised/positioning/block",
             "teleop/object/recognised/undecided/block", "teleop/object/truth/transport",
             "teleop/object/truth/positioning", "teleop/start_mark/line",
             "teleop/target_mark/flag", "teleop/force/shaft/box", "teleop/force/head/cone"]
    check_page(view, frames, paths)
    assert view.js(JS_TRACKS, "teleop/knob")[".position"]["keys"] == frames
    assert view.js(JS_TRACKS, "teleop/object/recognised/undecided")[".visible"]["keys"] == frames
    # the knob moves along the rail during the playback
    xs = []
    for k in range(0, frames, 15):
        view.js(JS_SEEK, k / FPS)
        xs.append(view.js(JS_POSITION, "teleop/knob")[0])
    assert max(xs) - min(xs) > 0.1
    # the picture: the hardest push while transport is both true and recognised
    force = np.abs(run["hand_force"])
    agree = (run["true_phase"] == 0) & (run["predicted_phase"] == 0)
    k = int(np.argmax(np.where(agree, force, -1.0) if agree.any() else force))
    screenshot(view, "teleop", min(round(run.times[k] * FPS), frames - 1) / FPS)
    assert view.problems == []


def test_live_meshcat_serves_the_scene_and_its_updates(browser):
    """``--realtime``: the printed URL serves the visualiser's scene, live."""
    from intentsim.systems.teleop.teleop_visualizer import TeleopVisualizer

    meshcat = mp.make_meshcat(port=0)
    viz = TeleopVisualizer(meshcat)
    context = viz.CreateDefaultContext()
    for name, value in [("object_position", [0.0]), ("device_position", [0.0]),
                        ("hand_force", [5.0]), ("task", [0.0, 0.3]), ("true_phase", [0.0]),
                        ("predicted_phase", [-1.0])]:
        viz.GetInputPort(name).FixValue(context, value)
    viz.ForcedPublish(context)
    page = browser.new_page()
    problems = []
    page.on("pageerror", lambda error: problems.append(str(error)))
    page.goto(meshcat.web_url())
    page.wait_for_function(f"({JS_MISSING})(['teleop/knob/ball']).length === 0",
                           timeout=30_000)
    viz.GetInputPort("device_position").FixValue(context, [0.25])
    viz.ForcedPublish(context)
    page.wait_for_function(f"Math.abs(({JS_POSITION})('teleop/knob')[0] - 0.25) < 1e-9",
                           timeout=30_000)
    assert meshcat.GetNumActiveConnections() == 1
    assert problems == []
    page.close()
