"""The teleoperation paper's bench case (:mod:`intentsim.diagrams.shared.bench` runs it): the
real-time factor of one minute of the teleoperation diagram at 1 kHz, headless and while
recording Meshcat."""

from pydrake.systems.analysis import Simulator

from intentsim.diagrams.shared.bench import Case, median_time
from intentsim.diagrams.shared.meshcat_playback import make_meshcat, start_recording
from intentsim.diagrams.teleop import scenario as ts
from intentsim.diagrams.teleop.diagram import build_teleop_diagram, simulate_teleop


def bench_teleop_rtf(quick: bool, recording: bool) -> float:
    scenario = ts.TeleopScenario(duration=60.0)
    meshcat = None
    if recording:
        meshcat = make_meshcat(port=0)
    built = build_teleop_diagram(scenario, meshcat=meshcat)

    def once():
        if meshcat is not None:
            start_recording(meshcat)
        simulate_teleop(built, simulator=Simulator(built.diagram))

    seconds = median_time(once, 1 if quick else 3, warmup=0 if quick else 1)
    return scenario.duration / seconds


def bench_teleop_rtfs(quick: bool) -> dict:
    return {"rtf_teleop": bench_teleop_rtf(quick, recording=False),
            "rtf_teleop_recording": bench_teleop_rtf(quick, recording=True)}


CASES: tuple[Case, ...] = (("teleoperation real-time factors", bench_teleop_rtfs),)


def rows(r: dict) -> list[tuple[str, str, str]]:
    return [(label, "", f"{r[key]:.1f}x real time")
            for key, label in [("rtf_teleop", "teleop diagram, 60 s at 1 kHz"),
                               ("rtf_teleop_recording", "teleop diagram + Meshcat recording")]]
