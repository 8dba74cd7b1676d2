import numpy as np
import pytest

from intentsim.models import model_path
from intentsim.systems.prosthesis import reach_kinematics as rk
from intentsim.systems.prosthesis.reaching_human import ReachingHuman
from intentsim.systems.prosthesis.scene import load_scene


def test_outputs_match_the_plan(scene):
    human = ReachingHuman(scene, seed=0, subject=1, reach_index=2, intended_item=3)
    context = human.CreateDefaultContext()
    plan = human.get_plan(context)
    context.SetTime(1.0)
    position, velocity = rk.kinematics(plan, 1.0)
    np.testing.assert_allclose(human.GetOutputPort("palm_position").Eval(context), position)
    np.testing.assert_allclose(human.GetOutputPort("palm_velocity").Eval(context), velocity)
    assert human.GetOutputPort("intended_item").Eval(context)[0] == 3
    assert human.GetOutputPort("time_to_arrive").Eval(context)[0] == pytest.approx(
        rk.arrival_time(plan) - 1.0)


def test_set_reach_changes_the_context_only(scene):
    human = ReachingHuman(scene)
    a, b = human.CreateDefaultContext(), human.CreateDefaultContext()
    human.set_reach(b, seed=5, subject=2, reach_index=1, intended_item=2)
    assert human.GetOutputPort("intended_item").Eval(a)[0] == 0
    assert human.GetOutputPort("intended_item").Eval(b)[0] == 2
    with pytest.raises(ValueError, match="finite"):
        human.set_plan(b, np.full(rk.PLAN_SIZE, np.nan))


def test_set_seed_resamples_the_same_reach_from_another_seed(scene):
    from pydrake.common import RandomGenerator
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    human = builder.AddSystem(ReachingHuman(scene, seed=1, subject=2, reach_index=3,
                                            intended_item=1, retract=True))
    root = builder.Build().CreateDefaultContext()
    assert human.get_reach_key(root) == (1, 2, 3)
    plan = human.set_seed(root, 7)  # the root context of a diagram holding it
    np.testing.assert_array_equal(plan, rk.sample_plan(scene, 1, 7, 2, 3, retract=True))
    np.testing.assert_array_equal(human.get_plan(root), plan)
    own = human.GetMyContextFromRoot(root)
    reference = ReachingHuman(scene, seed=7, subject=2, reach_index=3, intended_item=1,
                              retract=True)  # the constructor's seed: the same plan
    np.testing.assert_array_equal(human.get_plan(own),
                                  reference.get_plan(reference.CreateDefaultContext()))
    assert human.get_reach_key(own) == (7, 2, 3)
    human.set_seed(root, RandomGenerator(5))  # one draw of a generator is the seed
    assert human.get_reach_key(root)[0] == RandomGenerator(5)()
    human.set_reach(root, seed=0, subject=4, reach_index=0, intended_item=3)
    assert human.get_reach_key(root) == (0, 4, 0)
    plan = human.set_seed(root, 2)  # the item and the retraction come from the plan
    np.testing.assert_array_equal(plan, rk.sample_plan(scene, 3, 2, 4, 0))
    for bad in (-1, 2**53, 1.5):
        with pytest.raises(ValueError, match="seed"):
            human.set_seed(root, bad)
        with pytest.raises(ValueError, match="seed"):
            ReachingHuman(scene, seed=bad)


# --- Reaches in any direction: the surround world (issue 12) ----------------------

@pytest.fixture(scope="module")
def surround():
    return load_scene(model_path("surround_scene.yaml"))


def _reach(surround, item, subject=0, reach_index=0):
    human = ReachingHuman(surround, rk.surround_population())
    context = human.CreateDefaultContext()
    plan = human.set_reach(context, seed=0, subject=subject, reach_index=reach_index,
                           intended_item=item)
    context.SetTime(0.0)
    start = human.GetOutputPort("palm_position").Eval(context).copy()
    context.SetTime(rk.arrival_time(plan))
    end = human.GetOutputPort("palm_position").Eval(context).copy()
    speed = np.linalg.norm(human.GetOutputPort("palm_velocity").Eval(context))
    remaining = human.GetOutputPort("time_to_arrive").Eval(context)[0]
    return start, end, speed, remaining


@pytest.mark.parametrize("name", ["box_right", "bottle_left"])
def test_lateral_reach_arrives_at_its_object(surround, name):
    item = surround.item_names.index(name)
    start, end, speed, remaining = _reach(surround, item)
    move = end - start
    assert abs(move[0]) > abs(move[2])  # mostly sideways
    assert np.sign(move[0]) == np.sign(surround.item_positions[item][0])
    assert surround.region_of(end) == item
    assert speed == pytest.approx(0.0, abs=1e-9) and remaining == 0.0


@pytest.mark.parametrize("name", ["cup_near_left", "phone_near_right"])
def test_reach_toward_the_body_arrives_at_its_object(surround, name):
    item = surround.item_names.index(name)
    for subject in range(3):
        start, end, _, _ = _reach(surround, item, subject=subject, reach_index=subject)
        assert end[2] > start[2] + 0.03  # toward the body (+z)
        assert surround.region_of(end) == item


def test_reach_up_to_the_shelf(surround):
    item = surround.item_names.index("shelf_jar")
    start, end, _, _ = _reach(surround, item)
    assert end[1] - start[1] > 0.15 and surround.region_of(end) == item


def test_surround_durations_and_rest_variability(surround):
    params = rk.surround_population()
    plans = np.array([rk.sample_plan(surround, r % 6, 0, s, r, params)
                      for s in range(10) for r in range(18)])
    durations = plans[:, rk.PLAN_DURATION]
    assert 0.8 <= durations.min() and durations.max() <= 2.0
    assert durations.min() < 1.1 and durations.max() > 1.5  # a spread, not one pace
    rests = plans[:, rk.PLAN_P0].reshape(10, 18, 3).mean(axis=1)  # per-subject rest
    spread = rests.std(axis=0)
    assert spread[0] > 0.02 and spread[2] > 0.02  # several cm between subjects
    assert np.abs(rests - params.rest_position).max() < 0.15
