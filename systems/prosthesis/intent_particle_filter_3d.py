"""IntentParticleFilter3D: the plane-free intent particle filter as a Drake LeafSystem.

A thin shell around
:class:`~intentsim.systems.prosthesis.particle_filter_3d_core.Filter3DCore`
(Sharif et al.'s Algorithm 1 with goal points in 3D instead of crossings of a
plane Γ; the cues are in :mod:`~intentsim.systems.prosthesis.intent_cues_3d`).
Every modelling choice is documented in those two modules; this one maps the
filter's state onto Drake discrete state (the shell both filters share,
:class:`~intentsim.systems.prosthesis.particle_filter_system.ParticleFilterSystem`) and its
estimates onto output ports.
"""

from __future__ import annotations

import numpy as np

from intentsim.systems.prosthesis.particle_filter_3d_core import (
    Filter3DCore,
    Filter3DState,
    ParticleFilter3DParams,
)
from intentsim.systems.prosthesis.particle_filter_system import ParticleFilterSystem


class IntentParticleFilter3D(ParticleFilterSystem):
    """Which object a reaching hand is going for, anywhere around it, and when it gets there.

    Works on any scene (a plane Γ, if the scene has one, is not used): it needs
    the objects' positions and the region radius. Periodic discrete update every
    ``period`` seconds (default 1/30 s) at ``offset`` (default 2 ms, after a
    prefilter at 1 ms); each update is one time step of the filter on the current
    ``measurement`` (scene frame, metres). ``measurement_valid`` <= 0.5 (an
    unconnected port means valid) or a NaN coordinate skips the measurement
    update (prediction only) and counts the step in ``skipped_measurements``.
    The update is also a forced discrete update, so
    ``CalcForcedDiscreteVariableUpdate`` steps the filter by one frame.

    Outputs (all read the discrete state only: no direct feedthrough):

    - ``item_probabilities`` (K): softmax of −D_k, the divergences of the 3D
      object kernels from the particle posterior; uniform until the first
      decision;
    - ``predicted_item`` (1): argmin_k D_k; −1 until T updates have run (its first
      path fit; :attr:`warmup_frames`), on ties and on a degenerate particle set;
    - ``time_to_arrive`` (1): the particles' weighted mean t_a, seconds, >= 0;
    - ``particles`` (3M): each particle's goal point [g_x, g_y, g_z], scene
      frame, flattened row-major (for Meshcat);
    - ``particle_weights`` (M): their normalised weights;
    - ``skipped_measurements`` (1): invalid measurements since the reach began;
    - ``item_divergences`` (K): the D_k themselves (nats).

    Randomness is a function of the context: the seed is part of the discrete
    state and each step draws from a generator seeded by (seed, step). The
    constructor's ``seed`` seeds the default context; :meth:`set_seed` (an
    integer, or one draw from a ``RandomGenerator``) starts a reach with another.
    The same seed and inputs give bit-identical outputs.

    .. pydrake_system::

        name: IntentParticleFilter3D
        input_ports:
        - measurement
        - measurement_valid
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
        - particles
        - particle_weights
        - skipped_measurements
        - item_divergences
    """

    _STATE = Filter3DState
    _PARTICLES = "goals"

    def __init__(self, scene, params: ParticleFilter3DParams | None = None, *,
                 period: float = 1.0 / 30.0, offset: float = 0.002, seed: int = 0):
        super().__init__(Filter3DCore(scene, params), period=period, offset=offset, seed=seed)

    @property
    def core(self) -> Filter3DCore:
        """The pure filter this system runs (scene, params)."""
        return self._core

    def get_filter_state(self, context) -> Filter3DState:
        """The filter's state in ``context`` (own or root) as a :class:`Filter3DState` (copies)."""
        return super().get_filter_state(context)

    # -- implementation -------------------------------------------------------

    def _pack_own(self, s: Filter3DState) -> dict[str, np.ndarray]:
        return {"goals": s.particles[:, :3], "times": s.particles[:, 3], "history": s.history,
                "paths": s.paths, "start": s.start}  # start: the reach's first valid measurement

    def _unpack_own(self, get) -> dict:
        return {"particles": np.column_stack([get("goals"), get("times")]),
                "history": get("history"), "paths": get("paths"), "start": get("start")}
