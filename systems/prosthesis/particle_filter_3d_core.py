"""A plane-free intent particle filter (Sharif et al.'s Algorithm 1 without Γ), as a pure core.

No Drake here: :class:`Filter3DCore` turns a :class:`Filter3DState` and one
measurement into the next state;
:class:`~intentsim.systems.prosthesis.intent_particle_filter_3d.IntentParticleFilter3D`
is the LeafSystem around it. The paper's filter
(:mod:`~intentsim.systems.prosthesis.particle_filter_core`) infers where a reach
crosses a plane Γ in front of the objects; objects beside, behind or around the
resting hand have no such plane. This filter keeps the paper's algorithm and
generalises its state and cues:

- **State**: each particle is ``x = [g_x, g_y, g_z, t_a]``, a goal point in the
  scene frame (metres) and the time left until the hand arrives there (seconds).
- **Input**: the *raw* tracker output (``pf3d`` reads it in the evaluation, and
  ``!ParticleFilter3D`` is meant to be paired with ``prefilter: !NoPrefilter``):
  its T-point least-squares fits are its smoothing. The paper's moving average
  of 10 adds 4.5 frames (150 ms) of lag, a sixth of a 0.9 s reach: on the
  surround training subjects it cost 0.07 (0.857 vs 0.929 from frame 8).
- **Cues** (:mod:`~intentsim.systems.prosthesis.intent_cues_3d`, with the
  equations): W_r, the closest approach of the extrapolated path of each of the
  last Q+1 instants to the particle's goal, with a kernel that widens with the
  range and tolerates vertical misses more where the path passes above the goal
  (hands lift); W_b, proximity of the goal to the object whose region R_k holds
  the hand (replacing W_r there, eq. 17); W_e, the time the path needs to reach
  that closest approach, at the current speed and along-path (de)celeration; and
  a fourth, W_g, the goal-directed progress of the whole reach so far (Dragan and
  Srinivasa's goal likelihood; eq. 8 takes any number of cues). Weights are
  ``Π (ε_i + w_i)`` (eq. 9). In W_r and W_e each instant i counts by its *evidence*
  ``r_i = |u_i|² / (|u_i|² + 3 σ_u,i² + σ_v²)``, the share of its fitted speed
  that is not noise: it keeps the weight ``ω_i r_i`` of eq. 14's mixture for its
  kernel and gives the rest to a flat component (``speed_noise``).
- **Algorithm 1** as the paper filter runs it (see that module for the argued
  choices, all kept): the uniform prior (eq. 4) drawn once, on the objects'
  bounding box grown by ``prior_margin`` (in 3D) and ``t_a`` in
  ``[0, max_time_to_arrive]``; N iterations per time step of *resample, predict,
  weight* (systematic resampling from
  :mod:`~intentsim.systems.prosthesis.resampling`); prediction
  ``x ~ N(x + m_t, Σ)`` (eqs. 5-7), the motion term ``m_t`` (change of the
  particle mean over the last step) added in the first iteration only, particles
  clipped to the prior box; the state keeps the last weighting's normalised
  weights. One change: an invalid measurement (dropout) re-weighs the particles
  with the last fits (``hold_evidence``; the paper filter's prediction-only step
  is ``hold_evidence: 0``).
- **Item classification** (eqs. 10-11 in 3D): ``D_k ≈ KL(I_k || p̂)`` of the 3D
  kernel ``I_k = N(o_k, σ_k² I)`` around each object from the kernel-smoothed
  particle posterior (:func:`~intentsim.systems.prosthesis.intent_cues_3d.item_divergences`);
  ``predicted_item = argmin D``, −1 while undecided, on ties (best two within
  :data:`TIE_TOLERANCE` nats) and on a degenerate particle set (no finite
  divergence); ``item_probabilities = softmax(-D / temperature)``. With
  ``no_item_divergence`` D_∅ ≥ 0 (issue 25) "no item" is one more hypothesis of
  that divergence: K + 1 probabilities (softmax of −[D_1..D_K, D_∅] / temperature,
  "no item" last) and ``predicted_item`` −2 while every D_k exceeds D_∅ (the goal
  points are near no object).
- **Warm-up**: −1 and uniform probabilities until ``T`` time steps have run and a
  measurement has arrived: T = 5 frames (0.17 s at 30 Hz), the first step with a
  path fit. ``time_to_arrive`` is the weighted mean t_a (from the first step on).
  The paper's rule is ``T + Q`` (9 frames here), the first step whose mixtures
  can be complete; a prosthesis that must act scores an undecided frame as a wrong
  one, and on the surround world's short reaches (29 frames) those 9 frames are
  30 % of the reach. Between T and T + Q the mixtures hold the instants fitted so
  far, eq. 14's weights renormalised over them (an incomplete mixture is still a
  mixture over the evidence there is). What the paper's wait guarded against is
  answering on too little motion, and that is what the evidence weight r_i
  handles wherever it occurs: right after onset the fitted "motion" is a few mm
  of the tracker's drifting error and 3 frames of its latency, and counted in
  full it set t_a from noise (a noise-speed ray reaches every goal ahead at the
  end of its horizon, a goal behind it has target 0): the cloud's t_a fell from
  ~1.2 s to ~0.1 s within 3 frames of a hand still ~0.9 s from its object, and
  t_a moves back by ~0.16 s a step at most. W_e's travel distance is no longer
  capped by W_r's horizon for the same reason. Why not before T: there is no
  fit, only W_g of a displacement below the tracker's noise. Fits on fewer
  points (a line through the 3-4 frames there are) were tried on the surround
  training subjects: no accuracy gained from frame 5 on, t_a nRMSE 0.29 -> 0.40
  (their speeds are noise); a lower T costs late accuracy (see ``fit_points``).
  So T = 5 stays, and with it the first answer at frame 5.

Measured results are in the README, beside the command that prints them
(``intentsim evaluate prosthesis --estimator pf3d``). The errors left are the
first frames after onset (with 0.1 s of tracker latency the measured hand has
moved 1-2 cm by frame 9, for the baselines alike: early answers are little
better than the item prior) and lifted reaches toward the front objects read as
the shelf jar (fewer since the vertical tolerance is one-sided). The t_a of the
first half of a reach comes out early: a hand still accelerating is extrapolated
at its current acceleration.

Randomness: each step draws from ``Generator(PCG64([seed, step]))``, a function
of the seed and step counter held in the state, as in the paper filter.

(No ``from __future__ import annotations`` in this module: ``pydrake.common.yaml``
reads :class:`ParticleFilter3DParams`' field types at run time.)
"""

import dataclasses
import math

import numpy as np

from intentsim.systems.prosthesis import intent_cues_3d as cues
from intentsim.systems.prosthesis import resampling
from intentsim.systems.prosthesis.particle_prior import initial_generator, prior_box, step_generator
from intentsim.systems.prosthesis.scene import NO_ITEM

#: Best two divergences closer than this (nats) are a tie: no decision.
TIE_TOLERANCE = 1e-9
#: Columns of a history row: t, x, y, z (scene frame).
_HISTORY_COLUMNS = 4


@dataclasses.dataclass
class ParticleFilter3DParams:
    """Hyper-parameters of the plane-free intent particle filter (units in brackets).

    Only float / int / list[float] fields, so a scenario YAML maps onto it.
    Defaults marked *paper* are the paper's section 3 values. The others were
    chosen on **training subjects only** -- subjects 0-7 of the surround-world
    protocol (``intentsim dataset prosthesis --scene surround``, seed 0) and of
    the paper-world protocol (seed 0) -- by one-factor and small-grid comparisons
    of the 100 / 75 / 50 % accuracy and the t_a nRMSE, with the paper world
    scored on its own protocol (first 25 frames excluded) and the surround world
    from frame 8 and 10; subjects 8-9 were looked at only for the final report.
    Where a comparison did not separate two values (differences within ~0.005,
    the size of seed effects), the argued value was kept. The warm-up of T frames,
    ``speed_noise`` and the one-sided ``vertical_tolerance`` were chosen later the
    same way, on the same subjects 0-7, with the surround world scored from frame 5
    (``--warmup 5``) as the mean over filter seeds 0, 1, 2 and the paper world from
    frame 25 as the check that nothing was lost there.
    """

    #: M, number of particles. *paper* (M = 300, N = 3 and 200 x 5, at about the same
    #: cost, scored 0.01 lower on both worlds' training subjects.)
    num_particles: int = 100
    #: N, predict/weight/resample iterations per time step. *paper*
    iterations: int = 10
    #: λ0, decay of the mixture weights over past instants (eq. 14). The paper's 0.99
    #: weighs a 4-frame-old ray like the newest one; a short, fast reach turns its
    #: direction within those frames. 0.8 (and 0.6-0.7) beat 0.99 on the surround
    #: training subjects by 0.01-0.05 at equal paper-world accuracy.
    decay: float = 0.8
    #: T, measurements in each least-squares path fit [frames]. The paper's 20 frames
    #: are 0.67 s at 30 Hz, half to three quarters of a 0.8-2 s reach seen in 20-40
    #: frames, and a line fitted over them points where the hand went, not where it
    #: goes (lag); 5 frames (0.17 s) is the shortest window whose direction is not
    #: dominated by tracker noise. Training subjects: T = 5 / 6 / 8 / 10 gave
    #: surround 0.92 / 0.90 / 0.90 / 0.88 (from frame 8), paper 0.89-0.90 for all.
    fit_points: int = 5
    #: Measurements in the 2nd-order fit, the one W_e's acceleration comes from
    #: [frames]; 0 = T. An acceleration from 5 frames of a white-noise tracker (the
    #: paper world's 4-6 mm) is pure noise (~2 m/s² against a reach's 0.3); 8 frames
    #: cut the paper world's t_a nRMSE from 0.30 to 0.24 for 0.005 of surround accuracy.
    curve_points: int = 8
    #: Shrink W_e's along-path acceleration a by its standard error σ_a from the fit's
    #: residuals, a·a²/(a² + σ_a²) (1), or use it as fitted (0).
    shrink_acceleration: int = 1
    #: Q, past instants in the mixtures (instants t-Q ... t) [frames]. The mixtures
    #: fill up over the first Q fitted frames (T ... T + Q - 1), their weights
    #: renormalised over the instants fitted so far; the filter decides from frame T.
    mixture_instants: int = 4
    #: Order of the extrapolated path of W_r: 1 (line: a ray from the fitted
    #: position) or 2 (parabola, cut where it stops advancing). The parabola's
    #: curvature from a few frames is noise: order 2 scored 0.84 against 0.92 on the
    #: surround training subjects (and lower on the paper world).
    path_order: int = 1
    #: W_e's arrival time along the ray: 1 at the current speed (eq. 19), 2 with the
    #: current along-path acceleration too (a braking hand arrives later). 2 cut the
    #: surround t_a nRMSE from 0.57 to 0.24 (100 %) and 0.27 to 0.14 (50 %).
    arrival_order: int = 2
    #: sqrt of diag Σ (eq. 5), per iteration [m, m, m, s]: 4 cm lets the cloud move
    #: sqrt(10) x 4 = 13 cm per step, the spacing of neighbouring objects; 2 cm left
    #: it stranded after a wrong start (surround 0.83 vs 0.88 from frame 6), 6 cm
    #: blurred it. t_a: 0.05 s (0.1 and 0.02 s were no better).
    transition_std: list[float] = dataclasses.field(
        default_factory=lambda: [0.04, 0.04, 0.04, 0.05])
    #: Scale of the motion term m_t of eq. 7 [-]; 1 is the paper, 0 switches it off.
    motion_gain: float = 1.0
    #: σ_r, width of the W_r kernel at the hand [m]: tracker noise and object size
    #: (2 and 5 cm scored lower).
    trajectory_std: float = 0.03
    #: κ, growth of the W_r kernel with the extrapolated range [rad]: the direction
    #: of a 5-frame fit scatters by ~10-15° (0.15 and 0.35 rad scored lower).
    trajectory_angle_std: float = 0.25
    #: ε_r (eq. 9) for W_r [-].
    trajectory_epsilon: float = 0.05
    #: Vertical (scene y) width of the W_r kernel over its horizontal width, on the side
    #: where the path passes *above* the goal [-]: hands lift off the table mid-reach,
    #: so early rays point up, over the object; a path that passes below its goal has
    #: no such excuse and its vertical miss counts in full (ρ > 1; one-sided, see
    #: :class:`~intentsim.systems.prosthesis.intent_cues_3d.PathSet`). The symmetric
    #: ρ = 2 scored +0.001..0.005 over 1 on both worlds; one-sided added +0.003 / +0.004
    #: / +0.001 on the surround training subjects from frame 5 (fewer lifted reaches to
    #: the front objects read as the shelf jar), nothing on the paper world's; ρ = 3
    #: one-sided scored the same as 2.
    vertical_tolerance: float = 2.0
    #: β_g of W_g, the goal-directed progress of the whole reach so far (a fourth cue,
    #: Dragan and Srinivasa's goal likelihood; the paper's eq. 8 takes any number)
    #: [1/m]; 0 = off. 100 (and 30) added +0.004..0.006 on the surround training
    #: subjects' 100 / 75 % bases, nothing on the paper world's.
    progress_gain: float = 100.0
    #: ε_g (eq. 9) for W_g [-]: 0.2 kept the 50 % basis (0.05 lost 0.002 there).
    progress_epsilon: float = 0.2
    #: θ: an instant whose fitted speed is below this carries no direction [m/s]
    #: (the "parallel" regime of eq. 12 without a plane).
    speed_threshold: float = 0.03
    #: σ_v, the floor of the speed noise in each instant's evidence
    #: ``r_i = |u_i|² / (|u_i|² + 3 σ_u,i² + σ_v²)`` [m/s] (σ_u,i the line fit's standard
    #: error): W_r and W_e give instant i the mixture weight ``ω_i r_i`` and the rest a
    #: flat component, so a hand that has barely moved (the first frames after onset:
    #: 3 frames of tracker latency, a few mm of motion in the surround world's
    #: drifting 1 cm error) neither points the goals nor sets t_a. Surround training
    #: subjects, scored from frame 5 (3 filter seeds): σ_v = 0 / 0.02 / 0.03 / 0.04 /
    #: 0.06 gave t_a nRMSE 0.287 / 0.281 / 0.274 / 0.270 / 0.252 (100 %) at accuracy
    #: 0.856 / 0.854 / 0.855 / 0.853 / 0.853 (100 %) and 0.944 / 0.944 / 0.943 / 0.942
    #: / 0.941 (75 %); unweighted: 0.295, 0.855, 0.944. 0.03, the largest σ_v within
    #: 0.001 of the unweighted filter's accuracy on every basis, is also θ. Paper
    #: world (from frame 25, 4 seeds): within 0.003 of the unweighted on every basis.
    speed_noise: float = 0.03
    #: How far ahead W_r extrapolates a path at most [s] (W_e's travel distance along a
    #: ray is not capped by it).
    horizon: float = 3.0
    #: C_b (eq. 18) [1/m²]: W_b halves at 1/sqrt(C_b) = 3 cm from the object.
    proximity_gain: float = 1111.0
    #: ε_b (eq. 9) for W_b [-].
    proximity_epsilon: float = 0.05
    #: sqrt Σ_e (eq. 20) [s].
    time_to_arrive_std: float = 0.3
    #: ε_e (eq. 9) for W_e [-].
    time_to_arrive_epsilon: float = 0.05
    #: Distance from a goal within which the hand has arrived (t_a target 0) [m]:
    #: the regions' radius (a wrist stops at the object's near face, 3-4 cm off).
    arrival_radius: float = 0.05
    #: σ_k of the object kernels I_k (eq. 10), isotropic [m] (the paper filter's).
    item_std: float = 0.05
    #: Temperature of softmax(-D) for item_probabilities [nats].
    probability_temperature: float = 1.0
    #: Margin around the objects' bounding box of the default prior box [m].
    prior_margin: float = 0.1
    #: On a dropped frame, weigh with the last fits again (1: the evidence still
    #: holds, its elapsed times grow) instead of the paper filter's prediction-only
    #: step (0), which lets the cloud diffuse 13 cm per dropped frame: the skeleton
    #: tracker drops bursts of up to 13 frames. +0.003 on the 50 % basis.
    hold_evidence: int = 1
    #: Upper end of t_a in the prior box and cap of the t_a targets [s].
    max_time_to_arrive: float = 2.5
    #: x_min [g_x, g_y, g_z, t_a] overriding the default box; [] = from the scene.
    state_min: list[float] = dataclasses.field(default_factory=list)
    #: x_max [g_x, g_y, g_z, t_a] overriding the default box; [] = from the scene.
    state_max: list[float] = dataclasses.field(default_factory=list)
    #: "No item" (issue 25) as one more hypothesis of divergence D_∅ [nats]: the
    #: particles' goal points are near no item while every D_k exceeds it; < 0: none.
    no_item_divergence: float = -1.0

    def validate(self) -> "ParticleFilter3DParams":
        """Raise ``ValueError`` naming the first bad field; returns ``self``."""

        def need(ok, field, what):
            if not ok:
                raise ValueError(f"ParticleFilter3DParams.{field} {what}, "
                                 f"got {getattr(self, field)!r}")

        def number(v):
            return (isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v))

        for field, low in (("num_particles", 1), ("iterations", 1), ("fit_points", 3),
                           ("mixture_instants", 0), ("curve_points", 0)):
            v = getattr(self, field)
            need(isinstance(v, int) and not isinstance(v, bool) and v >= low, field,
                 f"must be an integer >= {low}")
        for field, allowed in (("path_order", (1, 2)), ("arrival_order", (1, 2)),
                               ("shrink_acceleration", (0, 1)), ("hold_evidence", (0, 1))):
            v = getattr(self, field)
            need(isinstance(v, int) and not isinstance(v, bool) and v in allowed, field,
                 f"must be one of {allowed}")
        need(number(self.decay) and 0 < self.decay <= 1, "decay", "(λ0) must be in (0, 1]")
        need(number(self.speed_noise) and self.speed_noise >= 0, "speed_noise",
             "(σ_v) must be >= 0")
        v = self.transition_std
        need(isinstance(v, (list, tuple)) and len(v) == 4
             and all(number(e) and e >= 0 for e in v), "transition_std",
             "must be 4 finite numbers >= 0 [m, m, m, s]")
        for field in ("trajectory_std", "time_to_arrive_std", "item_std", "proximity_gain",
                      "probability_temperature", "max_time_to_arrive", "horizon",
                      "vertical_tolerance"):
            need(number(getattr(self, field)) and getattr(self, field) > 0, field, "must be > 0")
        for field in ("motion_gain", "trajectory_angle_std", "trajectory_epsilon",
                      "progress_gain", "progress_epsilon",
                      "speed_threshold", "proximity_epsilon", "time_to_arrive_epsilon",
                      "arrival_radius", "prior_margin"):
            need(number(getattr(self, field)) and getattr(self, field) >= 0, field,
                 "must be >= 0")
        need(number(self.no_item_divergence), "no_item_divergence",
             "must be a finite number (< 0: no \"no item\" hypothesis)")
        for field in ("state_min", "state_max"):
            v = getattr(self, field)
            need(isinstance(v, (list, tuple)) and len(v) in (0, 4)
                 and all(number(e) for e in v), field,
                 "must be [] or 4 finite numbers [g_x, g_y, g_z, t_a]")
        return self

    @property
    def warmup(self) -> int:
        """Time steps before the first decision: T, the first with a path fit."""
        return self.fit_points


@dataclasses.dataclass
class Filter3DState:
    """Everything the filter carries from one step to the next (numpy arrays)."""

    particles: np.ndarray  # (M, 4) [g_x, g_y, g_z, t_a], scene frame
    weights: np.ndarray  # (M,) normalised weights of the last weighting step
    history: np.ndarray  # (T, 4) rows [t, x, y, z] of the last valid measurements, oldest first
    paths: np.ndarray  # (Q+1, PATH_COLUMNS) path fits of the last instants, newest first
    start: np.ndarray  # (3,) the reach's first valid measurement S (for W_g)
    previous_mean: np.ndarray  # (4,) x̄ at the end of the last step
    motion: np.ndarray  # (4,) m = x̄_{t-1} - x̄_{t-2} for the next prediction
    item_probabilities: np.ndarray  # (K,)
    item_divergences: np.ndarray  # (K,)
    predicted_item: int  # -1 = none
    time_to_arrive: float  # seconds
    seed: int
    step: int  # time steps since initialisation
    received: int  # valid measurements since initialisation
    skipped: int  # invalid measurements

    def copy(self) -> "Filter3DState":
        return dataclasses.replace(self, **{
            f.name: getattr(self, f.name).copy() for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)})


def decide(divergences, tolerance: float = TIE_TOLERANCE) -> int:
    """argmin of ``divergences``, or −1 on a tie (best two within ``tolerance``) or
    when the best is not finite (a degenerate particle set)."""
    d = np.asarray(divergences, dtype=float)
    if d.size == 0 or np.any(np.isnan(d)):
        return -1
    order = np.argsort(d, kind="stable")
    best = d[order[0]]
    if not math.isfinite(best):
        return -1
    if d.size > 1 and d[order[1]] - best <= tolerance:
        return -1
    return int(order[0])


class Filter3DCore:
    """One time step of the plane-free intent particle filter (see the module docstring).

    ``scene`` needs only ``item_positions`` (K, 3), ``num_items`` and
    ``region_radius``; a plane, if it has one, is ignored. ``params`` are
    validated. The core holds no per-reach state: that is all in
    :class:`Filter3DState`.
    """

    def __init__(self, scene, params: ParticleFilter3DParams | None = None):
        self.scene = scene
        self.params = (params if params is not None else ParticleFilter3DParams()).validate()
        p = self.params
        self.items = np.array(scene.item_positions, dtype=float).reshape(-1, 3)
        if self.items.shape[0] < 2 or not np.all(np.isfinite(self.items)):
            raise ValueError("the scene needs at least 2 items with finite positions")
        self.num_items = self.items.shape[0]
        self.num_particles = p.num_particles
        self.region_radius = float(scene.region_radius)
        self.warmup = p.warmup
        self.history_length = max(p.fit_points, p.curve_points)
        self._std = np.asarray(p.transition_std, dtype=float)
        self.judges_no_item = p.no_item_divergence >= 0
        hypotheses = self.num_items + int(self.judges_no_item)
        self._uniform = np.full(hypotheses, 1.0 / hypotheses)
        self.box_min, self.box_max = self.state_box()
        self._ramp = np.arange(self.num_particles, dtype=float)
        self._ones = np.ones(self.num_particles)
        self._metric = np.array([1.0, 1.0 / p.vertical_tolerance, 1.0])

    def state_box(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x_min, x_max)`` of the uniform prior (eq. 4), each ``[g_x, g_y, g_z, t_a]``:
        the objects' bounding box grown by ``prior_margin``, ``t_a`` in
        ``[0, max_time_to_arrive]``; ``state_min``/``state_max`` override."""
        p = self.params
        return prior_box(self.items, p.prior_margin, p.max_time_to_arrive, p.state_min,
                         p.state_max)

    def initial_state(self, seed: int = 0) -> Filter3DState:
        """A fresh filter for a new reach: uniform particles drawn from ``seed``."""
        seed, rng = initial_generator(seed)
        m = self.num_particles
        particles = self.box_min + (self.box_max - self.box_min) * rng.random((m, 4))
        weights = np.full(m, 1.0 / m)
        mean = particles.mean(axis=0)
        return Filter3DState(
            particles=particles, weights=weights,
            history=np.zeros((self.history_length, _HISTORY_COLUMNS)),
            paths=np.zeros((self.params.mixture_instants + 1, cues.PATH_COLUMNS)),
            start=np.zeros(3),
            previous_mean=mean, motion=np.zeros(4),
            item_probabilities=self._uniform.copy(),
            item_divergences=cues.item_divergences(particles, weights, self.items,
                                                   self.params.item_std),
            predicted_item=-1, time_to_arrive=float(mean[3]),
            seed=seed, step=0, received=0, skipped=0)

    # -- one step -------------------------------------------------------------------

    def prepare(self, paths: np.ndarray, now: float, start: np.ndarray | None = None):
        """The step's cue constants from the path rows (newest first) and the reach's
        first measurement ``start`` (default: the hand): ``(path_set or None, region
        k or -1, hand position H, start S, [H S] as (3, 2), their squared norms)``.
        The hand is the newest line fit's position (the raw measurement before T
        measurements exist)."""
        p = self.params
        newest = paths[0]
        hand = newest[cues._P1] if newest[cues._FITTED] > 0.5 else newest[cues._H]
        region = self._region_of(hand)
        path_set = cues.moving_paths(paths, now, order=p.path_order,
                                     speed_threshold=p.speed_threshold, decay=p.decay,
                                     horizon=p.horizon, shrink=bool(p.shrink_acceleration),
                                     metric=self._metric, speed_noise=p.speed_noise)
        if start is None:
            start = hand
        anchors = np.column_stack([hand, start])  # (3, 2): g @ anchors = [g·H, g·S]
        return path_set, region, hand, start, anchors, (anchors * anchors).sum(axis=0)

    def _region_of(self, point) -> int:
        d = self.items - point
        d2 = np.einsum("ij,ij->i", d, d)
        k = int(np.argmin(d2))
        return k if d2[k] <= self.region_radius**2 else -1

    def weigh(self, prepared, x: np.ndarray) -> np.ndarray:
        """Unnormalised weights ``Π (ε_i + w_i)`` of particles ``x`` (M, 4), (M,)."""
        p = self.params
        path_set, region, hand, start, anchors, anchors2 = prepared
        g = x[:, :3]
        # |g - H|², |g - S|² from one product (W_e's arrival test, W_g)
        d2 = g @ anchors
        d2 *= -2.0
        d2 += anchors2
        d2 += (g * g).sum(axis=1)[:, None]
        np.maximum(d2, 0.0, out=d2)
        w = None
        if region >= 0:  # eq. 17: at an object, W_b replaces W_r (and W_g)
            w = cues.proximity_weight(x, self.items[region], p.proximity_gain,
                                      p.proximity_epsilon)
        if path_set is not None:
            # W_e's travel distance: to the closest approach on the ray, not capped by
            # W_r's horizon (a slow hand's ray would reach no goal within it)
            if region < 0:
                geometry = path_set.geometry(x, free=True)
                tau = geometry[3]
                wr = cues.trajectory_weight(path_set, geometry, p.trajectory_std,
                                            p.trajectory_angle_std, p.trajectory_epsilon)
                w = wr if w is None else w * wr
            else:
                tau = path_set.closest_times(x, horizon=False)
            targets = cues.arrival_targets(path_set, tau, x, hand, p.arrival_radius,
                                           p.max_time_to_arrive, p.arrival_order == 2,
                                           hand_distance2=d2[:, 0])
            we = cues.arrival_weight(path_set, targets, x[:, 3], p.time_to_arrive_std,
                                     p.time_to_arrive_epsilon)
            w = we if w is None else w * we
        elif region >= 0:  # at rest at an object: arrived there
            we = cues.resting_arrival_weight(x, hand, p.arrival_radius, p.time_to_arrive_std,
                                             p.time_to_arrive_epsilon)
            w = w * we
        if p.progress_gain > 0 and region < 0:
            distances = np.sqrt(d2, out=d2)
            wg = cues.progress_weight(x, start, hand, p.progress_gain, p.progress_epsilon,
                                      distances=(distances[:, 1], distances[:, 0]))
            w = wg if w is None else w * wg
        return self._ones if w is None else w

    def step(self, state: Filter3DState, time: float, measurement,
             valid: bool = True) -> Filter3DState:
        """The state after one time step at ``time`` (s) with ``measurement`` (3, scene
        frame, m); ``valid`` False or a non-finite coordinate skips the update.
        ``state`` is not modified."""
        p = self.params
        z = np.asarray(measurement, dtype=float).reshape(-1)
        ok = (bool(valid) and z.shape == (3,) and math.isfinite(time)
              and bool(np.all(np.isfinite(z))))
        rng = step_generator(state.seed, state.step)
        lo, hi = self.box_min, self.box_max
        if ok:
            history = np.empty_like(state.history)
            history[:-1] = state.history[1:]
            history[-1] = (time, z[0], z[1], z[2])
            received = state.received + 1
            n = min(received, history.shape[0])
            paths = np.empty_like(state.paths)
            paths[1:] = state.paths[:-1]
            paths[0] = cues.fit_path(history[-n:, 0], history[-n:, 1:], p.fit_points,
                                     p.curve_points)
            start = state.start if state.received else z.copy()
            skipped = state.skipped
        else:
            history, paths, received = state.history.copy(), state.paths.copy(), state.received
            start = state.start
            skipped = state.skipped + 1
        filled = min(received, paths.shape[0])
        if filled and (ok or p.hold_evidence):
            # A dropped frame re-weighs with the last fits (their elapsed times grow).
            prepared = self.prepare(paths[:filled], time, start)
            # single precision: half the cost of the draws, and far finer than Σ needs
            noise = rng.standard_normal((p.iterations, self.num_particles, 4), dtype=np.float32)
            noise *= self._std
            noise[0] += state.motion
            offsets = rng.random(p.iterations)
            x, w, total = state.particles, state.weights, 1.0
            for k in range(p.iterations):
                x = x.take(resampling.systematic_indices(w, total, offsets[k], self._ramp),
                           axis=0)
                x += noise[k]
                np.maximum(x, lo, out=x)
                np.minimum(x, hi, out=x)
                w = self.weigh(prepared, x)
                total = float(w.sum())
                if not 0.0 < total < math.inf:  # (a NaN weight makes the sum NaN)
                    w, total = self._ones, float(self.num_particles)
            weights = w / total
            particles = x
        else:
            noise = rng.standard_normal((self.num_particles, 4))
            noise *= self._std
            noise += state.motion
            particles = state.particles + noise
            np.maximum(particles, lo, out=particles)
            np.minimum(particles, hi, out=particles)
            weights = state.weights.copy()
        mean = weights @ particles
        div = cues.item_divergences(particles, weights, self.items, p.item_std)
        predicted = -1
        probabilities = self._uniform.copy()
        if state.step + 1 >= self.warmup and received > 0:
            scored = np.append(div, p.no_item_divergence) if self.judges_no_item else div
            predicted = decide(scored)
            if predicted == self.num_items:  # "no item" is the least divergent
                predicted = NO_ITEM
            if np.any(np.isfinite(div)):
                probabilities = resampling.normalise_log_weights(
                    -scored / p.probability_temperature)
        return Filter3DState(
            particles=particles, weights=weights, history=history, paths=paths,
            start=start.copy(),
            previous_mean=mean, motion=p.motion_gain * (mean - state.previous_mean),
            item_probabilities=probabilities, item_divergences=div,
            predicted_item=predicted, time_to_arrive=max(0.0, float(mean[3])),
            seed=state.seed, step=state.step + 1, received=received, skipped=skipped)
