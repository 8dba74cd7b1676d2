"""The run-size estimates and their limits, against hand-computed numbers."""

from __future__ import annotations

import pytest

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.shared import budget


def test_a_particle_filters_cost_grows_with_particles_and_iterations():
    memory, per_frame = budget.estimator_cost(ps.ParticleFilter(num_particles=1000,
                                                                iterations=10))
    assert memory == 1000 * budget.PARTICLE_BYTES
    assert per_frame == pytest.approx(1000 * 10 * 0.25e-6)
    _, per_frame_3d = budget.estimator_cost(ps.ParticleFilter3D(num_particles=1000))
    assert per_frame_3d > per_frame
    assert budget.estimator_cost(ps.Heading()) == (0.0, 0.0)


def test_limits_refuse_above_and_allow_on_request():
    budget.check("x", memory=budget.MEMORY_LIMIT, seconds=budget.TIME_LIMIT)  # at the limits
    with pytest.raises(budget.BudgetError, match=r"x: needs about 8.5 GiB \(limits 8 GiB"):
        budget.check("x", memory=8.5 * 2**30)
    with pytest.raises(budget.BudgetError, match=r"needs about 2 h .*--no-limits"):
        budget.check("x", seconds=7200)
    budget.check("x", memory=1e15, seconds=1e9, allowed=True)
    # the shipped configurations run far inside them: a 200-reach evaluation of the PF
    budget.check_estimator("pf", ps.ParticleFilter(), frames=200 * 100)
    with pytest.raises(budget.BudgetError):
        budget.check_teleop("teleop", simulated_seconds=budget.TIME_LIMIT
                            / budget.TELEOP_SECONDS_PER_SECOND + 1)
