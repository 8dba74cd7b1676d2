"""GoalInference: Bayesian goal inference by inverse planning, as a LeafSystem."""

from __future__ import annotations

import math

import numpy as np

from intentsim.systems.prosthesis import baseline_estimators_core as core
from intentsim.systems.prosthesis.baseline_estimator import BaselineEstimator
from intentsim.systems.prosthesis.scene import Scene
from intentsim.systems.shared.system_contexts import check_positive

#: Layout of the ``path`` state vector.
_PATH_SIZE = 10  # start (3), last (3), last_time, path_length, speed, count


class GoalInference(BaselineEstimator):
    """The standard goal predictor of shared-control work (Dragan and Srinivasa, "A
    policy-blending formalism for shared control", IJRR 2013), with straight-line
    costs: the user is taken to move noisily-optimally toward its goal.

    Meant to read the **raw tracker output** (scenario ``prefilter: !NoPrefilter {}``):
    the estimator compares where the hand started with where it is now, and a
    moving average only delays "now".

    With S the reach's first valid measurement, Q the newest one, C(ξ_S→Q) the
    path length travelled since S (the sum of the step lengths between successive
    valid measurements) and V_g(X) = ‖X − x_g‖ the straight distance to item g,
    uniform prior::

        P(g | ξ_S→Q) ∝ exp(−β [C(ξ_S→Q) + V_g(Q) − V_g(S)])

    S, the previous valid point (and its time), C and the last step's speed are
    kept in discrete state. Every ``period`` seconds (default 1/30 s), at
    ``offset`` (default 2 ms, after the prefilter), a valid ``measurement`` (3,
    metres, scene frame) extends the path and, from
    :func:`~intentsim.systems.prosthesis.baseline_estimators_core.goal_inference_estimate`:

    - ``item_probabilities`` (K): the posterior above; uniform before S;
    - ``predicted_item`` (1): its argmax, i.e. argmin_g V_g(Q) − V_g(S); −1
      before S, at S itself (every cost is 0, a tie) and on other ties;
    - ``time_to_arrive`` (1): V_ĝ(Q) / the current speed (the last step's length
      over its duration), seconds; −1 while undecided or below 1 mm/s.

    C is common to every goal, so it cancels in the normalisation: neither the
    decision nor the probabilities depend on it (it is kept, as the paper writes
    the posterior, and readable with :meth:`path`), and the decision does not
    depend on β either.

    **β** (``beta``, 1/m) only shapes the probabilities. The default, 200 /m, was
    chosen on training subjects only: it maximises the mean log-probability of
    the intended item (per reach, over frames 25 to the end as the evaluation
    counts them, then over reaches) on subjects 0–7 of the default dataset
    (``generate_prosthesis_dataset(seed=0)``, 128 reaches), raw tracker output,
    over a grid of 41 values from 0.1 to 1000 /m (optimum 195–200 /m; flat:
    −0.2604 at both). On the held-out subjects 8–9 (32 reaches) it gives a mean
    log-probability of −0.405 (uniform: −1.386; the held-out optimum would be
    about 100 /m, −0.354).

    **"No item"** (``no_item_margin`` δ, metres; None: the K items only): a goal the hand
    always comes δ nearer to, cost_∅ = C(ξ_S→Q) − δ, so it leads until some item has come
    δ nearer since S (see
    :func:`~intentsim.systems.prosthesis.baseline_estimators_core.goal_inference_estimate`);
    then ``item_probabilities`` has K + 1 entries, "no item" last, and
    ``predicted_item`` is −2 while it leads.

    ``measurement_valid`` ≤ 0.5 (unconnected: valid) or a NaN coordinate means no
    measurement this frame: the state and the outputs stay as they are, and the
    next valid step spans the gap. The first valid frame (S) is always
    undecided: :attr:`warmup_frames` is 1. One instance follows one reach from
    its first frame; :meth:`reset` starts another (the shell:
    :class:`~intentsim.systems.prosthesis.baseline_estimator.BaselineEstimator`).

    .. pydrake_system::

        name: GoalInference
        input_ports:
        - measurement
        - measurement_valid
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
    """

    def __init__(self, scene: Scene, beta: float = core.GOAL_INFERENCE_BETA, *,
                 period: float = 1.0 / 30.0, offset: float = 0.002,
                 no_item_margin: float | None = None):
        if no_item_margin is not None and not (math.isfinite(no_item_margin)
                                               and no_item_margin >= 0):
            raise ValueError(f"no_item_margin: must be >= 0 m, got {no_item_margin!r}")
        super().__init__(scene, self._pack(core.initial_path_state()), period=period,
                         offset=offset, no_item=no_item_margin is not None)
        self._beta = check_positive(beta, "beta")
        self._no_item_margin = no_item_margin

    @property
    def warmup_frames(self) -> int:
        """Valid frames at the start of a reach that are always undecided: S itself."""
        return 1

    @property
    def beta(self) -> float:
        return self._beta

    def path(self, context) -> core.PathState:
        """The path state (S, last point and time, C, speed, count) in ``context``, this
        system's own context (a copy)."""
        return self._unpack(self.memory(context))

    @staticmethod
    def _pack(path: core.PathState) -> np.ndarray:
        return np.concatenate([path.start, path.last,
                               [path.last_time, path.path_length, path.speed, path.count]])

    @staticmethod
    def _unpack(vector) -> core.PathState:
        v = np.array(vector, dtype=float)
        return core.PathState(v[0:3], v[3:6], float(v[6]), float(v[7]), float(v[8]),
                              int(v[9]))

    def _estimate(self, memory, z, t):
        path = core.extend_path(self._unpack(memory), z, t)
        return self._pack(path), core.goal_inference_estimate(
            self._items, path, self._beta, no_item_margin=self._no_item_margin)
