"""Weight functions ("cues") of the intent particle filter, and the cue interface.

Sharif et al., section 2.3: the measurement likelihood is a product of weight
functions, one per cue (eq. 8), each made heavy-tailed by a constant (eq. 9),

    p(z_t | x_t)  ∝  Π_i (ε_i + w_i(x_t)).

A **cue** is any object with this small interface (duck-typed; subclass
:class:`IntentCue` for the defaults)::

    name: str                                   # for messages and logs
    input_ports: tuple[tuple[str, int], ...]    # extra vector inputs it reads (default none)
    history_length: int                         # measurements it needs kept (default 0)

    def prepare(self, history: MeasurementHistory, scene: Scene) -> object | None: ...
    def log_weight(self, params, particles: np.ndarray) -> np.ndarray: ...

``prepare`` runs once per time step, from the measurements only (curve fits,
mixture means: everything that does not depend on a particle; ``history`` is a
:class:`~intentsim.systems.prosthesis.measurement_history.MeasurementHistory`,
whose curve fits are computed once per step and shared by the cues). It returns the
parameters that ``log_weight`` needs, or ``None`` when the cue has nothing to
say at this step (the cue is then a constant factor and is skipped).
``log_weight`` runs once per filter iteration: ``particles`` is ``(M, 3)`` with
columns ``[p_x, p_y, t_a]`` (metres on Γ, metres on Γ, seconds) and it returns
``log(ε_i + w_i)`` for each particle, shape ``(M,)``, up to an additive constant.
It must be vectorised over particles; ``-inf`` is allowed (the resampler copes).
Optionally a cue also has ``weight(params, particles)`` returning ``ε_i + w_i``
itself (linear, positive): when every active cue has it the filter multiplies
linear weights, which saves a log and an exp per cue and iteration (the
paper's three cues do; they are the fast path).

A cue that needs a signal other than the hand position (gaze, EMG) lists it in
``input_ports``: :class:`~intentsim.systems.prosthesis.intent_particle_filter.IntentParticleFilter`
then declares a vector input port of that name and size, and hands its current
value to ``prepare`` as ``history.inputs[name]`` (``None`` when the port is not
connected). ``examples/custom_gaze_cue.py`` is a worked example: a ``GazeCue``
that prefers particles near the point on Γ the user looks at, fed by a
simulated eye tracker, added as ``default_cues(params) + [GazeCue()]``.

Conventions shared by the three cues of the paper (choices where the paper is
silent, argued in each class):

- **Kernels, not densities.** ``N(x; μ, Σ)`` in eqs. 13 and 20 is used as the
  Gaussian kernel ``exp(-½ (x-μ)ᵀ Σ⁻¹ (x-μ))`` with peak 1, and the mixture
  weights λ0^i of eq. 14 are normalised to sum to 1. So every w_i lies in
  ``[0, 1]`` like W_b of eq. 18 does, and ε_i is a dimensionless floor relative
  to a perfect match. With normalised densities ε_i would carry the units of
  the density and change meaning whenever Σ changes.
- **Q+1 instants.** Eqs. 13, 14 and 20 sum over ``i = t-Q, ..., t`` (``Q+1``
  components, weights λ0^0 ... λ0^Q); with fits over the last T points each,
  that uses exactly the last T+Q measurements, which is why the paper's filter
  needs T+Q steps before its first inference.
- **Eq. 17 as two cues.** "W_b^[k] if H in R_k, else W_r" is
  :class:`TrajectoryCue` (silent while the newest hand position is in a region)
  plus :class:`ItemProximityCue` (silent outside every region); together they
  are exactly eq. 17, and either can be dropped or replaced on its own.
- **Geometry in the Γ frame**, as in
  :mod:`~intentsim.systems.prosthesis.measurement_history` (which holds the
  measurement history and the curve fits the cues share): ``v·n̂ = v_z``, and
  the signed distance to Γ is ``H_z``.
"""

from __future__ import annotations

import math

import numpy as np

from intentsim.systems.prosthesis.measurement_history import (
    COL_DEPTH,
    COL_FITTED,
    COL_LINEAR_CROSSING,
    COL_LINEAR_OK,
    COL_NORMAL_VELOCITY,
    COL_PROJECTION,
    COL_QUADRATIC_CROSSING,
    COL_QUADRATIC_OK,
    COL_TIME,
    CurveFeatures,
    MeasurementHistory,
)
from intentsim.systems.prosthesis.scene import Scene

#: Default depth of the arrival surface behind Γ [m], the one default of
#: :class:`TimeToArriveCue` and ``ParticleFilterParams.arrival_depth``: the paper
#: world's hand arrives at its grasp point 4.5 cm behind Γ (items 8 cm behind Γ,
#: grasped 3.5 cm in front of their centre), the event the datasets' ``t_arrive``
#: names. 0 puts the surface on Γ itself (eq. 1 read literally).
ARRIVAL_DEPTH = 0.045


def mixture_weights(decay: float, count: int) -> np.ndarray:
    """λ0^i for i = 0 ... count-1 (newest first), normalised to sum to 1 (eq. 14)."""
    w = decay ** np.arange(count, dtype=float)
    return w / w.sum()


def _check_positive(value, what):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{what} must be a positive number, got {value!r}")
    return float(value)


def _check_epsilon(value, what):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{what} must be a number >= 0, got {value!r}")
    return float(value)


def _log_mixture(log_kernels: np.ndarray, log_mix: np.ndarray) -> np.ndarray:
    """log Σ_i exp(log_kernels[:, i] + log_mix[i]) without underflow, shape (M,)."""
    a = log_kernels + log_mix
    top = a.max(axis=1)
    top = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        return top + np.log(np.exp(a - top[:, None]).sum(axis=1))


class IntentCue:
    """Base class of cues (the interface is documented in the module docstring).

    A subclass implements ``prepare`` and ``log_weight``. It may also implement
    ``weight(params, particles)`` returning ``ε_i + w_i`` itself (linear, > 0):
    when every active cue has it, the filter multiplies linear weights instead
    of adding logs (faster; it falls back to ``log_weight`` if the product
    underflows).
    """

    name: str = "cue"
    input_ports: tuple[tuple[str, int], ...] = ()
    history_length: int = 0

    def prepare(self, history: MeasurementHistory, scene: Scene):  # pragma: no cover
        raise NotImplementedError

    def log_weight(self, params, particles: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({fields})"


class _CurveCue(IntentCue):
    """Shared settings of the two cues built on the curve fits (T, Q, λ0, θ)."""

    def __init__(self, fit_points, mixture_instants, decay, regime_threshold):
        if not (isinstance(fit_points, int) and fit_points >= 3):
            raise ValueError(f"fit_points (T) must be an integer >= 3, got {fit_points!r}")
        if not (isinstance(mixture_instants, int) and mixture_instants >= 0):
            raise ValueError(
                f"mixture_instants (Q) must be an integer >= 0, got {mixture_instants!r}"
            )
        if not (isinstance(decay, (int, float)) and 0.0 < decay <= 1.0):
            raise ValueError(f"decay (λ0) must be in (0, 1], got {decay!r}")
        self.fit_points = fit_points
        self.mixture_instants = mixture_instants
        self.decay = float(decay)
        self.regime_threshold = _check_epsilon(regime_threshold, "regime_threshold (θ)")
        self.history_length = fit_points + mixture_instants

    def _features(self, history: MeasurementHistory) -> CurveFeatures:
        return history.curve_features(self.fit_points, self.mixture_instants + 1)


class _KernelMixtureCue(_CurveCue):
    """A curve cue whose w is a λ0-weighted mixture of Gaussian kernels (eqs. 13, 20).

    ``prepare`` returns a tuple that ends with the mixture weights ω_i and their
    logs; a subclass gives ``_half_d2(params, particles)``, the (M, L) array of
    ½ (x - μ_i)ᵀ Σ⁻¹ (x - μ_i) of every particle to the L means (a new array:
    it is overwritten).
    """

    epsilon: float

    def _half_d2(self, params, particles):  # pragma: no cover
        raise NotImplementedError

    def weight(self, params, particles):
        """``ε + Σ_i ω_i exp(-½ (x - μ_i)ᵀ Σ⁻¹ (x - μ_i))`` per particle, (M,)."""
        e = self._half_d2(params, particles)
        np.negative(e, out=e)
        w = np.exp(e, out=e).dot(params[-2])
        w += self.epsilon
        return w

    def log_weight(self, params, particles):
        if self.epsilon > 0.0:
            return np.log(self.weight(params, particles))
        # ε = 0: the mixture in log space, finite where every kernel underflows
        return _log_mixture(-self._half_d2(params, particles), params[-1])


class TrajectoryCue(_KernelMixtureCue):
    """W_r, the trajectory weight function (eqs. 12-16), off inside a region R_k.

    Per instant i of the last Q+1: if the hand moves inwards (``v_i·n̂ < -θ``,
    eq. 12) the mixture mean ``j_i`` is the 2nd-order crossing ``c_{2,i}``, or
    ``c_{1,i}`` when that does not exist (eq. 15); otherwise (outwards,
    parallel, or no crossing at all) it is the hand's projection on Γ (eq. 16).
    An instant with fewer than T measurements behind it cannot be fitted: it is
    treated as carrying no direction information, like the parallel case, and
    also uses the projection. Then
    ``W_r(p) = Σ_i ω_i exp(-½ (p - j_i)ᵀ Σ_r⁻¹ (p - j_i))`` with ``ω_i ∝ λ0^i``
    (eqs. 13-14), over the particle's ``(p_x, p_y)``.

    Eq. 17: when the newest hand position lies in a region R_k, W_r is replaced
    by the item-proximity weight; with ``replaced_in_regions`` (the default)
    this cue then returns ``None`` and :class:`ItemProximityCue` takes over.
    """

    name = "trajectory"

    def __init__(
        self,
        std=(0.08, 0.08),
        epsilon: float = 0.05,
        fit_points: int = 20,
        mixture_instants: int = 5,
        decay: float = 0.99,
        regime_threshold: float = 0.03,
        replaced_in_regions: bool = True,
    ):
        super().__init__(fit_points, mixture_instants, decay, regime_threshold)
        std = [float(v) for v in std]
        if len(std) != 2:
            raise ValueError(f"trajectory std (Σ_r) needs 2 values (x, y), got {std}")
        for v in std:
            _check_positive(v, "trajectory std (Σ_r)")
        self.std = std
        self.epsilon = _check_epsilon(epsilon, "trajectory epsilon (ε_r)")
        self.replaced_in_regions = bool(replaced_in_regions)
        # Coordinates are scaled by sqrt(½)/σ, so a squared distance is already ½ d².
        self._scale = math.sqrt(0.5) / np.asarray(std)
        self._scale_xy = tuple(self._scale.tolist())
        self._mixture = [None] + [
            mixture_weights(self.decay, n) for n in range(1, mixture_instants + 2)
        ]

    def _mean_points(self, features: CurveFeatures) -> list:
        """The mixture means j_i as [x, y] lists, newest first (eqs. 12, 15, 16).

        Scalar code over the rows: L <= Q+1 is small, and it runs every step.
        """
        limit = -self.regime_threshold
        points = []
        for r in features.rows:
            if r[COL_FITTED] > 0.5 and r[COL_NORMAL_VELOCITY] < limit:  # inwards (eq. 12)
                if r[COL_QUADRATIC_OK] > 0.5:  # c2 where it exists (eq. 15)
                    points.append(r[COL_QUADRATIC_CROSSING])
                    continue
                if r[COL_LINEAR_OK] > 0.5:  # else c1
                    points.append(r[COL_LINEAR_CROSSING])
                    continue
            points.append(r[COL_PROJECTION])  # the projection (eq. 16)
        return points

    def means(self, history: MeasurementHistory) -> tuple[np.ndarray, np.ndarray]:
        """The mixture means j_i (L, 2) and regimes s_i (L,), newest first."""
        f = self._features(history)
        means = np.array(self._mean_points(f), dtype=float).reshape(-1, 2)
        return means, f.regimes(self.regime_threshold)

    def prepare(self, history, scene):
        if history.size == 0:
            return None
        if self.replaced_in_regions and history.region(scene) >= 0:
            return None
        points = self._mean_points(self._features(history))
        sx, sy = self._scale_xy  # scaled by sqrt(½)/σ for _half_d2
        mix = self._mixture[len(points)]
        return (np.array([x * sx for x, _ in points]), np.array([y * sy for _, y in points]),
                mix, np.log(mix))

    def _half_d2(self, params, particles):
        jx, jy = params[0], params[1]
        dx = (particles[:, 0] * self._scale[0])[:, None] - jx  # (M, L)
        dy = (particles[:, 1] * self._scale[1])[:, None] - jy
        dx *= dx
        dy *= dy
        dx += dy
        return dx


class ItemProximityCue(IntentCue):
    """W_b^[k], the item-proximity weight (eq. 18), active only inside R_k (eq. 17).

    ``W_b(p) = 1 / (1 + C_b ((p_x - o_x)² + (p_y - o_y)²))`` where ``o`` is item
    k's centre projected on Γ and k is the region holding the newest hand
    position. Outside every region the cue returns ``None`` (no factor).
    """

    name = "item_proximity"

    def __init__(self, gain: float = 1111.0, epsilon: float = 0.05):
        self.gain = _check_positive(gain, "proximity gain (C_b)")
        self.epsilon = _check_epsilon(epsilon, "proximity epsilon (ε_b)")

    def prepare(self, history, scene):
        if history.size == 0:
            return None
        k = history.region(scene)
        if k < 0:
            return None
        return scene.items_on_plane[k].copy()

    def weight(self, params, particles):
        """``ε_b + W_b`` per particle, (M,)."""
        dx = particles[:, 0] - params[0]
        dy = particles[:, 1] - params[1]
        dx *= dx
        dy *= dy
        dx += dy
        dx *= self.gain
        dx += 1.0
        w = np.reciprocal(dx, out=dx)
        w += self.epsilon
        return w

    def log_weight(self, params, particles):
        return np.log(self.weight(params, particles))  # W_b > 0: finite even for ε = 0


class TimeToArriveCue(_KernelMixtureCue):
    """W_e, the time-to-arrive weight function (eqs. 19-20).

    Eq. 19 writes ``t_{a,i} = H_{z,i} / (v_i·n̂) - t_elapsed``. With n̂ pointing
    at the user (the paper's z axis, Fig. 1) an approaching hand has
    ``H_z > 0`` and ``v·n̂ < 0``, so the quotient is *negative*; the time the hand
    needs to cover the distance ``H_z`` to Γ at its current speed is
    ``H_z / (-v·n̂)``. The reading used here, per instant i of the last Q+1:

    - hand on or behind Γ (``H_z + arrival_depth <= 0``): it has arrived,
      ``t_{a,i} = 0`` whatever its velocity;
    - hand in front and moving inwards (``v·n̂ < -θ``, the regime of eq. 12):
      ``t_{a,i} = (H_z + arrival_depth) / (-v·n̂) - (t - t_i)``, clipped to
      ``[0, max_time]``;
    - otherwise (parallel: ``v·n̂ ≈ 0`` makes the quotient explode; outwards:
      the hand is not coming; unfitted: no velocity) the instant has no
      component.

    ``arrival_depth`` (metres behind Γ) places the arrival surface, a plane
    parallel to Γ: t_a is the time until the hand reaches it. The default,
    :data:`ARRIVAL_DEPTH`, is the paper world's grasp point, the arrival its
    datasets' ground truth names; 0 puts it on Γ (the paper's t_a of eq. 1, the
    time until the hand intercepts Γ).
    The remaining components' weights λ0^i are renormalised; with none, the cue
    returns ``None``. ``W_e(t_a) = Σ_i ω_i exp(-½ (t_a - t_{a,i})² / σ_e²)``.
    """

    name = "time_to_arrive"

    def __init__(
        self,
        std: float = 0.4,
        epsilon: float = 0.05,
        fit_points: int = 20,
        mixture_instants: int = 5,
        decay: float = 0.99,
        regime_threshold: float = 0.03,
        max_time: float = 3.5,
        arrival_depth: float = ARRIVAL_DEPTH,
    ):
        super().__init__(fit_points, mixture_instants, decay, regime_threshold)
        self.std = _check_positive(std, "time-to-arrive std (Σ_e)")
        self.epsilon = _check_epsilon(epsilon, "time-to-arrive epsilon (ε_e)")
        self.max_time = _check_positive(max_time, "max_time")
        if not (isinstance(arrival_depth, (int, float)) and math.isfinite(arrival_depth)):
            raise ValueError(f"arrival_depth must be a finite number, got {arrival_depth!r}")
        self.arrival_depth = float(arrival_depth)
        self._scale = math.sqrt(0.5) / self.std

    def _components(self, features: CurveFeatures, now: float) -> tuple[list, list, list]:
        """(row indices, t_{a,i}, λ0^i) of the instants that have a component, newest first.

        Eq. 19 as read in the class docstring. Scalar code over the rows: L <= Q+1
        is small, and it runs every step.
        """
        limit, depth0 = -self.regime_threshold, self.arrival_depth
        instants, targets, lams = [], [], []
        lam, decay = 1.0, self.decay
        for i, r in enumerate(features.rows):
            depth = r[COL_DEPTH] + depth0
            vn = r[COL_NORMAL_VELOCITY]
            t = None
            if depth <= 0.0:  # on or behind the arrival surface
                t = 0.0
            elif r[COL_FITTED] > 0.5 and vn < limit:  # fitted and inwards
                t = min(max(depth / -vn - (now - r[COL_TIME]), 0.0), self.max_time)
            if t is not None:
                instants.append(i)
                targets.append(t)
                lams.append(lam)
            lam *= decay
        return instants, targets, lams

    def targets(self, history: MeasurementHistory) -> tuple[np.ndarray, np.ndarray]:
        """(t_{a,i} (L,), has_component (L,)), newest first; see the class docstring."""
        f = self._features(history)
        instants, targets, _ = self._components(f, history.now)
        out, present = np.zeros(len(f)), np.zeros(len(f), dtype=bool)
        out[instants] = targets
        present[instants] = True
        return out, present

    def prepare(self, history, scene):
        if history.size == 0:
            return None
        _, targets, mix = self._components(self._features(history), history.now)
        if not targets:
            return None
        mix = np.array(mix)
        mix /= mix.sum()
        return np.array(targets) * self._scale, mix, np.log(mix)  # scaled for _half_d2

    def _half_d2(self, params, particles):
        d = (particles[:, 2] * self._scale)[:, None] - params[0]  # (M, L)
        d *= d
        return d
