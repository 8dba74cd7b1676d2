"""GraspController: pre-shape and close a prosthetic hand from any intent estimate."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from intentsim.systems.prosthesis import grasp_controller_core as core
from intentsim.systems.prosthesis import prosthetic_hand_core as hand
from intentsim.systems.prosthesis.scene import Scene


class GraspController(LeafSystem):
    """Reads an estimator's port contract and commands a
    :class:`~intentsim.systems.prosthesis.prosthetic_hand.ProstheticHand`: hold open
    while undecided, pre-shape the leading item's grasp once confident, close so that
    the hand is closed at the predicted arrival (the rules, the fallback for
    estimators without a time to arrive, and the parameters are in
    :mod:`~intentsim.systems.prosthesis.grasp_controller_core`).

    .. pydrake_system::

        name: GraspController
        input_ports:
        - item_probabilities
        - predicted_item
        - time_to_arrive
        - palm_position
        - palm_valid
        output_ports:
        - grip_command
        - aperture_command
        - closing_item

    Inputs: the estimator contract (``item_probabilities`` (K), ``predicted_item``
    (1; −1 undecided), ``time_to_arrive`` (1, s; −1 not estimated)),
    ``palm_position`` (3, m, scene frame: the tracker's measurement, for the approach
    gate, the distance fallback and the kinematic timings -- left unconnected, the
    controller pre-shapes but never closes) and ``palm_valid`` (1; 0: a dropout,
    the palm is taken as NaN for that frame; left unconnected: always valid). Outputs
    (computed from state only, so the loop through the hand has no algebraic
    loop): ``grip_command`` (1; a pattern index, −1 none), ``aperture_command``
    (1, m), ``closing_item`` (1; the item closed on, −1 while open).

    The plan (grasps, widths, closing lead times) comes from the ``scene`` and the
    hand's parameters ``hand_params`` (the controller knows its hand). A periodic
    discrete update every ``period`` seconds at ``offset`` (just after the
    estimator's update in the same frame) takes one frame of the estimate and of
    the palm (the ``timing`` modes other than ``estimate`` time the closure from the
    palms of the last ``tau_window`` or ``fit_window`` frames, held in the discrete
    state, as is the hand the commands have moved, the pre-close's efference copy);
    it is also a forced discrete update.
    """

    def __init__(self, scene: Scene, params: core.GraspControllerParams | None = None,
                 hand_params: hand.HandParams | None = None, *, period: float = 1.0 / 30.0,
                 offset: float = 0.0, no_item: bool = False):
        super().__init__()
        self._params = core.GraspControllerParams() if params is None else params
        self._params.validate()
        hand_params = hand.HandParams() if hand_params is None else hand_params
        hand_params.validate()
        if not period > 0 or not offset >= 0:
            raise ValueError(f"period must be > 0 and offset >= 0, got {period!r}, {offset!r}")
        self._plan = core.GraspPlan.of(scene, hand_params, period=period)
        self._window = self._params.history_frames
        # K probabilities, K + 1 from an estimator that judges "no item" (its last entry)
        self._probabilities = self.DeclareVectorInputPort("item_probabilities",
                                                          scene.num_items + int(no_item))
        self._predicted = self.DeclareVectorInputPort("predicted_item", 1)
        self._time_to_arrive = self.DeclareVectorInputPort("time_to_arrive", 1)
        self._palm = self.DeclareVectorInputPort("palm_position", 3)
        self._palm_valid = self.DeclareVectorInputPort("palm_valid", 1)
        self._state = self.DeclareDiscreteState(self._state_vector(core.ControllerState()))
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        state_only = {self.xd_ticket()}
        self.DeclareVectorOutputPort("grip_command", 1, self._calc_grip,
                                     prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("aperture_command", 1, self._calc_aperture,
                                     prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("closing_item", 1, self._calc_closing,
                                     prerequisites_of_calc=state_only)

    @property
    def params(self) -> core.GraspControllerParams:
        return self._params

    @property
    def plan(self) -> core.GraspPlan:
        return self._plan

    def controller_state(self, context) -> core.ControllerState:
        value = context.get_discrete_state(self._state).get_value()
        rows = value[2:2 + 3 * self._window].reshape(self._window, 3)
        filled = int(value[2 + 3 * self._window])  # palms seen so far, up to the window
        palms = tuple(tuple(float(x) for x in row) for row in rows[self._window - filled:])
        aperture, grip, pending, elapsed = value[3 + 3 * self._window:].tolist()
        return core.ControllerState(int(value[0]), int(value[1]), palms,
                                    hand.HandState(aperture, int(grip), int(pending), elapsed))

    def _state_vector(self, state: core.ControllerState) -> np.ndarray:
        """[shaped_item, closing_item, palms (window x 3, oldest first, NaN-padded in
        front), number of palms held, the hand's efference copy (aperture, grip, pending
        grip, switch elapsed)]."""
        rows = np.full((self._window, 3), np.nan)
        if state.palms:
            rows[self._window - len(state.palms):] = state.palms
        h = state.hand_state or self._plan.open_hand()
        return np.concatenate([[state.shaped_item, state.closing_item], rows.reshape(-1),
                               [len(state.palms)],
                               [h.aperture, h.grip, h.pending_grip, h.switch_elapsed]]
                              ).astype(float)

    def _update(self, context, discrete_state):
        palm = np.full(3, np.nan)
        if self._palm.HasValue(context) and not (
                self._palm_valid.HasValue(context) and self._palm_valid.Eval(context)[0] < 0.5):
            palm = self._palm.Eval(context)
        state = core.controller_step(
            self.controller_state(context), self._probabilities.Eval(context),
            self._predicted.Eval(context), float(self._time_to_arrive.Eval(context)[0]),
            palm, self._plan, self._params)
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            self._state_vector(state))
        return EventStatus.Succeeded()

    def _commands(self, context) -> tuple[float, float]:
        return core.commands(self.controller_state(context), self._plan, self._params)

    def _calc_grip(self, context, output):
        output.SetAtIndex(0, self._commands(context)[0])

    def _calc_aperture(self, context, output):
        output.SetAtIndex(0, self._commands(context)[1])

    def _calc_closing(self, context, output):
        output.SetAtIndex(0, float(self.controller_state(context).closing_item))
