"""ParticleFilterSystem, the shell both intent particle filters share: seeding and state."""

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.framework import DiagramBuilder

from intentsim.systems.prosthesis.intent_particle_filter import IntentParticleFilter
from intentsim.systems.prosthesis.intent_particle_filter_3d import IntentParticleFilter3D

FILTERS = {"pf": IntentParticleFilter, "pf3d": IntentParticleFilter3D}


def _states_equal(a, b) -> bool:
    fields = vars(a)
    return fields.keys() == vars(b).keys() and all(
        np.array_equal(value, vars(b)[name]) for name, value in fields.items())


def _steps(pf, context, frames, root=None, invalid=0):
    """``frames`` forced updates on a hand moving 1 cm a frame, the first ``invalid`` flagged
    invalid; ``root``: the context whose time to set (default ``context``)."""
    update = pf.AllocateDiscreteVariables()
    for k in range(frames):
        (root or context).SetTime(k * pf.period)
        pf.GetInputPort("measurement").FixValue(context, np.array([0.0, 0.12, 0.3]) + 0.01 * k)
        pf.GetInputPort("measurement_valid").FixValue(context, [0.0 if k < invalid else 1.0])
        pf.CalcForcedDiscreteVariableUpdate(context, update)
        context.SetDiscreteState(update)


@pytest.mark.parametrize("kind", FILTERS)
def test_set_seed_is_a_new_reach_as_the_constructor_seed_gives_it(scene, kind):
    builder = DiagramBuilder()
    pf = builder.AddSystem(FILTERS[kind](scene, seed=1))
    root = builder.Build().CreateDefaultContext()
    own = pf.GetMyMutableContextFromRoot(root)
    _steps(pf, own, pf.warmup_frames + 5, root=root, invalid=3)  # 3 skipped
    assert pf.get_filter_state(own).step > 0 and pf.skipped_measurements(own) == 3
    pf.set_seed(root, 8)  # the root context of a diagram holding it
    reference = FILTERS[kind](scene, seed=8)
    fresh = reference.get_filter_state(reference.CreateDefaultContext())
    assert _states_equal(pf.get_filter_state(own), fresh)
    assert pf.skipped_measurements(root) == 0
    assert pf.GetOutputPort("predicted_item").Eval(own)[0] == -1
    pf.set_seed(own, RandomGenerator(2))  # one draw of a generator is the seed
    assert pf.get_filter_state(own).seed == RandomGenerator(2)()


@pytest.mark.parametrize("kind", FILTERS)
def test_the_seed_is_held_in_the_context(scene, kind):
    """One system, contexts of two seeds stepped in turn: each gives what it gives alone."""
    pf = FILTERS[kind](scene)
    alone = {}
    for seed in (3, 4):
        context = pf.CreateDefaultContext()
        pf.set_seed(context, seed)
        _steps(pf, context, pf.warmup_frames + 3)
        alone[seed] = pf.get_filter_state(context)
    contexts = {seed: pf.CreateDefaultContext() for seed in (3, 4)}
    for seed, context in contexts.items():
        pf.set_seed(context, seed)
    for _ in range(pf.warmup_frames + 3):  # one frame of each in turn
        for context in contexts.values():
            k = pf.get_filter_state(context).step
            context.SetTime(k * pf.period)
            pf.GetInputPort("measurement").FixValue(
                context, np.array([0.0, 0.12, 0.3]) + 0.01 * k)
            pf.GetInputPort("measurement_valid").FixValue(context, [1.0])
            update = pf.AllocateDiscreteVariables()
            pf.CalcForcedDiscreteVariableUpdate(context, update)
            context.SetDiscreteState(update)
    for seed, context in contexts.items():
        assert _states_equal(pf.get_filter_state(context), alone[seed])
    assert not np.array_equal(alone[3].particles, alone[4].particles)


@pytest.mark.parametrize("kind", FILTERS)
@pytest.mark.parametrize("bad", [-1, 2**53, 2.0, True, "1"])
def test_bad_seeds_are_rejected(scene, kind, bad):
    pf = FILTERS[kind](scene)
    with pytest.raises(ValueError, match="seed"):
        pf.set_seed(pf.CreateDefaultContext(), bad)
    with pytest.raises(ValueError, match="seed"):
        FILTERS[kind](scene, seed=bad)


def test_initialize_is_gone_for_set_seed(scene):
    assert not hasattr(IntentParticleFilter(scene), "initialize")
