"""Schema of a prosthesis scenario file (read with :func:`load_prosthesis_scenario`).

(No ``from __future__ import annotations`` here: pydrake.common.yaml reads the
field types at run time.)

Example (every key optional; a misspelt key is an error)::

    scene: prosthesis_scene.yaml        # a path, or a scene shipped in intentsim.models
    seed: 0
    source: !ReachingHuman {subject: 3, reach_index: 5, intended_item: 2}
    # source: !ReachingHuman {intended_item: 2, switch_to: 0}   # a change of mind
    # source: !ReachingHuman {movement: side}                   # toward no item
    # source: !Replay {dataset: reaches.npz, reach: 17}
    # source: !LcmHand {channel: HAND_PALM}   # live, on the bench: intentsim run prosthesis
    tracker: {frame_rate: 30.0, latency: 0.066, noise_std: [0.004, 0.006, 0.004]}
    prefilter: !MovingAverage {window: 10}   # or !SavitzkyGolay {order: 1}, !NoPrefilter {}
    estimator: !ParticleFilter {num_particles: 100}   # or !HmmBank {model: ...}, !NoEstimator {}
    controller: !NoController {}   # or !GraspController {confidence: 0.5, hand: {...}}
    meshcat: false

``controller`` (issue 15) closes the loop: a
:class:`~intentsim.systems.prosthesis.grasp_controller.GraspController` reads the
estimator's ports and drives a
:class:`~intentsim.systems.prosthesis.prosthetic_hand.ProstheticHand`. The default is
``!NoController {}`` (no controller, no hand): every scenario written before the
hand existed builds the same diagram and gives the same numbers. ``estimator:
!Oracle {}`` is the ground truth in the estimator contract (the true item and time
to arrive, from the source), the reference a controller is scored against.
"""


import dataclasses
import math
from pathlib import Path
from typing import Union

from intentsim.diagrams.shared.scenario_io import ScenarioError, load_scenario
from intentsim.models import model_path
from intentsim.systems.prosthesis.baseline_estimators_core import GOAL_INFERENCE_BETA
from intentsim.systems.prosthesis.grasp_controller_core import GraspControllerParams
from intentsim.systems.prosthesis.particle_filter_3d_core import ParticleFilter3DParams
from intentsim.systems.prosthesis.particle_filter_core import ParticleFilterParams
from intentsim.systems.prosthesis.prosthetic_hand_core import HandParams
from intentsim.systems.prosthesis.reach_kinematics import ReachingParams
from intentsim.systems.prosthesis.scene import Scene, load_scene
from intentsim.systems.prosthesis.tracker_model import TrackerParams


@dataclasses.dataclass
class ReachingHuman:
    """Source: the synthetic subject
    (:class:`~intentsim.systems.prosthesis.reaching_human.ReachingHuman`)."""

    subject: int = 0
    reach_index: int = 0
    intended_item: int = 0
    retract: bool = False
    #: A change of mind: the item the reach turns to, at 20-60 % of it (issue 25).
    switch_to: int | None = None
    #: ``reach``, or a movement toward no item: ``toward_body``, ``side``, ``lift``, ``rest``.
    movement: str = "reach"
    population: ReachingParams = dataclasses.field(default_factory=ReachingParams)


@dataclasses.dataclass
class Replay:
    """Source: reach ``reach`` of a reach dataset file, replayed (tracker bypassed);
    ``unchecked``: past the file's plausibility checks (clock, units, scene fit)."""

    dataset: str = ""
    reach: int = 0
    unchecked: bool = False


@dataclasses.dataclass
class LcmHand:
    """Source: a live tracker bridge's palm stream over LCM (``intentsim run prosthesis``;
    :class:`~intentsim.systems.prosthesis.lcm_hand_source.LcmHandSource`): ``lcmt_scope``
    messages [x, y, z, valid] on ``channel``, stamped with their capture time. The
    estimate is published on ``estimate_channel`` ([predicted_item, time_to_arrive,
    item_probabilities...]) and, with a controller, its command on ``command_channel``
    ([grip_command, aperture_command]); ``max_wait`` (s): how long past its due time a
    frame waits for its message before it is a dropout."""

    channel: str = "HAND_PALM"
    estimate_channel: str = "INTENT_ESTIMATE"
    command_channel: str = "HAND_COMMAND"
    max_wait: float = 0.05

    def validate(self) -> None:
        for key in ("channel", "estimate_channel", "command_channel"):
            if not getattr(self, key):
                raise ValueError(f"source.{key}: an LCM channel name is needed")
        if not (math.isfinite(self.max_wait) and self.max_wait >= 0):
            raise ValueError(f"source.max_wait: must be >= 0 seconds, got {self.max_wait}")


@dataclasses.dataclass
class MovingAverage:
    """The paper's prefilter."""

    window: int = 10


@dataclasses.dataclass
class SavitzkyGolay:
    """Lower-lag causal prefilter: endpoint least-squares polynomial fit."""

    window: int = 10
    order: int = 1


@dataclasses.dataclass
class NoPrefilter:
    """Feed the tracker output to the estimator unfiltered."""


@dataclasses.dataclass
class ParticleFilter(ParticleFilterParams):
    """Estimator: the paper's particle filter (every field of ParticleFilterParams)."""


@dataclasses.dataclass
class ParticleFilter3D(ParticleFilter3DParams):
    """Estimator: the plane-free particle filter (every field of ParticleFilter3DParams;
    :class:`~intentsim.systems.prosthesis.intent_particle_filter_3d.IntentParticleFilter3D`).
    It runs on any scene, with or without Γ, and does its own smoothing (its
    T-point path fits): pair it with ``prefilter: !NoPrefilter {}``."""


@dataclasses.dataclass
class HmmBank:
    """Estimator: a bank of per-item Gaussian HMMs (the paper's baseline).

    ``model`` is a path to a model file, or empty for the model shipped for the
    default scene. ``undecided_steps`` frames pass before the first decision
    (25, the paper's T + Q: the frames its protocol excludes for both methods;
    the particle filter itself decides on its T+Q-th frame, row 24, which that
    protocol does not score). The bank is
    trained on the raw tracker output (the paper's moving average is one of its
    feature sets, O(2)), so pair it with ``prefilter: !NoPrefilter {}``.
    """

    model: str = ""
    undecided_steps: int = 25
    #: Judge "no item" (a candidate bank, O(5), only: no candidate more target-like than
    #: not; see :class:`~intentsim.systems.prosthesis.item_hmm_classifier.ItemHmmClassifier`).
    no_item: bool = False


@dataclasses.dataclass
class NearestItem:
    """Estimator (baseline): the item nearest the current measurement
    (:class:`~intentsim.systems.prosthesis.nearest_item_estimator.NearestItem`).
    It is meant to read the raw tracker output: pair it with
    ``prefilter: !NoPrefilter {}``."""


@dataclasses.dataclass
class Heading:
    """Estimator (baseline): the item best aligned (cosine) with the hand's
    displacement over the last ``frames`` valid frames
    (:class:`~intentsim.systems.prosthesis.heading_estimator.Heading`). It is meant
    to read the scenario's prefilter, the paper's ``!MovingAverage {window: 10}``."""

    frames: int = 5


@dataclasses.dataclass
class GoalInference:
    """Estimator (baseline): Bayesian goal inference by inverse planning (Dragan and
    Srinivasa, IJRR 2013;
    :class:`~intentsim.systems.prosthesis.goal_inference_estimator.GoalInference`).
    ``beta`` (1/m) shapes the probabilities only; the default was chosen on training
    subjects (see the system). It is meant to read the raw tracker output: pair it
    with ``prefilter: !NoPrefilter {}``."""

    beta: float = GOAL_INFERENCE_BETA
    #: "No item" as a goal of constant cost-to-go, δ metres of approach (see the system);
    #: unset: no such hypothesis (the K items only).
    no_item_margin: float | None = None


@dataclasses.dataclass
class GoalFilter:
    """Estimator: the learned, layout-free goal filter (a recursive Bayesian posterior
    over the items from candidate-relative cues, one weight vector for every item;
    :class:`~intentsim.systems.prosthesis.goal_filter.GoalFilter`). ``model`` is a
    path to a model file (``intentsim train prosthesis-goal``), or empty for the model
    shipped in ``intentsim.models`` (``prosthesis_goal_filter.npz``: fitted on
    subjects 0–7 of the surround world, ``intentsim dataset prosthesis --scene
    surround``, split with ``intentsim dataset split --test-subjects 8-9`` and
    fitted with ``intentsim train prosthesis-goal``; see
    :mod:`~intentsim.diagrams.prosthesis.goal_filter_fit`). It runs on any scene,
    with any number of items. It is meant to read the raw tracker output: pair it
    with ``prefilter: !NoPrefilter {}``."""

    model: str = ""


@dataclasses.dataclass
class Oracle:
    """Estimator (reference): the ground truth -- the source's intended item with
    probability 1 and its true time to arrive
    (:class:`~intentsim.systems.prosthesis.oracle_estimator.OracleEstimator`). It reads
    no measurement, so the prefilter does not matter to it."""


@dataclasses.dataclass
class NoEstimator:
    """The world alone: source, tracker and prefilter."""


@dataclasses.dataclass
class GraspController(GraspControllerParams):
    """Controller: pre-shape and close a prosthetic hand from the estimate (every field
    of GraspControllerParams; :class:`~intentsim.systems.prosthesis.grasp_controller.
    GraspController`), with the hand it drives (``hand``: HandParams, defaults from the
    i-Limb Quantum's published closing time). Needs an estimator. ``timing`` chooses
    what times the closure: ``estimate`` (the estimator's time to arrive),
    ``kinematic`` (Lee's tau of the palm, ``tau_window``, ``tau_gain``,
    ``contact_distance``), ``fused`` (the later of the two) or ``minimum_jerk`` (a
    minimum-jerk reach fitted to the palm over ``fit_window`` frames); any other
    value is an error naming ``controller.timing``. With ``estimator: !Oracle`` the builder uses
    ``timing: estimate`` and no margin whatever is written here (the oracle is the
    reference: the true time to arrive)."""

    hand: HandParams = dataclasses.field(default_factory=HandParams)


@dataclasses.dataclass
class NoController:
    """No controller and no hand (the default: the diagram before issue 15)."""


#: The paper's scene: a scenario's scene when it names none and replays no file.
DEFAULT_SCENE = "prosthesis_scene.yaml"

Source = Union[ReachingHuman, Replay, LcmHand]
Prefilter = Union[MovingAverage, SavitzkyGolay, NoPrefilter]
Estimator = Union[ParticleFilter, ParticleFilter3D, HmmBank, NearestItem, Heading,
                  GoalInference, GoalFilter, Oracle, NoEstimator]
Controller = Union[GraspController, NoController]


@dataclasses.dataclass
class ProsthesisScenario:
    #: A path or a shipped scene's name; None: a ``!Replay`` file's own scene, else
    #: :data:`DEFAULT_SCENE`. A named scene a replayed file was not recorded in is refused.
    scene: str | None = None
    seed: int = 0
    source: Source = dataclasses.field(default_factory=ReachingHuman)
    tracker: TrackerParams = dataclasses.field(default_factory=TrackerParams)
    prefilter: Prefilter = dataclasses.field(default_factory=MovingAverage)
    estimator: Estimator = dataclasses.field(default_factory=ParticleFilter)
    controller: Controller = dataclasses.field(default_factory=NoController)
    #: Simulated time (s); 0 runs until the reach ends (arrival, or back at rest).
    duration: float = 0.0
    #: Add the Meshcat visualiser (a diagram without it runs headless).
    meshcat: bool = False

    def validate(self) -> None:
        """Raise ValueError, naming the key, for values the schema's types let through."""
        if not (math.isfinite(self.duration) and self.duration >= 0):
            raise ValueError(f"duration: must be >= 0 seconds (0: until the reach ends), "
                             f"got {self.duration}")
        self.tracker.validate()
        source = self.source
        if isinstance(source, Replay) and source.reach < 0:
            raise ValueError(f"source.reach: must be >= 0, got {source.reach}")
        if isinstance(source, LcmHand):
            source.validate()
            if isinstance(self.estimator, Oracle):
                raise ValueError("estimator: !Oracle reads the truth, which a live source "
                                 "(source: !LcmHand) does not know")
        window = getattr(self.prefilter, "window", 1)
        if window < 1:
            raise ValueError(f"prefilter.window: must be >= 1, got {window}")
        if isinstance(self.prefilter, SavitzkyGolay) and not (
                0 <= self.prefilter.order < self.prefilter.window):
            raise ValueError(f"prefilter.order: a fit over {self.prefilter.window} samples "
                             f"has order 0..{self.prefilter.window - 1}, got "
                             f"{self.prefilter.order}")
        if isinstance(self.controller, GraspController):
            if isinstance(self.estimator, NoEstimator):
                raise ValueError("controller: !GraspController reads an estimate; the "
                                 "scenario has estimator: !NoEstimator")
            for prefix, params in (("controller", self.controller),
                                   ("controller.hand", self.controller.hand)):
                try:
                    params.validate()
                except ValueError as e:
                    raise ValueError(f"{prefix}.{e}") from None
            clearance, opens = self.controller.preclose_clearance, self.controller.hand.max_aperture
            if math.isfinite(clearance) and clearance >= opens:  # a unit slip looks like a hand
                raise ValueError(  # that never pre-closes
                    f"controller.preclose_clearance: {clearance:g} m is as much as the hand "
                    f"opens (hand.max_aperture {opens:g} m), so it would never pre-close: "
                    "metres, not centimetres? (.inf: no pre-close)")


def load_prosthesis_scenario(path: str | Path | None = None,
                             text: str | None = None) -> ProsthesisScenario:
    """Read a scenario file (or YAML text); no file gives the defaults."""
    if path is None and text is None:
        return ProsthesisScenario()
    scenario = load_scenario(ProsthesisScenario, path=path, text=text)
    try:
        scenario.validate()
    except ValueError as e:
        raise ScenarioError(f"{path if path is not None else '<scenario text>'}: {e}") from None
    return scenario


def resolve_scene(name: str | None, relative_to: Path | None = None) -> Scene:
    """A scene from a path, or by the name of a scene shipped in ``intentsim.models``:
    its file name (``surround_scene.yaml``) or its short name (``surround`` for
    ``surround_scene.yaml``, ``prosthesis`` for the paper's ``prosthesis_scene.yaml``).
    A file on disk wins over a shipped scene of the same name; None is
    :data:`DEFAULT_SCENE`."""
    name = DEFAULT_SCENE if name is None else name
    candidates = [Path(name)]
    if relative_to is not None:
        candidates.insert(0, relative_to / name)
    for candidate in candidates:
        if candidate.is_file():
            return load_scene(candidate)
    shipped = [name] if Path(name).suffix else [f"{name}_scene.yaml", f"{name}.yaml"]
    for file_name in shipped:
        try:
            path = model_path(file_name)
        except FileNotFoundError:
            continue
        return load_scene(path)
    known = sorted(p.name.removesuffix("_scene.yaml")
                   for p in model_path("prosthesis_scene.yaml").parent.glob("*_scene.yaml"))
    raise FileNotFoundError(f"scene {name!r}: no such file, and no shipped scene of that "
                            f"name (shipped: {', '.join(known)})")
