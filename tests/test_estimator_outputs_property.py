"""Every estimator, on random valid scenes and reaches with dropouts: outputs finite and in range.

A reach is a noisy straight line from a random start to a random item, with
random frames dropped (NaN rows, ``measurement_valid`` 0); it is replayed
through the prosthesis diagram with each estimator. No output may be NaN,
probabilities must be a distribution, ``predicted_item`` an item or −1, and
``time_to_arrive`` ≥ 0 or exactly −1.
"""

import numpy as np
import pytest
from estimator_harness import assert_in_range
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.diagram import build_prosthesis_diagram, simulate_prosthesis
from intentsim.systems.prosthesis.scene import SceneError, make_scene

ESTIMATORS = {
    "pf": (ps.ParticleFilter(num_particles=30, iterations=3), ps.MovingAverage(), False),
    "pf3d": (ps.ParticleFilter3D(num_particles=30, iterations=3), ps.NoPrefilter(), True),
    "nearest": (ps.NearestItem(), ps.NoPrefilter(), True),
    "heading": (ps.Heading(), ps.MovingAverage(), True),
    "goal-inference": (ps.GoalInference(), ps.NoPrefilter(), True),
}


@st.composite
def scene_and_reach(draw, plane_free):
    k = draw(st.integers(2, 6))
    xs = draw(st.lists(st.floats(-0.4, 0.4), min_size=k, max_size=k))
    ys = draw(st.lists(st.floats(0.0, 0.3), min_size=k, max_size=k))
    zs = draw(st.lists(st.floats(-0.3, -0.02), min_size=k, max_size=k))
    positions = np.column_stack([xs, ys, zs])
    try:
        scene = (make_scene([f"o{i}" for i in range(k)], positions, plane_free=True)
                 if plane_free else make_scene([f"o{i}" for i in range(k)], positions))
    except SceneError:  # overlapping regions: not a valid scene
        scene = make_scene(["a", "b"], [[-0.15, 0.06, -0.08], [0.15, 0.06, -0.08]],
                           plane_free=plane_free)
    target = draw(st.integers(0, scene.num_items - 1))
    frames = draw(st.integers(12, 60))
    start = np.array([draw(st.floats(-0.2, 0.2)), draw(st.floats(0.0, 0.2)),
                      draw(st.floats(0.2, 0.5))])
    seed = draw(st.integers(0, 2**31))
    drop = draw(st.floats(0.0, 0.4))
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, frames)[:, None]
    path = start + s * (scene.item_positions[target] - start)
    z = path + rng.normal(0.0, 0.005, path.shape)
    dropped = rng.random(frames) < drop
    dropped[0] = False  # a reach has at least one measurement
    z[dropped] = np.nan
    t = np.arange(frames) / 30.0
    return scene, (t, z, target, float(t[-1]), path)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_outputs_are_finite_and_in_range(name, data):
    estimator, prefilter, plane_free = ESTIMATORS[name]
    scene, replay = data.draw(scene_and_reach(plane_free))
    scenario = ps.ProsthesisScenario(source=ps.Replay(), prefilter=prefilter,
                                     estimator=estimator)
    built = build_prosthesis_diagram(scenario, scene=scene, replay_data=replay)
    run = simulate_prosthesis(built, end_time=float(replay[0][-1]))
    assert_in_range(run["item_probabilities"], run["predicted_item"], run["time_to_arrive"],
                    scene.num_items)
