"""ParticleFilterSystem: the shell both intent particle filters share (not a system on its own).

A filter core (:class:`~intentsim.systems.prosthesis.particle_filter_core.IntentFilterCore`,
:class:`~intentsim.systems.prosthesis.particle_filter_3d_core.Filter3DCore`) keeps its
whole state in a dataclass; this shell holds that state in Drake discrete state, one
group per field, steps it on each frame's ``measurement`` and ``measurement_valid``, and
exposes the estimator contract and the filter's diagnostics as state outputs
(:data:`OUTPUT_PORTS`). A subclass says only how its core's own fields (particles, history,
features) map onto groups, and which further inputs its core's step reads.
"""

from __future__ import annotations

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from intentsim.systems.shared.system_contexts import (
    as_seed,
    check_seed,
    check_timing,
    declare_periodic_update,
    own_context,
)

#: Names of the estimator-contract and diagnostic outputs, in declaration order.
OUTPUT_PORTS = (
    "item_probabilities",
    "predicted_item",
    "time_to_arrive",
    "particles",
    "particle_weights",
    "skipped_measurements",
    "item_divergences",
)


class ParticleFilterSystem(LeafSystem):
    """A filter core stepped every ``period`` s at ``offset`` (periodic and forced update).

    Subclasses set ``_STATE`` (the core's state dataclass) and ``_PARTICLES`` (the group
    the ``particles`` output shows), and implement :meth:`_pack_own` and
    :meth:`_unpack_own`; they may declare more inputs in :meth:`_declare_inputs` and read
    them in :meth:`_step`. Each group's shape is that of its array in the initial state.
    ``means`` holds the core's ``previous_mean`` and ``motion``, of equal length.

    Seeding (as every stochastic system here): the constructor's ``seed`` is the default
    context's, :meth:`set_seed` reseeds a context; the seed is held in the ``counters``
    group, beside the step index, and each step draws from a generator seeded by both.
    """

    _STATE: type
    _PARTICLES = "particles"

    def __init__(self, core, *, period: float, offset: float, seed: int):
        super().__init__()
        self._period, offset = check_timing(period, offset)
        self._core = core
        self._measurement = self.DeclareVectorInputPort("measurement", 3)
        self._valid = self.DeclareVectorInputPort("measurement_valid", 1)
        self._declare_inputs()
        default = self._pack(core.initial_state(check_seed(seed)))
        self._shapes = {name: value.shape for name, value in default.items()}
        self._index = {name: self.DeclareDiscreteState(BasicVector(value.ravel()))
                       for name, value in default.items()}
        declare_periodic_update(self, self._period, offset, self._update)
        groups = ("item_probabilities", "predicted_item", "time_to_arrive", self._PARTICLES,
                  "weights", "skipped", "item_divergences")
        for port, group in zip(OUTPUT_PORTS, groups, strict=True):
            self.DeclareStateOutputPort(port, self._index[group])

    # -- public API -----------------------------------------------------------

    @property
    def core(self):
        """The pure filter this system runs."""
        return self._core

    @property
    def period(self) -> float:
        return self._period

    @property
    def warmup_frames(self) -> int:
        """Frames before the first decision (the core's ``warmup``): the paper PF's T + Q,
        the frames its protocol excludes (it needs T + Q samples: ``predicted_item`` is −1
        on the first T + Q − 1 frames); pf3d's T, its first path fit."""
        return int(self._core.warmup)

    def set_seed(self, context, seed: int | RandomGenerator) -> None:
        """Reseed ``context`` and start a new reach in it: fresh particles from ``seed``.

        ``seed`` is an integer in ``[0, 2**53)`` or a pydrake ``RandomGenerator``
        (one draw from it becomes the seed). Clears the history, the estimates
        and the counters; equivalent to a default context built with that seed.
        ``context`` is this system's context or the root context of a diagram
        holding it.
        """
        self.set_filter_state(context, self._core.initial_state(as_seed(seed)))

    def get_filter_state(self, context):
        """The core's state in ``context`` (own or root), as copies."""
        return self._unpack(own_context(self, context), copy=True)

    def set_filter_state(self, context, state) -> None:
        """Write a core state (e.g. an edited :meth:`get_filter_state`) into ``context``."""
        context = own_context(self, context)
        for name, value in self._pack(state).items():
            context.SetDiscreteState(self._index[name], value.ravel())

    def skipped_measurements(self, context) -> int:
        """Invalid measurements since the last :meth:`set_seed` (own or root context)."""
        context = own_context(self, context)
        return int(context.get_discrete_state(self._index["skipped"]).GetAtIndex(0))

    # -- what a subclass says -------------------------------------------------

    def _declare_inputs(self) -> None:
        """Declare inputs beyond ``measurement`` and ``measurement_valid`` (none)."""

    def _pack_own(self, state) -> dict[str, np.ndarray]:
        """The core state's own fields as arrays, by group name (in their own shapes)."""
        raise NotImplementedError

    def _unpack_own(self, get) -> dict:
        """The core state's own fields, from ``get(group name)`` (arrays in their shapes)."""
        raise NotImplementedError

    def _step(self, context, state, z, valid: bool):
        return self._core.step(state, context.get_time(), z, valid)

    # -- implementation -------------------------------------------------------

    def _pack(self, s) -> dict[str, np.ndarray]:
        return {
            **self._pack_own(s),
            "weights": s.weights,
            "means": np.concatenate([s.previous_mean, s.motion]),
            "counters": np.array([s.seed, s.step, s.received], dtype=float),
            "skipped": np.array([s.skipped], dtype=float),
            "item_probabilities": s.item_probabilities,
            "item_divergences": s.item_divergences,
            "predicted_item": np.array([s.predicted_item], dtype=float),
            "time_to_arrive": np.array([s.time_to_arrive], dtype=float),
        }

    def _unpack(self, context, copy: bool = False):
        def get(name):
            value = context.get_discrete_state(self._index[name]).get_value()
            value = value.reshape(self._shapes[name])
            return value.copy() if copy else value

        means, counters = get("means"), get("counters")
        half = means.size // 2
        return self._STATE(
            **self._unpack_own(get),
            weights=get("weights"),
            previous_mean=means[:half],
            motion=means[half:],
            item_probabilities=get("item_probabilities"),
            item_divergences=get("item_divergences"),
            predicted_item=int(get("predicted_item")[0]),
            time_to_arrive=float(get("time_to_arrive")[0]),
            seed=int(counters[0]),
            step=int(counters[1]),
            received=int(counters[2]),
            skipped=int(get("skipped")[0]),
        )

    def _update(self, context, discrete_state):
        z = self._measurement.Eval(context)
        valid = True
        if self._valid.HasValue(context):
            valid = bool(self._valid.Eval(context)[0] > 0.5)
        new = self._step(context, self._unpack(context), z, valid)
        for name, value in self._pack(new).items():
            discrete_state.get_mutable_vector(self._index[name]).SetFromVector(value.ravel())
        return EventStatus.Succeeded()
