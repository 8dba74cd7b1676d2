"""Stepping an intent estimator by hand: forced updates on fixed inputs (test helper)."""

import numpy as np

from intentsim.systems.prosthesis.scene import make_scene

#: Three items 20 cm apart on a line, 10 cm behind Γ.
TOY = make_scene(["a", "b", "c"], [[-0.2, 0.0, -0.1], [0.0, 0.0, -0.1], [0.2, 0.0, -0.1]])
CONTRACT = ["item_probabilities", "predicted_item", "time_to_arrive"]


def step(system, context, z, t=0.0, valid=None):
    """One forced update on fixed inputs, written back into ``context``."""
    context.SetTime(t)
    system.GetInputPort("measurement").FixValue(context, np.asarray(z, dtype=float))
    if valid is not None:
        system.GetInputPort("measurement_valid").FixValue(context, [float(valid)])
    update = system.AllocateDiscreteVariables()
    system.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)


def state_of(context):
    """Every discrete state group, concatenated (a copy)."""
    return np.concatenate([context.get_discrete_state(i).get_value()
                           for i in range(context.num_discrete_state_groups())])


def outputs(system, context):
    return {name: system.GetOutputPort(name).Eval(context).copy() for name in CONTRACT}


def assert_in_range(probabilities, predicted, time_to_arrive, num_items, no_item=False):
    """The estimator contract's ranges, on one frame or a run's rows: a finite distribution
    over the items (and "no item", last, for an estimator that judges it), an item index
    or −1 (or −2, "no item"), a time to arrive ≥ 0 or exactly −1."""
    p = np.atleast_2d(probabilities)
    assert p.shape[1] == num_items + int(no_item)
    assert np.all(np.isfinite(p)) and np.all(p >= 0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)
    allowed = set(range(-1, num_items)) | ({-2} if no_item else set())
    assert set(np.unique(predicted).tolist()) <= allowed
    tta = np.asarray(time_to_arrive)
    assert np.all(np.isfinite(tta)) and np.all((tta >= 0) | (tta == -1.0))


def assert_outputs_in_range(system, context, no_item=False):
    out = outputs(system, context)
    assert_in_range(out["item_probabilities"], out["predicted_item"], out["time_to_arrive"],
                    len(out["item_probabilities"]) - int(no_item), no_item)


def assert_estimator_contract(system, num_items, no_item=False):
    """The estimator port contract: inputs ``measurement`` and ``measurement_valid``; outputs
    ``item_probabilities`` (K, or K + 1 with "no item"), ``predicted_item`` and
    ``time_to_arrive`` (1); no output feeds through from an input (the outputs read state
    only)."""
    assert [system.get_input_port(i).get_name() for i in range(system.num_input_ports())] == [
        "measurement", "measurement_valid"]
    sizes = {system.get_output_port(i).get_name(): system.get_output_port(i).size()
             for i in range(system.num_output_ports())}
    assert sizes == {"item_probabilities": num_items + int(no_item), "predicted_item": 1,
                     "time_to_arrive": 1}
    for i in range(system.num_input_ports()):
        for j in range(system.num_output_ports()):
            assert not system.HasDirectFeedthrough(i, j)


def assert_stream_in_range(system, positions, dt=1.0 / 30.0):
    """Step a fresh context through ``positions``, one frame each ``dt``; after every
    frame the outputs honour the contract's ranges."""
    context = system.CreateDefaultContext()
    for k, z in enumerate(positions):
        step(system, context, z, k * dt)
        assert_outputs_in_range(system, context)
