"""The particle filter of Sharif et al. (section 2.2, Algorithm 1), as a pure core.

No Drake here: :class:`IntentFilterCore` turns a :class:`FilterState` and one
measurement into the next state, and
:class:`~intentsim.systems.prosthesis.intent_particle_filter.IntentParticleFilter` is the
thin LeafSystem around it.

State (eq. 1): each particle is ``x = [p_x, p_y, t_a]`` -- where the reach will
cross Γ (Γ-frame metres) and the time left until the hand arrives (seconds).
"Arrives" is reaching the arrival surface ``arrival_depth`` behind Γ (default
4.5 cm: the paper world's grasp point, the event the datasets' ``t_arrive``
names); with ``arrival_depth = 0`` it is the paper's t_a, the time until the
hand intercepts Γ.

One time step, the paper's Algorithm 1 with the choices it leaves open:

- **Initial posterior** (eq. 4, Algorithm 1 line 3): uniform on the box
  ``[x_min, x_max]``, drawn once when the filter is (re)initialised -- line 3
  sits inside the algorithm, but redrawing every step would throw the posterior
  P_{t-1} away. The default box (see :meth:`IntentFilterCore.state_box`) is the
  items' extent on Γ plus ``prior_margin`` on every side, and ``t_a`` in
  ``[0, max_time_to_arrive]``.
- **Prediction** (eqs. 5-7): ``x ~ N(x_{t-1} + m_t, Σ)`` with diagonal
  ``Σ = diag(transition_std²)`` and ``m_t = x̄_{t-1} - x̄_{t-2}`` (eq. 6: the
  change of the particle mean over the previous step -- the newest one known
  when step t starts; the first two steps are special, see
  :meth:`IntentFilterCore._motion_term`), scaled by ``motion_gain`` (1 = the
  paper). The motion term is one step's worth of motion, so it is added in the
  first of the N iterations only; iterations 2..N refine the same time step and
  move the particles by the noise alone. (Adding m_t in every iteration would
  move the cloud N times as far as it moved last step and make the filter's own
  motion term a runaway feedback.) After each prediction the particles are clipped
  to the prior box: the paper calls x_min and x_max the minimum and maximum of
  the system states, and without a bound a cloud that lost the targets (where
  the ε floor makes the weights flat) drifts on its own motion term for ever.
  In particular ``t_a`` stays in ``[0, max_time_to_arrive]``.
- **Weighting** (eqs. 8-9): the product over the cues of ``ε_i + w_i``; the
  cues are pluggable (``intentsim.systems.prosthesis.intent_cues``), and those that return
  ``None`` from ``prepare`` this step contribute nothing. ``prepare`` runs once
  per step (curve fits and mixture means depend on the measurements only); per
  iteration only the vectorised kernels are evaluated. The product is taken
  linearly when every active cue offers ``weight`` (each factor is at least
  ε_i > 0, so it cannot underflow), else -- or if it does underflow -- as a sum
  of ``log_weight`` terms shifted by their maximum.
- **Resampling**: systematic (``intentsim.systems.prosthesis.resampling``) on those
  weights; an unusable weight vector falls back to uniform (keep the particles).
  The loop is rotated: iteration k is *resample, predict, weight*, so a step
  ends with weighted particles and the state keeps the last weighting's
  normalised weights; the next step starts by resampling them. That is the same
  chain of operations as Algorithm 1 (the final resample of step t happens at
  the start of step t+1) but the state -- and the ``particles`` and
  ``particle_weights`` outputs -- are the weighted sample the estimates are
  computed from, not a resampled copy with flat weights (which carries the same
  posterior with extra resampling noise).
- **Invalid measurement** (flag <= 0.5, or any non-finite coordinate): no
  measurement update; the particles take one prediction draw (time passes,
  the motion term carries them on), their weights stay, and the step is counted
  in ``skipped``. The measurement does not enter the history.

Classification (eqs. 10-11): ``D_k = KL(I_k || ω)`` where ``I_k`` is the
Gaussian ``N(μ_k, Σ_k)`` around item k's projection on Γ, evaluated at the
particle positions and **normalised over the particles**, and ``ω`` are the
particle weights. Both are then distributions over the same M support points,
so ``D_k >= 0`` is a true KL divergence; with the raw density values (eq. 11
taken literally) a far-away item, where ``I_k ≈ 0``, would get ``D_k ≈ 0`` and
win. The weights are the last weighting step's normalised weights (see the
rotated loop above): they are what the posterior sample is, and after a
resample they would be flat and ``D_k`` would only measure how spread ``I_k``
is over the particles. ``predicted_item = argmin_k D_k``, and
``item_probabilities = softmax(-D / probability_temperature)`` (temperature in
nats; each nat of divergence gap is a factor e in the odds at temperature 1).

Warm-up: the paper's filter takes T+Q steps before its first inference. Here
the filter runs from the first measurement (so it has converged by then), but
reports ``predicted_item = -1`` ("none") and uniform ``item_probabilities``
until T+Q time steps have been taken since initialisation (and at least one
valid measurement has arrived): the T+Q-th step, the first whose mixtures can be
complete, makes the first inference. Sampled at the frame times in a diagram
(a sample at t = k·period shows k updates), the first T+Q samples read -1.
``time_to_arrive`` is always the weighted mean ``t_a`` of the particles.

(No ``from __future__ import annotations`` in this module: ``pydrake.common.yaml``
reads :class:`ParticleFilterParams`' field types at run time.)

State caching: the curve features of the last Q+1 instants (fits over T
points each,
:func:`~intentsim.systems.prosthesis.measurement_history.instant_features`) are
kept in the state, so a step fits one new window, not Q+1; they equal a fresh
computation from the kept measurements bit for bit.

Defaults and tuning: :class:`ParticleFilterParams` says what each value is and
on what it was chosen. The runs behind those choices, the diagnosis of why the
faithful filter trails the heading baseline on its own scene, and the tuned
configuration ``models/prosthesis_pf_tuned.yaml`` are in ``docs/pf_tuning.md``,
each number beside the command that prints it (or dated, where none does).

Plane: the filter needs Γ; a plane-free scene is refused at construction with
:meth:`~intentsim.systems.prosthesis.scene.Scene.require_plane`'s SceneError (a
ValueError) pointing at ``pf3d``
(:mod:`~intentsim.systems.prosthesis.particle_filter_3d_core`).

Randomness: each step draws from ``numpy.random.Generator(PCG64([seed, step]))``
-- a function of the seed and the step counter held in the state, so a state
and a measurement always give the same next state (bit-identical), whatever
happened before or in other filters.
"""

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from intentsim.systems.prosthesis import resampling
from intentsim.systems.prosthesis.intent_cues import (
    ARRIVAL_DEPTH,
    ItemProximityCue,
    TimeToArriveCue,
    TrajectoryCue,
)
from intentsim.systems.prosthesis.measurement_history import (
    FEATURE_COLUMNS,
    CurveFeatures,
    MeasurementHistory,
    instant_features,
)
from intentsim.systems.prosthesis.particle_prior import initial_generator, prior_box, step_generator
from intentsim.systems.prosthesis.scene import Scene

#: Particles per block when evaluating cues (memory-bound beyond a few thousand).
_BLOCK = 8192

#: Columns of a history row.
_HISTORY_COLUMNS = 5  # t, x, y, z (Γ frame), filled (1.0) / empty (0.0)


@dataclasses.dataclass
class ParticleFilterParams:
    """Hyper-parameters of the intent particle filter (defaults: the paper's, or argued).

    Only float / int / list[float] fields, so a scenario YAML maps onto it with
    ``pydrake.common.yaml``. Units in brackets. Defaults marked *paper* are
    section 3's; the rest are the paper's "trial and error" redone, starting from
    the physics noted at each field, on synthetic reaches of the default scene
    (4 items 15 cm apart, hand starting ~0.4 m in front of Γ, 2-4.6 s reaches,
    30 Hz, tracker noise and dropouts, moving average of 10): straight and curved
    minimum-jerk reaches, and the paper-protocol dataset of
    ``intentsim dataset prosthesis`` (160 reaches, seed 0), chosen on subjects
    0-4 and confirmed on subjects 5-9. Σ_r and the t_a cap were chosen last that
    way. T = 20 is the paper's and stays the default although T = 10 scores
    better (``models/prosthesis_pf_tuned.yaml``, chosen on subjects 0-7). The runs
    and the commands that redo them: ``docs/pf_tuning.md``.
    """

    #: M, number of particles. *paper*
    num_particles: int = 100
    #: N, iterations of predict/weight/resample per time step. *paper*
    iterations: int = 10
    #: λ0, decay of the mixture weights over past instants (eq. 14). *paper*
    decay: float = 0.99
    #: T, measurements in each least-squares curve fit. *paper*
    fit_points: int = 20
    #: Q, past instants in the mixtures (eqs. 13, 20: instants t-Q ... t). *paper*
    mixture_instants: int = 5
    #: sqrt of diag Σ (eq. 5), per iteration [m, m, s]. The N=10 iterations of a
    #: step explore sqrt(10) x that: ~10 cm and ~0.6 s. The weights are flat beyond
    #: a few Σ_r / Σ_e (the ε floor of eq. 9), so the cloud must be able to follow
    #: the targets when they jump -- from the hand's projection to the extrapolated
    #: crossing when a reach starts (10-30 cm), from the t_a cap to ~2 s within a few
    #: steps. 3 cm / 0.2 s chosen on the synthetic reaches (1 cm / 0.05 s strands
    #: the cloud there).
    transition_std: list[float] = dataclasses.field(default_factory=lambda: [0.03, 0.03, 0.2])
    #: Scale of the motion term m_t in eq. 7 [-]; 1 is the paper, 0 switches it off.
    motion_gain: float = 1.0
    #: sqrt of diag Σ_r (eq. 13) [m, m]: the scatter of the curve extensions of a
    #: slow reach (several cm early on, when the hand is 0.3-0.4 m from Γ, and they
    #: jump from frame to frame with the noisy endpoint velocity), about half the
    #: 15 cm between items. 8 cm chosen over 2 and 4 cm on subjects 0-4 of the
    #: protocol dataset, confirmed on 5-9.
    trajectory_std: list[float] = dataclasses.field(default_factory=lambda: [0.08, 0.08])
    #: ε_r (eq. 9) for W_r [-], relative to the kernel peak 1.
    trajectory_epsilon: float = 0.05
    #: θ (eq. 12) [m/s]: |v·n| below it is "parallel". A slow reach approaches Γ at
    #: 0.1-0.3 m/s; noise on a 20-point fit's velocity is ~1 cm/s.
    regime_threshold: float = 0.03
    #: C_b (eq. 18) [1/m²]: W_b halves at 1/sqrt(C_b) = 3 cm from the item.
    proximity_gain: float = 1111.0
    #: ε_b (eq. 9) for W_b [-].
    proximity_epsilon: float = 0.05
    #: sqrt Σ_e (eq. 20) [s]: a fraction of a second against 2-4 s reaches; the
    #: constant-velocity estimate H_z / |v_z| is itself off by ~0.3-0.5 s while the
    #: hand accelerates or brakes. 0.4 s chosen over 0.25 s on the synthetic reaches.
    time_to_arrive_std: float = 0.4
    #: ε_e (eq. 9) for W_e [-].
    time_to_arrive_epsilon: float = 0.05
    #: Depth behind Γ of the surface "arrival" is measured at [m]; 0 = Γ (eq. 1).
    #: The default (:data:`~intentsim.systems.prosthesis.intent_cues.ARRIVAL_DEPTH`,
    #: :class:`TimeToArriveCue`'s too) names the event the ground truth names: the
    #: paper world's hand arrives at its grasp point, 4.5 cm behind Γ, and the
    #: datasets' t_arrive is that arrival. Set it to your own scene's grasp depth
    #: (0 to estimate the crossing of Γ).
    arrival_depth: float = ARRIVAL_DEPTH
    #: sqrt of diag Σ_k of the item Gaussians I_k (eq. 10) [m, m]: about the width
    #: of a converged cloud (Σ, Σ_r above), a third of the item spacing; 5 cm chosen
    #: over 2, 3, 4 and 7 cm on the synthetic reaches.
    item_std: list[float] = dataclasses.field(default_factory=lambda: [0.05, 0.05])
    #: Temperature of softmax(-D_KL) for item_probabilities [nats].
    probability_temperature: float = 1.0
    #: Margin around the items' extent on Γ of the default prior box [m].
    prior_margin: float = 0.15
    #: Upper end of t_a in the prior box (x_max of eq. 4), and cap of the t_a
    #: targets [s]. While the hand is still accelerating, the constant-velocity
    #: estimate of eq. 19 is many seconds (|v·n̂| is small) and runs into this cap,
    #: so the cap is the early t_a estimate: it should be a plausible *long* time
    #: left, not the longest conceivable one. Slow 40 cm reaches take 2-4.6 s and
    #: the first T+Q = 25 frames (0.8 s) are never scored; 3.5 s chosen over 4 and
    #: 5 s (the old default) by the t_a nRMSE on subjects 0-4, confirmed on 5-9.
    #: Raise it for slower motions.
    max_time_to_arrive: float = 3.5
    #: x_min [p_x, p_y, t_a] overriding the default box; [] = derived from the scene.
    state_min: list[float] = dataclasses.field(default_factory=list)
    #: x_max [p_x, p_y, t_a] overriding the default box; [] = derived from the scene.
    state_max: list[float] = dataclasses.field(default_factory=list)

    def validate(self) -> "ParticleFilterParams":
        """Raise ``ValueError`` naming the first bad field; returns ``self``."""

        def need(ok, field, what):
            if not ok:
                value = getattr(self, field)
                raise ValueError(f"ParticleFilterParams.{field} {what}, got {value!r}")

        def positive(field):
            v = getattr(self, field)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, field, "must be > 0")

        def non_negative(field):
            v = getattr(self, field)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0, field, "must be >= 0")

        def floats(field, n, check=lambda v: True):
            v = getattr(self, field)
            ok = isinstance(v, (list, tuple)) and len(v) == n
            ok = ok and all(
                isinstance(e, (int, float)) and math.isfinite(e) and check(e) for e in v
            )
            need(ok, field, f"must be {n} finite numbers in range")

        for field, low in (("num_particles", 1), ("iterations", 1), ("fit_points", 3),
                           ("mixture_instants", 0)):
            v = getattr(self, field)
            need(isinstance(v, int) and not isinstance(v, bool) and v >= low, field,
                 f"must be an integer >= {low}")
        need(isinstance(self.decay, (int, float)) and 0 < self.decay <= 1, "decay",
             "(λ0) must be in (0, 1]")
        floats("transition_std", 3, lambda e: e >= 0)
        floats("trajectory_std", 2, lambda e: e > 0)
        floats("item_std", 2, lambda e: e > 0)
        for field in ("regime_threshold", "trajectory_epsilon", "proximity_epsilon",
                      "time_to_arrive_epsilon", "prior_margin", "motion_gain"):
            non_negative(field)
        for field in ("proximity_gain", "time_to_arrive_std", "probability_temperature",
                      "max_time_to_arrive"):
            positive(field)
        need(isinstance(self.arrival_depth, (int, float)) and math.isfinite(self.arrival_depth),
             "arrival_depth", "must be a finite number")
        for field in ("state_min", "state_max"):
            v = getattr(self, field)
            need(isinstance(v, (list, tuple)) and len(v) in (0, 3)
                 and all(isinstance(e, (int, float)) and math.isfinite(e) for e in v),
                 field, "must be [] or 3 finite numbers [p_x, p_y, t_a]")
        if self.state_min and self.state_max:
            need(all(a < b for a, b in zip(self.state_min, self.state_max, strict=True)),
                 "state_min", f"must be below state_max {self.state_max!r} in every entry")
        return self

    @property
    def history_length(self) -> int:
        """Measurements the default cues need kept: T + Q."""
        return self.fit_points + self.mixture_instants


def default_cues(params: ParticleFilterParams) -> list:
    """The paper's cues: W_r (trajectory), W_b (item proximity), W_e (time to arrive)."""
    curve = dict(
        fit_points=params.fit_points,
        mixture_instants=params.mixture_instants,
        decay=params.decay,
        regime_threshold=params.regime_threshold,
    )
    return [
        TrajectoryCue(std=params.trajectory_std, epsilon=params.trajectory_epsilon, **curve),
        ItemProximityCue(gain=params.proximity_gain, epsilon=params.proximity_epsilon),
        TimeToArriveCue(
            std=params.time_to_arrive_std,
            epsilon=params.time_to_arrive_epsilon,
            max_time=params.max_time_to_arrive,
            arrival_depth=params.arrival_depth,
            **curve,
        ),
    ]


@dataclasses.dataclass
class FilterState:
    """Everything the filter carries from one step to the next (numpy arrays)."""

    particles: np.ndarray  # (M, 3) [p_x, p_y, t_a], Γ frame
    weights: np.ndarray  # (M,) normalised weights of the last weighting step
    history: np.ndarray  # (H, 5) rows [t, x, y, z, filled], oldest first, Γ frame
    features: np.ndarray  # (Q+1, FEATURE_COLUMNS) curve features, newest first (a cache)
    previous_mean: np.ndarray  # (3,) x̄ at the end of the last step
    motion: np.ndarray  # (3,) m = x̄_{t-1} - x̄_{t-2} for the next prediction
    item_probabilities: np.ndarray  # (K,)
    item_divergences: np.ndarray  # (K,) D_KL(I_k || ω)
    predicted_item: int  # -1 = none
    time_to_arrive: float  # seconds
    seed: int
    step: int  # time steps taken since initialisation
    received: int  # valid measurements taken since initialisation
    skipped: int  # invalid measurements (prediction-only steps)

    def copy(self) -> "FilterState":
        return dataclasses.replace(
            self,
            **{
                f.name: getattr(self, f.name).copy()
                for f in dataclasses.fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)
            },
        )

    def measurement_history(self, now: float, inputs: Mapping | None = None):
        """The kept valid measurements as a :class:`MeasurementHistory`."""
        rows = _kept_rows(self.history, self.received)
        return MeasurementHistory(rows[:, 0], rows[:, 1:4], now, inputs)


def _kept_rows(history: np.ndarray, received: int) -> np.ndarray:
    """The rows of ``history`` (H, 5) that hold measurements, oldest first (a view)."""
    return history[history.shape[0] - min(received, history.shape[0]):]


def _usable(time: float, z: np.ndarray, valid) -> bool:
    """Whether a step can take ``z``: flagged valid, 3 finite coordinates, a finite time."""
    ok = bool(valid) and z.shape == (3,) and math.isfinite(time)
    return ok and math.isfinite(z[0]) and math.isfinite(z[1]) and math.isfinite(z[2])


def item_divergences(points, weights, item_means, item_std) -> np.ndarray:
    """``D_k = KL(I_k || ω)`` of eq. 11 for every item, shape (K,).

    ``points`` (M, 2) particle positions on Γ, ``weights`` (M,) their
    normalised weights, ``item_means`` (K, 2) the μ_k, ``item_std`` (2,) the
    square root of diag Σ_k. ``I_k`` is evaluated at the particles and
    normalised over them, in log space (a distant item does not underflow):
    with ``a_km = log I_k(p_m) + c`` and ``Z_k = Σ_m exp(a_km)``,
    ``q_km = exp(a_km) / Z_k`` and ``D_k = Σ_m q_km (a_km - log ω_m) - log Z_k``.
    A weight of 0 is floored at the smallest positive double.
    """
    p = np.asarray(points, dtype=float)
    mu = np.asarray(item_means, dtype=float)
    scale = math.sqrt(0.5) / np.asarray(item_std, dtype=float)
    dx = (p[:, 0] * scale[0])[None, :] - (mu[:, 0] * scale[0])[:, None]  # (K, M)
    dy = (p[:, 1] * scale[1])[None, :] - (mu[:, 1] * scale[1])[:, None]
    dx *= dx
    dy *= dy
    dx += dy
    a = np.negative(dx, out=dx)  # log I_k(p_m) up to a constant per item
    a -= a.max(axis=1)[:, None]
    q = np.exp(a)
    z = q.sum(axis=1)
    q /= z[:, None]
    log_w = np.log(np.maximum(np.asarray(weights, dtype=float), np.finfo(float).tiny))
    a -= log_w
    return (q * a).sum(axis=1) - np.log(z)


def probabilities_from_divergences(divergences, temperature: float = 1.0) -> np.ndarray:
    """``softmax(-D / temperature)``: the item probabilities (sum 1)."""
    return resampling.normalise_log_weights(-np.asarray(divergences, dtype=float) / temperature)


class IntentFilterCore:
    """One time step of the intent particle filter at a time (see the module docstring).

    ``scene`` gives the items and Γ; ``params`` the hyper-parameters (validated);
    ``cues`` the weight functions (default :func:`default_cues`). The core holds
    no per-reach state: that is all in :class:`FilterState`.
    """

    def __init__(self, scene: Scene, params: ParticleFilterParams | None = None,
                 cues: Sequence | None = None):
        # The paper's filter lives on Γ: a plane-free scene is a SceneError (a ValueError)
        # naming the scene and pointing at pf3d, not a failure deep in a projection.
        scene.require_plane("the paper's particle filter (pf, !ParticleFilter)")
        self.scene = scene
        self.params = (params if params is not None else ParticleFilterParams()).validate()
        self.cues = list(default_cues(self.params) if cues is None else cues)
        for cue in self.cues:
            if not (callable(getattr(cue, "prepare", None))
                    and callable(getattr(cue, "log_weight", None))):
                raise TypeError(f"cue {cue!r} needs prepare(history, scene) and "
                                "log_weight(params, particles) methods")
        p = self.params
        self.num_particles = p.num_particles
        self.num_items = scene.num_items
        self.history_length = max(
            [p.history_length] + [int(getattr(c, "history_length", 0)) for c in self.cues]
        )
        self.warmup = p.history_length
        self._std = np.asarray(p.transition_std, dtype=float)
        self._item_means = scene.items_on_plane.copy()
        self._item_std = np.asarray(p.item_std, dtype=float)
        self._uniform_probabilities = np.full(self.num_items, 1.0 / self.num_items)
        self.box_min, self.box_max = self.state_box()
        self._ramp = np.arange(self.num_particles, dtype=float)
        self._ones = np.ones(self.num_particles)

    def state_box(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x_min, x_max)`` of the uniform prior (eq. 4), each ``[p_x, p_y, t_a]``.

        Default: the items' projections on Γ, their bounding rectangle grown by
        ``prior_margin`` on every side (so the prior covers every item and the
        plausible misses around them, but not the whole plane), and
        ``t_a ∈ [0, max_time_to_arrive]``. ``state_min``/``state_max`` override.
        """
        p = self.params
        return prior_box(self.scene.items_on_plane, p.prior_margin, p.max_time_to_arrive,
                         p.state_min, p.state_max)

    def initial_state(self, seed: int = 0) -> FilterState:
        """A fresh filter for a new reach: uniform particles drawn from ``seed``."""
        seed, rng = initial_generator(seed)
        m = self.num_particles
        particles = self.box_min + (self.box_max - self.box_min) * rng.random((m, 3))
        mean = particles.mean(axis=0)
        weights = np.full(m, 1.0 / m)
        div = item_divergences(particles[:, :2], weights, self._item_means, self._item_std)
        return FilterState(
            particles=particles,
            weights=weights,
            history=np.zeros((self.history_length, _HISTORY_COLUMNS)),
            features=np.zeros((self.params.mixture_instants + 1, FEATURE_COLUMNS)),
            previous_mean=mean,  # x̄_0, the prior's mean (see _motion_term)
            motion=np.zeros(3),  # step 1 predicts without a motion term
            item_probabilities=self._uniform_probabilities.copy(),
            item_divergences=div,
            predicted_item=-1,
            time_to_arrive=float(mean[2]),
            seed=seed,
            step=0,
            received=0,
            skipped=0,
        )

    def step(self, state: FilterState, time: float, measurement, valid: bool = True,
             inputs: Mapping | None = None) -> FilterState:
        """The state after one time step at ``time`` (seconds) with ``measurement``.

        ``measurement`` is the hand position (3,) in the *scene* frame (metres);
        ``valid`` False or a non-finite coordinate (or time) skips the
        measurement update. ``inputs`` are the extra cue inputs (port name ->
        array, or None when unconnected). ``state`` is not modified.
        """
        rng = step_generator(state.seed, state.step)
        z = np.asarray(measurement, dtype=float).reshape(-1)
        if _usable(time, z, valid):
            history, features, received = self._push_history(state, time, z)
            active = self._prepare_cues(history, features, received, time, inputs)
            particles, weights = self._iterate(state, active, rng)
            skipped = state.skipped
        else:
            history, features, received = (state.history.copy(), state.features.copy(),
                                           state.received)
            particles, weights = self._coast(state, rng)
            skipped = state.skipped + 1
        mean = weights @ particles
        divergences, probabilities, predicted = self._classify(
            particles, weights, state.step + 1, received)
        return FilterState(
            particles=particles,
            weights=weights,
            history=history,
            features=features,
            previous_mean=mean,
            motion=self._motion_term(mean, state.previous_mean),
            item_probabilities=probabilities,
            item_divergences=divergences,
            predicted_item=predicted,
            time_to_arrive=max(0.0, float(mean[2])),
            seed=state.seed,
            step=state.step + 1,
            received=received,
            skipped=skipped,
        )

    def _push_history(self, state: FilterState, time: float, z: np.ndarray):
        """(history, feature cache, received) with the valid measurement ``z`` added.

        The oldest history row drops out and ``z`` (scene frame) enters in the Γ
        frame; the cached curve features shift by one instant and only the
        newest instant is fitted.
        """
        history = np.empty_like(state.history)
        history[:-1] = state.history[1:]
        h = self.scene.to_plane(z)
        history[-1] = (time, h[0], h[1], h[2], 1.0)
        received = state.received + 1
        kept = _kept_rows(history, received)
        features = np.empty_like(state.features)
        features[1:] = state.features[:-1]
        features[0] = instant_features(kept[:, 0], kept[:, 1:4], self.params.fit_points)
        return history, features, received

    def _prepare_cues(self, history, features, received, time, inputs) -> list:
        """``(cue, cue_params)`` of the cues that have something to say this step."""
        p = self.params
        kept = _kept_rows(history, received)
        view = MeasurementHistory(kept[:, 0], kept[:, 1:4], time, inputs)
        view.seed_curve_features(
            p.fit_points, p.mixture_instants + 1,
            CurveFeatures.from_rows(features[: min(received, features.shape[0])]),
        )
        active = []
        for cue in self.cues:
            cue_params = cue.prepare(view, self.scene)
            if cue_params is not None:
                active.append((cue, cue_params))
        return active

    def _iterate(self, state: FilterState, active, rng) -> tuple[np.ndarray, np.ndarray]:
        """(particles, normalised weights) after the N resample-predict-weight iterations.

        The motion term enters the first prediction only (one step's motion, see
        the module docstring); all noise is drawn before the offsets, in one call
        each (the draws define the seeded stream).
        """
        linear = all(hasattr(cue, "weight") for cue, _ in active)
        n_iter = self.params.iterations
        noise = rng.standard_normal((n_iter, self.num_particles, 3))
        noise *= self._std
        noise[0] += state.motion
        offsets = rng.random(n_iter)
        x, w, total = state.particles, state.weights, 1.0
        for k in range(n_iter):
            x = x.take(resampling.systematic_indices(w, total, offsets[k], self._ramp), axis=0)
            x += noise[k]
            self._clip_to_box(x)
            w, total = self._weigh(active, linear, x)
        return x, w / total

    def _coast(self, state: FilterState, rng) -> tuple[np.ndarray, np.ndarray]:
        """(particles, weights) of a prediction-only step (an invalid measurement).

        One draw of eq. 5 with the motion term; no resampling and the weights stay.
        """
        noise = rng.standard_normal((self.num_particles, 3))
        noise *= self._std
        noise += state.motion
        particles = state.particles + noise
        self._clip_to_box(particles)
        return particles, state.weights.copy()

    def _clip_to_box(self, x: np.ndarray) -> None:
        """Clip particles ``x`` (M, 3) to the prior box, in place."""
        np.maximum(x, self.box_min, out=x)
        np.minimum(x, self.box_max, out=x)

    def _classify(self, particles, weights, steps: int, received: int):
        """(D (K,), item_probabilities (K,), predicted_item) of the weighted particles.

        Eqs. 10-11; undecided (uniform probabilities, -1) during the warm-up of
        ``steps`` < T+Q steps or before any valid measurement.
        """
        divergences = item_divergences(particles[:, :2], weights, self._item_means,
                                       self._item_std)
        if steps < self.warmup or received == 0:
            return divergences, self._uniform_probabilities.copy(), -1
        probabilities = probabilities_from_divergences(
            divergences, self.params.probability_temperature)
        best = np.sort(divergences)[:2]
        # A tie (a degenerate cloud, e.g. M = 1 far from every item) names no item.
        tied = best[1] - best[0] <= 1e-12 * max(1.0, abs(best[0]))
        return divergences, probabilities, -1 if tied else int(np.argmin(divergences))

    def _motion_term(self, mean: np.ndarray, previous_mean: np.ndarray) -> np.ndarray:
        """m for the next step's prediction: ``motion_gain · (x̄_t - x̄_{t-1})`` (eq. 6).

        The first two steps are special. Step 1 predicts with m = 0 (the initial
        state's: there is no x̄_{-1}). The m it hands to step 2 is x̄_1 - x̄_0, where
        x̄_0 is the mean of the uniform prior (eq. 4): the collapse of the prior
        onto the first step's weights, not motion of the hand (one measurement
        has none), and step 2's first prediction moves every particle by it.
        Kept: it is eq. 6 with the paper's P_0, and the defaults were chosen with
        it. From step 3 on, m is the change between two posterior means.
        """
        return self.params.motion_gain * (mean - previous_mean)

    @staticmethod
    def _linear_product(active, x):
        cue, cue_params = active[0]
        w = cue.weight(cue_params, x)
        for cue, cue_params in active[1:]:
            w *= cue.weight(cue_params, x)
        return w

    def _weigh(self, active, linear, x):
        """(unnormalised weights, their sum) of particles ``x`` under the active cues.

        Linear product when every cue offers ``weight`` (each factor ε_i + w_i);
        if that underflows or breaks (sum not in (0, inf)), log space instead.
        """
        if not active:
            return self._ones, float(self.num_particles)
        if linear:
            m = x.shape[0]
            if m <= _BLOCK:
                w = self._linear_product(active, x)
            else:  # blocks whose (block, L) temporaries stay in cache
                w = np.empty(m)
                for start in range(0, m, _BLOCK):
                    w[start:start + _BLOCK] = self._linear_product(active, x[start:start + _BLOCK])
            total = float(w.sum())
            if 0.0 < total < math.inf:
                return w, total
        lw = None
        for cue, cue_params in active:
            term = cue.log_weight(cue_params, x)
            lw = term if lw is None else lw + term
        w = resampling.exp_shifted(lw)
        return w, float(w.sum())
