"""NearestItem: the trivial intent baseline, the item nearest the hand, as a LeafSystem."""

from __future__ import annotations

from intentsim.systems.prosthesis import baseline_estimators_core as core
from intentsim.systems.prosthesis.baseline_estimator import BaselineEstimator
from intentsim.systems.prosthesis.scene import Scene
from intentsim.systems.shared.system_contexts import check_positive


class NearestItem(BaselineEstimator):
    """Predicts the item nearest the current measurement (a baseline for every table).

    Meant to read the **raw tracker output** (scenario ``prefilter: !NoPrefilter {}``):
    a moving average only delays the position, and the nearest item of a delayed
    hand is the one it was nearest 150 ms ago.

    Every ``period`` seconds (the tracker frame, default 1/30 s), at ``offset``
    into the period (default 2 ms, after the prefilter), the system reads
    ``measurement`` q (3, metres, scene frame) and stores, from
    :func:`~intentsim.systems.prosthesis.baseline_estimators_core.nearest_item_estimate`:

    - ``item_probabilities`` (K): softmax(−‖q − x_k‖ / ℓ), ℓ = ``length_scale``
      (default 0.05 m, the paper's region radius; fixed a priori, not tuned);
      uniform before the first valid measurement;
    - ``predicted_item`` (1): argmin_k ‖q − x_k‖; −1 before the first valid
      measurement and when the two nearest items are equally near (a tie);
    - ``time_to_arrive`` (1): always −1 (not estimated).

    ``measurement_valid`` ≤ 0.5 (unconnected: valid) or a NaN coordinate means no
    measurement this frame: the state, hence every output, stays as it is. The
    first valid frame decides, so :attr:`warmup_frames` is 0 (the shell:
    :class:`~intentsim.systems.prosthesis.baseline_estimator.BaselineEstimator`).

    .. pydrake_system::

        name: NearestItem
        input_ports:
        - measurement
        - measurement_valid
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
    """

    def __init__(self, scene: Scene, *, length_scale: float = core.NEAREST_LENGTH_SCALE,
                 period: float = 1.0 / 30.0, offset: float = 0.002):
        super().__init__(scene, [], period=period, offset=offset)
        self._length_scale = check_positive(length_scale, "length_scale")

    @property
    def warmup_frames(self) -> int:
        """Valid frames at the start of a reach that are always undecided: none."""
        return 0

    @property
    def length_scale(self) -> float:
        return self._length_scale

    def _estimate(self, memory, z, t):
        return memory, core.nearest_item_estimate(self._items, z, self._length_scale)
