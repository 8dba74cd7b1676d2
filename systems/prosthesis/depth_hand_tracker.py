"""DepthHandTracker: a hand tracker as a sampled sensor — the paper's overhead depth
camera and PCL palm tracker, or (with another preset) a skeleton tracker's wrist joint."""

from __future__ import annotations

from pydrake.common import RandomGenerator
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from intentsim.systems.prosthesis import tracker_model as tm
from intentsim.systems.shared.system_contexts import as_seed, check_seed, own_context


class DepthHandTracker(LeafSystem):
    """Samples the true palm at the camera's frame rate and reports what the tracker saw.

    Latency, rate-limited lag, calibration bias, noise (white or temporally
    correlated) and burst dropouts are described (with the reasons for their
    defaults) in :mod:`~intentsim.systems.prosthesis.tracker_model`. The defaults
    are the paper's depth-camera palm tracker; pass
    ``tracker_model.skeleton_wrist_tracker()`` for a Kinect-class skeleton
    tracker's wrist joint (the surround world). The constructor's ``seed`` seeds the
    default context and :meth:`set_seed` reseeds one; the seed is a numeric parameter
    of the context (the session's calibration bias is drawn into the state). The same
    seed gives bit-identical measurements.

    .. pydrake_system::

        name: DepthHandTracker
        input_ports:
        - true_position
        output_ports:
        - measured_position
        - measurement_valid

    ``measured_position`` (3, m, scene frame) holds its last valid value through
    dropped frames; ``measurement_valid`` (1) is 1 on a fresh measurement, else 0.
    Both read state only, so the tracker adds no direct feedthrough.
    """

    def __init__(self, params: tm.TrackerParams | None = None, *, seed: int = 0,
                 offset: float = 0.0):
        super().__init__()
        self._params = params or tm.TrackerParams()
        self._params.validate()
        self._layout = tm.state_layout(self._params)
        self.DeclareVectorInputPort("true_position", 3)
        seed = check_seed(seed)  # a float parameter: exact below 2**53
        self._seed_index = self.DeclareNumericParameter(BasicVector([float(seed)]))
        self._state_index = self.DeclareDiscreteState(tm.initial_state(self._params, seed))
        self.DeclarePeriodicDiscreteUpdateEvent(self._params.period, offset, self._update)
        self.DeclareVectorOutputPort(
            "measured_position", 3, self._calc_position,
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "measurement_valid", 1, self._calc_valid,
            prerequisites_of_calc={self.xd_ticket()})

    @property
    def params(self) -> tm.TrackerParams:
        return self._params

    @property
    def period(self) -> float:
        return self._params.period

    def set_seed(self, context, seed: int | RandomGenerator, session: int | None = None
                 ) -> None:
        """Reseed ``context`` (this system's or a root context holding it) and reset the
        tracker.

        ``seed`` (an integer in ``[0, 2**53)``, or one draw of a ``RandomGenerator``)
        drives the per-frame noise and dropouts; ``session`` (default: ``seed``) the
        calibration bias, so several recordings can share one calibration.
        """
        context = own_context(self, context)
        seed = as_seed(seed)
        session = seed if session is None else check_seed(session)
        context.get_mutable_numeric_parameter(self._seed_index).SetAtIndex(0, float(seed))
        context.get_mutable_discrete_state(self._state_index).SetFromVector(
            tm.initial_state(self._params, session))

    def _seed(self, context) -> int:
        return int(context.get_numeric_parameter(self._seed_index).GetAtIndex(0))

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state_index).value()
        true_position = self.get_input_port(0).Eval(context)
        new = tm.step(state, true_position, self._seed(context), self._params)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(new)
        return EventStatus.Succeeded()

    def _calc_position(self, context, output):
        state = context.get_discrete_state(self._state_index).value()
        output.SetFromVector(state[self._layout.output])

    def _calc_valid(self, context, output):
        state = context.get_discrete_state(self._state_index).value()
        output.SetAtIndex(0, float(state[self._layout.valid]))

