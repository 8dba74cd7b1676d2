"""GoalFilter: the learned, layout-free recursive goal filter, as a LeafSystem."""

from __future__ import annotations

import numpy as np

from intentsim.systems.prosthesis import goal_filter_core as gf
from intentsim.systems.prosthesis.baseline_estimator import BaselineEstimator
from intentsim.systems.prosthesis.scene import Scene


class GoalFilter(BaselineEstimator):
    """A posterior over the scene's K items, updated every camera frame by a learned
    log-linear likelihood of candidate-relative cues and a switching prior
    (Jain and Argall, IROS 2018 / THRI 2020), with one weight vector for every
    item: a model fitted on one table runs on any number of items in any layout.
    The equations are in :mod:`~intentsim.systems.prosthesis.goal_filter_core`;
    the fit in :mod:`~intentsim.diagrams.prosthesis.goal_filter_fit`.

    Meant to read the **raw tracker output** (scenario ``prefilter: !NoPrefilter
    {}``), as goal inference: its cues compare where the hand started with where
    it is now, and it smooths its own velocity over ``model.velocity_frames``.

    The whole filter state (log-posterior, start point and time, previous and
    newest point, path length, the recent velocity window, the frame count and
    the per-item bow sums: :class:`~intentsim.systems.prosthesis.goal_filter_core.
    GoalFilterState`) is one discrete state vector. Every ``period`` seconds
    (default 1/30 s), at ``offset`` (default 2 ms, after the prefilter), a valid
    ``measurement`` (3, metres, scene frame) is one
    :func:`~intentsim.systems.prosthesis.goal_filter_core.step`, giving:

    - ``item_probabilities`` (K): the posterior b_t; uniform before the first
      valid frame and on it (every cue is 0 there);
    - ``predicted_item`` (1): argmax_k b_t(k); −1 before and on the first valid
      frame and on ties;
    - ``time_to_arrive`` (1): the fitted regression to the predicted item
      (seconds, in [0, ``model.max_time_to_arrive``]); −1 while undecided.

    A model fitted on movements toward no item (the mixed protocol) judges "no item"
    (``model.judges_no_item``): ``item_probabilities`` then has K + 1 entries, "no
    item" last, and ``predicted_item`` is −2 (``time_to_arrive`` −1) while it leads.

    ``measurement_valid`` ≤ 0.5 (unconnected: valid) or a NaN coordinate means no
    measurement this frame: the state and the outputs stay as they are (the
    next valid frame spans the gap). The first valid frame is always undecided:
    :attr:`warmup_frames` is 1 (the second valid frame already has a velocity
    and a path). One instance follows one reach from its first frame;
    :meth:`reset` starts another. Outputs are state outputs (no direct
    feedthrough). Raises ValueError at construction for coinciding items.

    .. pydrake_system::

        name: GoalFilter
        input_ports:
        - measurement
        - measurement_valid
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
    """

    def __init__(self, scene: Scene, model: gf.GoalFilterModel, *, period: float = 1.0 / 30.0,
                 offset: float = 0.002):
        if not isinstance(model, gf.GoalFilterModel):
            raise ValueError(f"model must be a GoalFilterModel, got {type(model).__name__}")
        items = gf.check_goal_items(scene.item_positions)
        self._model = model
        self._shapes = _shapes(model, len(items))
        super().__init__(scene, self._pack(gf.initial_state(model, len(items))), period=period,
                         offset=offset, no_item=model.judges_no_item)

    @property
    def warmup_frames(self) -> int:
        """Valid frames at the start of a reach that are always undecided: the first."""
        return 1

    @property
    def model(self) -> gf.GoalFilterModel:
        return self._model

    def filter_state(self, context) -> gf.GoalFilterState:
        """The filter state in ``context`` (this system's own context; a copy)."""
        return self._unpack(self.memory(context))

    def _pack(self, state: gf.GoalFilterState) -> np.ndarray:
        return np.concatenate([np.ravel(np.asarray(value, dtype=float)) for value in state])

    def _unpack(self, vector) -> gf.GoalFilterState:
        v = np.array(vector, dtype=float)
        fields, i = [], 0
        for shape in self._shapes:
            n = int(np.prod(shape))
            fields.append(v[i:i + n].reshape(shape) if shape else float(v[i]))
            i += n
        count = gf.GoalFilterState._fields.index("count")
        fields[count] = int(fields[count])
        return gf.GoalFilterState(*fields)

    def _estimate(self, memory, z, t):
        state, estimate = gf.step(self._model, self._items, self._unpack(memory), t, z)
        return self._pack(state), estimate


def _shapes(model: gf.GoalFilterModel, num_items: int) -> list[tuple[int, ...]]:
    """The shape of each :class:`GoalFilterState` field, in order (() for a scalar)."""
    state = gf.initial_state(model, num_items)
    return [np.shape(value) for value in state]
