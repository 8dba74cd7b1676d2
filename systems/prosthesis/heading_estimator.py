"""Heading: the intent baseline that follows the direction the hand moves in, as a LeafSystem."""

from __future__ import annotations

import numpy as np

from intentsim.systems.prosthesis import baseline_estimators_core as core
from intentsim.systems.prosthesis.baseline_estimator import BaselineEstimator
from intentsim.systems.prosthesis.scene import Scene
from intentsim.systems.shared.system_contexts import check_positive


class Heading(BaselineEstimator):
    """Predicts the item best aligned with the hand's recent displacement.

    Meant to read the **scenario's prefilter**, the paper's moving average of 10
    (``prefilter: !MovingAverage {window: 10}``, the default): the displacement
    over a few raw frames is mostly tracker noise.

    The last ``frames`` + 1 valid measurements (positions q and their times t)
    are kept in discrete state, oldest first. Every ``period`` seconds (default
    1/30 s), at ``offset`` (default 2 ms, after the prefilter), a valid
    ``measurement`` (3, metres, scene frame) enters the window and, from
    :func:`~intentsim.systems.prosthesis.baseline_estimators_core.heading_estimate`
    with d = q_now − q_oldest (the displacement over the last ``frames`` valid
    measurements):

    - ``predicted_item`` (1): argmax_k cos∠(d, x_k − q_now); −1 until ``frames`` + 1
      valid measurements have arrived, and on ties (best two cosines equal within
      1e-9; a hand that has not moved at all scores every item 0);
    - ``item_probabilities`` (K): softmax(cos / τ), τ = ``temperature`` (default
      0.1: a lead of 0.1 in cosine is a factor e; fixed a priori, not tuned);
      uniform while undecided;
    - ``time_to_arrive`` (1): ‖x_ĝ − q_now‖ / speed, speed = ‖d‖ / (t_now − t_oldest)
      (seconds); −1 while undecided or when the speed is below 1 mm/s.

    ``measurement_valid`` ≤ 0.5 (unconnected: valid) or a NaN coordinate means no
    measurement this frame: the window and the outputs stay as they are (so the
    displacement spans the last ``frames`` *valid* measurements). The first
    ``frames`` valid frames are always undecided: :attr:`warmup_frames` =
    ``frames`` (the shell:
    :class:`~intentsim.systems.prosthesis.baseline_estimator.BaselineEstimator`).

    .. pydrake_system::

        name: Heading
        input_ports:
        - measurement
        - measurement_valid
        output_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
    """

    def __init__(self, scene: Scene, frames: int = 5, *,
                 temperature: float = core.HEADING_TEMPERATURE,
                 period: float = 1.0 / 30.0, offset: float = 0.002):
        if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
            raise ValueError(f"frames must be an integer >= 1, got {frames!r}")
        # memory: the window of [x, y, z, t] rows, oldest first, then how many are filled
        super().__init__(scene, np.zeros(4 * (int(frames) + 1) + 1), period=period,
                         offset=offset)
        self._frames = int(frames)
        self._temperature = check_positive(temperature, "temperature")

    @property
    def warmup_frames(self) -> int:
        """Valid frames at the start of a reach that are always undecided: ``frames``."""
        return self._frames

    @property
    def frames(self) -> int:
        return self._frames

    @property
    def temperature(self) -> float:
        return self._temperature

    def window(self, context) -> tuple[np.ndarray, int]:
        """The stored ``(frames + 1, 4)`` window of ``[x, y, z, t]`` rows, oldest first
        (a copy), and how many of its last rows are filled; ``context`` is this
        system's own context."""
        return self._unpack(self.memory(context))

    def _unpack(self, memory):
        return memory[:-1].reshape(self._frames + 1, 4), int(memory[-1])

    def _estimate(self, memory, z, t):
        window, count = core.push_window(*self._unpack(memory), np.append(z, t))
        estimate = core.heading_estimate(self._items, window, count, self._temperature)
        return np.append(window.ravel(), count), estimate
