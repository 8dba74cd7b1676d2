"""IntentParticleFilter: the particle-filter intent estimator as a Drake LeafSystem.

A thin shell around :class:`~intentsim.systems.prosthesis.particle_filter_core.IntentFilterCore`
(Sharif et al., section 2.2, Algorithm 1; the weight functions of section 2.3
are in :mod:`~intentsim.systems.prosthesis.intent_cues`). Every choice the paper leaves
open is documented in those two modules; this one only maps the filter's state
onto Drake discrete state (the shell both filters share,
:class:`~intentsim.systems.prosthesis.particle_filter_system.ParticleFilterSystem`) and its
estimates onto output ports.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from intentsim.systems.prosthesis.particle_filter_core import (
    FilterState,
    IntentFilterCore,
    ParticleFilterParams,
)
from intentsim.systems.prosthesis.particle_filter_system import ParticleFilterSystem
from intentsim.systems.prosthesis.scene import Scene


class IntentParticleFilter(ParticleFilterSystem):
    """Which item a reaching hand is going for, and when it will get there.

    Periodic discrete update every ``period`` seconds (the tracker's frame
    period, default 1/30 s), at ``offset`` seconds into the period (default
    2 ms: after the prefilter, which runs 1 ms after the camera frame, so each
    frame is used in its own period). Each update is one time step of the
    filter on the current ``measurement`` (scene frame, metres, already
    prefiltered upstream). ``measurement_valid`` <= 0.5, or a NaN coordinate,
    skips the measurement update (prediction only) and counts the step in
    ``skipped_measurements``; an unconnected ``measurement_valid`` means valid.
    The update is also a forced discrete update, so
    ``CalcForcedDiscreteVariableUpdate`` steps the filter by one frame.

    Outputs (all read the discrete state only: no direct feedthrough):

    - ``item_probabilities`` (K): softmax of -D_KL (eq. 11); uniform until the
      first inference;
    - ``predicted_item`` (1): argmin_k D_KL, or -1 ("none") until T+Q updates
      have run in the reach (since the default context or :meth:`set_seed`: the
      first T+Q samples at frame times);
    - ``time_to_arrive`` (1): the particles' weighted mean t_a, seconds, >= 0;
    - ``particles`` (3M): [p_x, p_y, t_a] per particle, flattened row-major,
      Γ frame (use ``scene.from_plane`` on [p_x, p_y, 0] to draw them);
    - ``particle_weights`` (M): their normalised weights;
    - ``skipped_measurements`` (1): invalid measurements since the reach began;
    - ``item_divergences`` (K): D_KL(I_k || ω) themselves.

    Cues with extra inputs (see :mod:`~intentsim.systems.prosthesis.intent_cues`) add one
    vector input port each, named as the cue asks, after ``measurement_valid``.

    Randomness is a function of the context: the seed is part of the discrete
    state, and each step draws from a generator seeded by (seed, step). The
    constructor's ``seed`` seeds the default context; :meth:`set_seed` (an
    integer, or one draw of a ``RandomGenerator``) starts a reach with another.
    Drake's ``SetRandomContext`` cannot be customised from Python: it resets the
    default state (use ``system_contexts.randomize_context`` to seed from its
    generator too). The same seed and inputs give bit-identical outputs.

    .. pydrake_system::

        name: IntentParticleFilter
        input_ports:
        - measurement
        - measurement_valid
        - <cue inputs, if any>
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
        - particles
        - particle_weights
        - skipped_measurements
        - item_divergences
    """

    _STATE = FilterState

    def __init__(self, scene: Scene, params: ParticleFilterParams | None = None,
                 cues: Sequence | None = None, *, period: float = 1.0 / 30.0,
                 offset: float = 0.002, seed: int = 0):
        super().__init__(IntentFilterCore(scene, params, cues), period=period, offset=offset,
                         seed=seed)

    @property
    def core(self) -> IntentFilterCore:
        """The pure filter this system runs (scene, params, cues)."""
        return self._core

    def get_filter_state(self, context) -> FilterState:
        """The filter's state in ``context`` (own or root) as a :class:`FilterState` (copies)."""
        return super().get_filter_state(context)

    # -- implementation -----------------------------------------------------

    def _declare_inputs(self) -> None:
        self._cue_inputs = []
        names = {"measurement", "measurement_valid"}
        for cue in self._core.cues:
            for name, size in getattr(cue, "input_ports", ()):
                if name in names:
                    raise ValueError(f"cue {cue!r} asks for input port {name!r}, already declared")
                names.add(name)
                self._cue_inputs.append((name, self.DeclareVectorInputPort(name, int(size))))

    def _pack_own(self, s: FilterState) -> dict[str, np.ndarray]:
        return {"particles": s.particles, "history": s.history, "features": s.features}

    def _unpack_own(self, get) -> dict:
        return {"particles": get("particles"), "history": get("history"),
                "features": get("features")}

    def _step(self, context, state: FilterState, z, valid: bool) -> FilterState:
        inputs = {
            name: (port.Eval(context) if port.HasValue(context) else None)
            for name, port in self._cue_inputs
        }
        return self._core.step(state, context.get_time(), z, valid, inputs)
