"""The cues of the plane-free intent particle filter, as pure numpy functions.

Sharif et al. (section 2.3) weigh particles ``[p_x, p_y, t_a]`` on the plane Γ
with three cues; without Γ a particle is ``[g_x, g_y, g_z, t_a]``, a goal
point anywhere in the scene frame and the time left until the hand gets there.
Each cue is generalised, not dropped (scene frame, metres, seconds):

* **Path fits** (the paper's T-point least-squares fits, eq. 15): per instant i
  of the last Q+1, :func:`fit_path` fits ``H(τ) = p + u τ`` (1st order, last T
  measurements) and ``H(τ) = p + u τ + ½ a τ²`` (2nd order, last
  ``curve_points``), τ the time relative to instant i, plus the standard errors
  σ_a of a and σ_u of u from the fits' residuals. They reuse the cached
  least-squares projectors of
  :mod:`~intentsim.systems.prosthesis.measurement_history`, so a fit is a
  function of its window alone.
* **W_r, closest approach** (eqs. 13-16 without Γ): the paper scores a particle by
  how close it is to where the extrapolated curve crosses Γ. Here the extrapolated
  path of instant i is scored by how close it comes to the particle's goal g:
  ``d_i(g)² = min_{0 <= τ <= τ_max,i} |M (H_i(τ) - g)|²`` (:class:`PathSet`,
  :func:`closest_approach`), and

      W_r(g) = Σ_i ω_i (r_i exp(-½ d_i(g)² / (σ_r² + κ² R_i(g)²)) + 1 - r_i),

  ``ω_i ∝ λ0^i`` (eq. 14) over the instants whose hand moves faster than θ
  (eq. 12's "inwards": without a plane the only regime that carries direction is
  "moving"; a hand at rest, the paper's parallel case, gives no component). Each
  instant's kernel is weighted by its evidence r_i, a flat rest making up its
  mixture weight: ``r_i = |u_i|² / (|u_i|² + 3 σ_u,i² + σ_v²)``
  (:func:`moving_paths`), the share of the line's squared speed that is not
  noise. A hand that has barely moved (the first frames after onset, or one
  settling) then points to no goal; the paper's hard θ stays below it.
  ``R_i(g) = |M (H_i(τ*) - H_i(0))|`` is how far the path was extrapolated to its
  closest approach: an error κ in the direction of motion (radians) misses a goal
  at range R by about κR, so the kernel widens with the range; σ_r is the width at
  the hand (tracker noise and the size of the goal). ``M = diag(1, 1/ρ, 1)``
  makes the kernel ρ times wider vertically (the paper's Σ_r is diagonal too)
  where the path passes *above* the goal: a hand lifts off the table mid-reach,
  so its early rays point up, over the object it goes to. Where the path passes
  below the goal the vertical miss counts in full (the lift is no excuse for
  missing a goal upward; ``(1 - 1/ρ²) min(0, H_y(τ*) - g_y)²`` is added back to
  d², τ* kept from the symmetric metric). A goal behind the hand has τ* = 0, so
  it is scored by its distance to the hand alone.
  For the 2nd-order path (Newton steps from the ray's τ*) ``τ_max,i`` is the time
  the path stops advancing along ``u`` (``u·H'(τ) = 0``), else the horizon; the
  1st-order path is a ray (horizon only).
* **W_b, proximity to an object** (eqs. 17-18 without Γ): while the newest hand
  position lies in the sphere R_k around object k, W_r is replaced by
  ``W_b(g) = 1 / (1 + C_b |g - o_k|²)`` over the 3D goal.
* **W_e, arrival time** (eqs. 19-20 without Γ): the distance along instant i's
  ray to its closest approach to g, ``s_i(g) = |u_i| τ*_i(g)`` (τ* not capped by
  W_r's horizon: a slow ray's horizon would end short of every goal, and every
  goal would seem reached in ``horizon·|u|``), covered at the current speed v_i
  (eq. 19: ``s / v``) or, by default, with the current
  along-path acceleration a_i too: ``v t + ½ a t² = s``, or the stopping time
  ``v / -a`` if the hand stops first (:func:`travel_times`; a_i shrunk by its
  standard error, ``a a² / (a² + σ_a²)``, so a noisy fit says constant speed).
  Less the time elapsed since instant i, clipped to ``[0, max_time]`` (0 once the
  hand is within ``arrival_radius`` of g), that is the arrival time goal g
  implies, and ``W_e(g, t_a) = Σ_i ω_i (r_i exp(-½ (t_a - t_{a,i}(g))² / σ_e²) +
  1 - r_i)``, with W_r's evidence r_i (a noise-level speed sets no arrival
  time). Unlike eq. 19 the target depends on the particle's goal, so W_e couples t_a to
  where the hand is going. With no moving instant and the hand in a region, only
  "arrived" is known: goals within ``arrival_radius`` get the target 0
  (:func:`resting_arrival_weight`).
* **W_g, goal-directed progress** (a fourth cue; eq. 8 takes any number):
  ``W_g(g) = exp(-β (|S - H| - (|g - S| - |g - H|)))``, how much of the reach's
  displacement from its start S went toward g (:func:`progress_weight`; Dragan
  and Srinivasa's goal-inference likelihood, the goal-inference baseline's cue).

Every cue is a kernel with peak 1 made heavy-tailed by ε (eq. 9), like the paper
filter's (:mod:`~intentsim.systems.prosthesis.intent_cues`). Shapes: ``goals``
(M, 4) particles (only their first three columns are read), per-instant arrays
(L,), particle-by-instant arrays (M, L).

Item classification (eqs. 10-11 without Γ) is in :func:`item_divergences`.
"""

from __future__ import annotations

import math

import numpy as np

from intentsim.systems.prosthesis.measurement_history import TIME_QUANTUM
from intentsim.systems.prosthesis.measurement_history import _projectors as _lsq_projectors

#: Columns of a path row (see :func:`fit_path`).
PATH_COLUMNS = 23
_T, _FITTED, _FILLED = 0, 1, 2
_H = slice(3, 6)  # newest measured position
_P1, _U1 = slice(6, 9), slice(9, 12)  # line: position at t_i, velocity
_P2, _U2, _A2 = slice(12, 15), slice(15, 18), slice(18, 21)  # parabola: + acceleration
_A2_STD = 21  # standard error of each coordinate of a2, from the fit's residuals
_U1_STD = 22  # standard error of each coordinate of u1, from the line fit's residuals

#: Newton steps refining the closest approach of a 2nd-order path (from the ray's).
NEWTON_STEPS = 3


def fit_path(times, points, fit_points: int, curve_points: int = 0) -> np.ndarray:
    """Least-squares path fits of the newest instant of ``times``/``points``.

    ``times`` (n,) seconds and ``points`` (n, 3) scene-frame metres, oldest first,
    end at instant i. With n >= ``fit_points`` (T) the last T are fitted by a line
    and a parabola in τ = t - t_i. Returns a row of :data:`PATH_COLUMNS` floats
    ``[t_i, fitted, filled, H(3), p1(3), u1(3), p2(3), u2(3), a2(3), σ_a, σ_u]``: H
    the newest measurement, ``p1 + u1 τ`` the line, ``p2 + u2 τ + ½ a2 τ²`` the
    parabola (positions at τ = 0, velocities m/s, acceleration m/s²), σ_a the
    standard error of a coordinate of a2 from the fit's residuals (m/s²; 0 when
    the parabola has no spare degree of freedom) and σ_u that of a coordinate of
    u1 from the line's residuals (m/s; the noise variance pooled over the three
    coordinates, ``RSS / (3 (T - 2))``). Fewer than
    T points (or T < 3): unfitted, only t_i and H are set. Duplicate or constant
    times give zero velocity (the projectors are pseudo-inverses). ``curve_points``
    (default T) fits the parabola to more points than the line, up to as many as
    there are: its acceleration is the noisiest quantity.
    """
    row = np.zeros(PATH_COLUMNS)
    n = len(times)
    if n == 0:
        return row
    row[_T] = times[-1]
    row[_FILLED] = 1.0
    row[_H] = points[-1]
    if n < fit_points or fit_points < 3:
        return row
    tw = np.asarray(times[n - fit_points:], dtype=float)
    pw = np.asarray(points[n - fit_points:], dtype=float)
    offsets = np.rint((tw - tw[-1]) * (1.0 / TIME_QUANTUM)).astype(np.int64)
    lin_proj, quad_proj, span = _lsq_projectors(offsets)
    lin = lin_proj @ pw  # (2, 3): value and slope per unit s = τ / span
    quad = quad_proj @ pw  # (3, 3)
    if span > 0:  # residual noise of the line -> standard error of its velocity
        residual = pw - lin[0] - np.outer(offsets * (TIME_QUANTUM / span), lin[1])
        noise2 = float(np.sum(residual * residual)) / (3.0 * (fit_points - 2))
        row[_U1_STD] = math.sqrt(noise2 * float(lin_proj[1] @ lin_proj[1])) / span
    k = min(n, max(curve_points, fit_points))
    span2 = span
    if k > fit_points:
        tw = np.asarray(times[n - k:], dtype=float)
        pw = np.asarray(points[n - k:], dtype=float)
        offsets = np.rint((tw - tw[-1]) * (1.0 / TIME_QUANTUM)).astype(np.int64)
        _, quad_proj, span2 = _lsq_projectors(offsets)
        quad = quad_proj @ pw
    if k > 3:  # residual noise -> standard error of the acceleration
        s = offsets * (TIME_QUANTUM / span2) if span2 > 0 else offsets * 0.0
        fitted = quad[0] + np.outer(s, quad[1]) + np.outer(s * s, quad[2])
        noise2 = float(np.sum((pw - fitted) ** 2)) / (3.0 * (k - 3))
        row[_A2_STD] = 2.0 * math.sqrt(noise2 * float(quad_proj[2] @ quad_proj[2])) / (
            span2 * span2)
    if k > fit_points:
        ratio = span2 / span
        quad[1] /= ratio
        quad[2] /= ratio * ratio  # in units of the line's s = τ / span
    row[_FITTED] = 1.0
    row[_P1] = lin[0]
    row[_U1] = lin[1] / span
    row[_P2] = quad[0]
    row[_U2] = quad[1] / span
    row[_A2] = 2.0 * quad[2] / (span * span)
    return row


class PathSet:
    """The extrapolated paths of the moving instants of one step (per-step constants).

    ``origins``, ``velocities``, ``accelerations`` (L, 3) of the paths W_r
    extrapolates (zero accelerations: rays), ``tau_max`` (L,), ``elapsed`` (L,)
    seconds since each instant, ``mixture`` (L,) normalised λ0^i of the instants
    kept; for W_e, ``speeds`` (L,) the current speed and ``along`` (L,) the
    acceleration along the direction of motion (both from the 2nd-order fit;
    default: the velocities' norms and 0). ``metric`` (3,) scales the axes in
    which closeness is measured (W_r's anisotropic kernel: ``[1, 1/ρ, 1]``
    counts a vertical miss ρ times less); the geometry is computed in that frame,
    travel distances (W_e) along the real ray. The metric is one-sided: where the
    closest approach passes *below* the goal (scene y), the vertical miss counts in
    full. ``evidence`` (L,) in [0, 1] (default 1) is how far each instant's motion
    is resolved above the noise (:func:`moving_paths`): a cue gives instant i the
    weight ``ω_i r_i`` for its kernel and the rest of the mixture, ``Σ_i ω_i (1 -
    r_i)`` (:attr:`flat`), to a flat component; :attr:`kernel_weights` are the
    ``ω_i r_i``. Built by :func:`moving_paths`; :meth:`geometry` evaluates it
    against particles.
    """

    __slots__ = ("origins", "velocities", "accelerations", "tau_max", "elapsed", "mixture",
                 "speeds", "along", "metric", "second_order", "evidence", "kernel_weights",
                 "flat", "_below", "_below_root", "_below_y", "_uu", "_ua", "_aa", "_pu",
                 "_pa", "_pp", "_neg_inv_uu", "_um", "_pm", "_am", "_metric2", "_ray_speed",
                 "_two_along", "_speed2", "_stop", "_brakes")

    def __init__(self, origins, velocities, accelerations, tau_max, elapsed, mixture,
                 speeds=None, along=None, metric=None, evidence=None):
        self.origins = np.asarray(origins, dtype=float).reshape(-1, 3)
        self.velocities = np.asarray(velocities, dtype=float).reshape(-1, 3)
        self.accelerations = np.asarray(accelerations, dtype=float).reshape(-1, 3)
        self.tau_max = np.asarray(tau_max, dtype=float).reshape(-1)
        self.elapsed = np.asarray(elapsed, dtype=float).reshape(-1)
        self.mixture = np.asarray(mixture, dtype=float).reshape(-1)
        self.metric = np.ones(3) if metric is None else np.asarray(metric, dtype=float)
        self.second_order = bool(np.any(self.accelerations != 0.0))
        if evidence is None:
            self.evidence = np.ones(len(self.mixture))
            self.kernel_weights, self.flat = self.mixture, 0.0
        else:
            self.evidence = np.clip(np.asarray(evidence, dtype=float).reshape(-1), 0.0, 1.0)
            self.kernel_weights = self.mixture * self.evidence
            self.flat = max(0.0, 1.0 - float(self.kernel_weights.sum()))
        m = self.metric
        # a vertical miss below the goal counts in full: add back (1 - m_y²) miss², with
        # sqrt(1 - m_y²) folded into the path's y terms (fewer array operations)
        self._below = 1.0 - m[1] * m[1]
        root = math.sqrt(self._below) if self._below > 0.0 else 0.0
        self._below_root = root
        self._below_y = (root * self.origins[:, 1], root * self.velocities[:, 1],
                         0.5 * root * self.accelerations[:, 1])
        p, u, a = self.origins * m, self.velocities * m, self.accelerations * m
        ray_speed = np.sqrt(np.einsum("ij,ij->i", self.velocities, self.velocities))
        self.speeds = (ray_speed if speeds is None
                       else np.asarray(speeds, dtype=float).reshape(-1))
        self.along = (np.zeros(len(self.speeds)) if along is None
                      else np.asarray(along, dtype=float).reshape(-1))
        self._uu = np.einsum("ij,ij->i", u, u)
        self._ua = np.einsum("ij,ij->i", u, a)
        self._aa = np.einsum("ij,ij->i", a, a)
        self._pu = np.einsum("ij,ij->i", p, u)
        self._pa = np.einsum("ij,ij->i", p, a)
        self._pp = np.einsum("ij,ij->i", p, p)
        self._neg_inv_uu = -1.0 / self._uu
        # goals enter unscaled: (g m)·v = g·(m v), so the metric sits in these (3, L)
        # matrices (one product each: contiguous results, fast in-place arithmetic)
        self._um = np.ascontiguousarray((u * m).T)
        self._pm = np.ascontiguousarray((p * m).T)
        self._am = np.ascontiguousarray((a * m).T)
        self._metric2 = m * m
        # constants of travel_times, per instant
        self._ray_speed = ray_speed  # real (unscaled) speed along the ray
        self._two_along = 2.0 * self.along
        self._speed2 = self.speeds * self.speeds
        self._brakes = bool(np.any(self.along < 0.0))
        self._stop = np.full(self.along.shape, np.inf)
        np.divide(self.speeds, -self.along, out=self._stop, where=self.along < 0.0)

    def __len__(self) -> int:
        return self.origins.shape[0]

    def _closest(self, goals: np.ndarray, horizon: bool = True, free: bool = False):
        """τ* (M, L) and what the distances need: (τ*, (p-g)·u, (p-g)·a, uu + (p-g)·a,
        g, τ_free), in the metric. ``horizon`` False leaves a ray's τ* uncapped above;
        ``free`` also returns that uncapped τ* (else None; a parabola's is τ*)."""
        g = np.ascontiguousarray(goals[:, :3])
        ru = g @ self._um
        np.subtract(self._pu, ru, out=ru)  # (p - g)·u
        tau = ru * self._neg_inv_uu
        np.maximum(tau, 0.0, out=tau)
        uncapped = None
        if free and not self.second_order:
            uncapped, tau = tau, np.minimum(tau, self.tau_max)
        elif horizon or self.second_order:
            np.minimum(tau, self.tau_max, out=tau)
        ra = b = None
        if self.second_order:
            ra = g @ self._am
            np.subtract(self._pa, ra, out=ra)  # (p - g)·a
            uu, ua, aa = self._uu, self._ua, self._aa
            b = uu + ra
            for _ in range(NEWTON_STEPS):  # on f(τ)/2 = |p - g + uτ + ½aτ²|² / 2
                t2 = tau * tau
                d1 = ru + tau * b + t2 * (1.5 * ua + (0.5 * aa) * tau)
                d2 = b + tau * (3.0 * ua + (1.5 * aa) * tau)
                np.maximum(d2, 1e-12, out=d2)  # f convex near τ*; elsewhere a damped step
                d1 /= d2
                tau -= d1
                np.maximum(tau, 0.0, out=tau)
                np.minimum(tau, self.tau_max, out=tau)
        if free and uncapped is None:
            uncapped = tau
        return tau, ru, ra, b, g, uncapped

    def closest_times(self, goals: np.ndarray, horizon: bool = True) -> np.ndarray:
        """τ* (M, L): the time along each path of its closest approach to each goal.

        ``horizon`` False: a ray's τ* is not capped at ``tau_max`` (the foot of the
        perpendicular from the goal, or 0 behind the hand); a parabola's always is
        (its ``tau_max`` is where it stops advancing)."""
        return self._closest(goals, horizon)[0]

    def geometry(self, goals: np.ndarray, free: bool = False):
        """Closest approach of every path to every goal: ``(tau, dist2, range2)``, (M, L).

        ``tau`` the time along the path of the closest approach (in
        ``[0, tau_max]``), ``dist2`` its squared distance to the goal, ``range2``
        the squared distance from the path's origin to that point (both in the
        metric; a miss below the goal counts its vertical part in full). ``free``
        appends a 4th array: τ* not capped by a ray's horizon (:meth:`closest_times`
        with ``horizon=False``), what W_e's travel distance uses.
        """
        tau, ru, ra, b, g, uncapped = self._closest(goals, free=free)
        rr = g @ self._pm
        rr *= -2.0  # |p - g|² = pp - 2 g·p + gg
        rr += self._pp
        rr += ((g * g) @ self._metric2)[:, None]
        uu = self._uu
        t2 = tau * tau
        if not self.second_order:
            ru *= 2.0
            ru *= tau
            rr += ru
            range2 = t2 * uu  # >= 0
            rr += range2
            np.maximum(rr, 0.0, out=rr)
            if self._below > 0.0:
                rr += self._below_miss2(tau, t2, g)
            return (tau, rr, range2, uncapped) if free else (tau, rr, range2)
        ua, aa = self._ua, self._aa
        dist2 = rr + tau * (2.0 * ru) + t2 * (b + tau * (ua + (0.25 * aa) * tau))
        range2 = t2 * (uu + tau * (ua + (0.25 * aa) * tau))
        np.maximum(dist2, 0.0, out=dist2)
        np.maximum(range2, 0.0, out=range2)
        if self._below > 0.0:
            dist2 += self._below_miss2(tau, t2, g)
        return (tau, dist2, range2, uncapped) if free else (tau, dist2, range2)

    def _below_miss2(self, tau, t2, g):
        """``(1 - m_y²) min(0, H_y(τ) - g_y)²`` (M, L): what the symmetric metric took off
        the vertical miss of a path that passes below its goal."""
        p_y, u_y, half_a_y = self._below_y
        miss = tau * u_y
        if self.second_order:
            miss += t2 * half_a_y
        miss += p_y
        miss -= g[:, 1:2] * self._below_root
        np.minimum(miss, 0.0, out=miss)
        miss *= miss
        return miss


def closest_approach(goals, origin, velocity, acceleration=(0.0, 0.0, 0.0),
                     tau_max: float = math.inf):
    """Closest approach of one path ``p + uτ + ½aτ²`` (0 <= τ <= tau_max) to ``goals``.

    ``goals`` (M, 3); returns ``(tau, distance, range)``, each (M,): the time of the
    closest approach, the distance to the goal there, and how far along (chord)
    the path has come. A convenience wrapper of :class:`PathSet` for one path.
    """
    paths = PathSet([origin], [velocity], [acceleration], [tau_max], [0.0], [1.0])
    tau, dist2, range2 = paths.geometry(np.asarray(goals, dtype=float).reshape(-1, 3))
    return tau[:, 0], np.sqrt(dist2[:, 0]), np.sqrt(range2[:, 0])


def moving_paths(rows: np.ndarray, now: float, *, order: int, speed_threshold: float,
                 decay: float, horizon: float, shrink: bool = False,
                 metric=None, speed_noise: float | None = None) -> PathSet | None:
    """The paths of the fitted instants moving faster than θ, or None if there is none.

    ``rows`` (L, PATH_COLUMNS) newest first; ``order`` 1 (line: a ray from the
    fitted position) or 2 (parabola); ``horizon`` (s, > 0) caps how far ahead a
    path is extrapolated; a parabola is also cut where it stops advancing along
    its initial velocity. θ applies to the path's own speed. The speed and
    along-path acceleration W_e uses always come from the 2nd-order fit (the
    tangent at instant i, not the window's mean velocity); with ``shrink`` the
    acceleration a is shrunk by its standard error σ_a, ``a·a² / (a² + σ_a²)``
    (keep what the fit resolves). ``metric``: see :class:`PathSet`.

    ``speed_noise`` σ_v (m/s; None: every instant counts in full) gives each kept
    instant the evidence ``r_i = |u_i|² / (|u_i|² + 3 σ_u,i² + σ_v²)``, u_i the
    line's velocity: the share of its squared speed that is not noise, σ_u,i the
    line's standard error per coordinate (:func:`fit_path`: white noise) and σ_v a
    floor for the noise its residuals cannot show (a slowly drifting tracker error
    fits a line as well as motion does).
    """
    rows = np.asarray(rows, dtype=float).reshape(-1, PATH_COLUMNS)
    if order == 1:
        p, u = rows[:, _P1], rows[:, _U1]
        a = np.zeros_like(u)
    else:
        p, u, a = rows[:, _P2], rows[:, _U2], rows[:, _A2]
    uu = np.einsum("ij,ij->i", u, u)
    keep = (rows[:, _FITTED] > 0.5) & (uu > speed_threshold * speed_threshold)
    if not keep.any():
        return None
    mix = decay ** np.arange(rows.shape[0], dtype=float)
    ua = np.einsum("ij,ij->i", u, a)
    braking = ua < 0.0
    cap = np.full(rows.shape[0], float(horizon))
    np.minimum(cap, np.divide(uu, -ua, out=np.full_like(uu, np.inf), where=braking), out=cap)
    v2, a2 = rows[:, _U2], rows[:, _A2]
    speeds = np.sqrt(np.einsum("ij,ij->i", v2, v2))
    along = np.divide(np.einsum("ij,ij->i", v2, a2), speeds, out=np.zeros_like(speeds),
                      where=speeds > 0.0)
    if shrink:
        a_sq = along * along
        along *= np.divide(a_sq, a_sq + rows[:, _A2_STD] ** 2, out=np.zeros_like(a_sq),
                           where=a_sq > 0.0)
    mix = mix[keep]
    evidence = None
    if speed_noise is not None:
        line = rows[keep, _U1]
        signal = np.einsum("ij,ij->i", line, line)
        noise = 3.0 * rows[keep, _U1_STD] ** 2 + speed_noise * speed_noise
        evidence = np.divide(signal, signal + noise, out=np.ones_like(signal),
                             where=noise > 0.0)
    return PathSet(p[keep], u[keep], a[keep], cap[keep], now - rows[keep, _T],
                   mix / mix.sum(), speeds[keep], along[keep], metric, evidence)


def trajectory_weight(paths: PathSet, geometry, std: float, angle_std: float,
                      epsilon: float) -> np.ndarray:
    """``ε_r + W_r`` per particle (M,), from ``paths.geometry(goals)``: each instant's
    kernel weighted ``ω_i r_i``, plus the flat share (see :class:`PathSet`)."""
    dist2, range2 = geometry[1], geometry[2]
    var = range2 * (-2.0 * angle_std * angle_std)
    var -= 2.0 * std * std
    e = np.divide(dist2, var, out=var)  # -½ d² / (σ_r² + κ² R²)
    w = np.exp(e, out=e) @ paths.kernel_weights
    w += paths.flat + epsilon
    return w


def travel_times(distance: np.ndarray, speed: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Time to cover ``distance`` (M, L) m starting at ``speed`` (L,) m/s with the
    constant along-path acceleration ``along`` (L,) m/s², shape (M, L).

    ``v t + ½ a t² = s``: ``t = 2s / (v + sqrt(v² + 2as))`` (the stable root); a
    decelerating hand that stops first (``v² + 2as < 0``) arrives when it stops,
    ``t = v / -a``. With ``a = 0`` it is eq. 19's ``s / v``.
    """
    speed = np.asarray(speed, dtype=float)
    along = np.asarray(along, dtype=float)
    stop = np.full(along.shape, np.inf)
    np.divide(speed, -along, out=stop, where=along < 0.0)
    return _travel_times(np.asarray(distance, dtype=float), speed, 2.0 * along, speed * speed,
                         stop, bool(np.any(along < 0.0)))


def _travel_times(distance, speed, two_along, speed2, stop, brakes):
    disc = distance * two_along
    disc += speed2
    if brakes:
        stops = disc <= 0.0
        np.maximum(disc, 0.0, out=disc)
    root = np.sqrt(disc, out=disc)
    root += speed
    root *= 0.5
    np.maximum(root, 1e-300, out=root)  # s = 0 at v = 0: t = 0
    t = np.divide(distance, root, out=root)
    if brakes:
        t = np.where(stops, stop, t)
    return t


def arrival_targets(paths: PathSet, tau: np.ndarray, goals: np.ndarray, hand: np.ndarray,
                    arrival_radius: float, max_time: float,
                    acceleration: bool = True, hand_distance2=None) -> np.ndarray:
    """``t_{a,i}(g)`` (M, L): when path i makes its closest approach to each goal, less
    the time since instant i, in [0, max_time]; 0 for goals within ``arrival_radius``
    of the newest hand position ``hand``.

    ``tau`` (M, L) is the closest approach's time along the path
    (:meth:`PathSet.closest_times`; the filter passes a ray's uncapped by the
    horizon, ``horizon=False``). For a ray that is the distance along it over
    the ray's speed; with ``acceleration`` the same distance is covered at the
    current speed with the current along-path acceleration (:func:`travel_times`).
    A 2nd-order path's τ* already includes its acceleration. ``hand_distance2``
    (M,), if given, is ``|g - hand|²`` already computed.
    """
    if acceleration and not paths.second_order:
        t = _travel_times(tau * paths._ray_speed, paths.speeds, paths._two_along,
                          paths._speed2, paths._stop, paths._brakes)
    else:
        t = tau.copy()
    t -= paths.elapsed
    np.maximum(t, 0.0, out=t)
    np.minimum(t, max_time, out=t)
    if hand_distance2 is None:
        d = goals[:, :3] - hand
        hand_distance2 = (d * d).sum(axis=1)
    t[hand_distance2 <= arrival_radius * arrival_radius] = 0.0
    return t


def arrival_weight(paths: PathSet, targets: np.ndarray, times: np.ndarray, std: float,
                   epsilon: float) -> np.ndarray:
    """``ε_e + W_e`` per particle (M,): ``times`` (M,) the particles' t_a; each instant's
    kernel weighted ``ω_i r_i``, plus the flat share (see :class:`PathSet`)."""
    e = times[:, None] - targets
    e *= e
    e *= -0.5 / (std * std)
    w = np.exp(e, out=e) @ paths.kernel_weights
    w += paths.flat + epsilon
    return w


def resting_arrival_weight(goals: np.ndarray, hand: np.ndarray, arrival_radius: float,
                           std: float, epsilon: float) -> np.ndarray:
    """``ε_e + W_e`` per particle (M,) while no instant moves faster than θ: a goal
    within ``arrival_radius`` of the hand has been reached (target t_a = 0); about
    any other goal a hand at rest says nothing (factor 1, the kernel's peak)."""
    d = goals[:, :3] - hand
    arrived = (d * d).sum(axis=1) <= arrival_radius * arrival_radius
    t = goals[:, 3]
    w = np.where(arrived, np.exp(t * t * (-0.5 / (std * std))), 1.0)
    w += epsilon
    return w


def progress_weight(goals: np.ndarray, start: np.ndarray, hand: np.ndarray, gain: float,
                    epsilon: float, distances=None) -> np.ndarray:
    """``ε_g + W_g`` per particle (M,): how much of the reach so far went toward g.

    ``W_g(g) = exp(-β (|S - H| - (|g - S| - |g - H|)))``: S the reach's first
    measurement, H the hand now. The hand came ``|g - S| - |g - H|`` closer to g
    over a displacement ``|S - H|``, never more (triangle inequality), so W_g peaks
    at 1 for goals straight ahead of the displacement. This is Dragan and
    Srinivasa's goal likelihood exp(-β (C(S→H) + V_g(H) - V_g(S))) (IJRR 2013) with
    the straight displacement for the path length C, which is the same for every
    goal and so only sets the kernel's peak to 1 (and keeps tracker jitter, which
    inflates a measured path's length, out of it). ``distances``, if given, are
    ``(|g - S|, |g - H|)`` already computed.
    """
    if distances is None:
        g = goals[:, :3]
        distances = (np.sqrt(((g - start) ** 2).sum(axis=1)),
                     np.sqrt(((g - hand) ** 2).sum(axis=1)))
    gained = distances[0] - distances[1]
    gained -= math.sqrt(float((hand[0] - start[0]) ** 2 + (hand[1] - start[1]) ** 2
                              + (hand[2] - start[2]) ** 2))
    gained *= gain
    w = np.exp(gained, out=gained)
    w += epsilon
    return w


def proximity_weight(goals: np.ndarray, centre: np.ndarray, gain: float,
                     epsilon: float) -> np.ndarray:
    """``ε_b + W_b`` per particle (M,): ``1 / (1 + C_b |g - o_k|²)`` (eq. 18 in 3D)."""
    d = goals[:, :3] - centre
    w = np.einsum("ij,ij->i", d, d)
    w *= gain
    w += 1.0
    w = np.reciprocal(w, out=w)
    w += epsilon
    return w


def item_divergences(goals, weights, item_positions, item_std: float) -> np.ndarray:
    """``D_k ≈ KL(I_k || p̂)`` for every item (K,), in nats (eqs. 10-11 in 3D).

    ``I_k = N(o_k, σ_k² I)`` is the 3D kernel around object k; ``p̂ = Σ_m ω_m
    N(g_m, σ_k² I)`` the particle posterior smoothed by the same kernel. The KL of a
    Gaussian from a Gaussian mixture has no closed form; the variational
    approximation of Hershey and Olsen (ICASSP 2007),
    ``KL(f || Σ_m ω_m g_m) ≈ -log Σ_m ω_m exp(-KL(f || g_m))``, is exact when the
    particles coincide and here reduces to

        D_k = -log Σ_m ω_m exp(-|o_k - g_m|² / (2 σ_k²)),

    computed in log space. So ``softmax(-D)`` is each object's share of the
    kernel-weighted posterior mass, and a distant object's divergence keeps
    growing with its distance (~ d² / 2σ_k²) instead of saturating as the paper
    filter's particle-normalised KL does. Weights <= 0 or non-finite count as 0;
    all-zero weights (or non-finite goals) give +inf for every item.
    """
    g = np.asarray(goals, dtype=float)[:, :3]
    w = np.asarray(weights, dtype=float)
    o = np.asarray(item_positions, dtype=float)
    if not (w.min() > 0.0 and math.isfinite(float(w.sum()) + float(g.sum()))):
        ok = np.isfinite(w) & (w > 0.0) & np.all(np.isfinite(g), axis=1)
        if not np.any(ok):
            return np.full(o.shape[0], np.inf)
        g, w = g[ok], w[ok]
    d2 = o @ g.T  # (K, M)
    d2 *= -2.0
    d2 += np.einsum("kj,kj->k", o, o)[:, None]
    d2 += np.einsum("mj,mj->m", g, g)
    np.maximum(d2, 0.0, out=d2)
    a = d2
    a *= -0.5 / (item_std * item_std)
    a += np.log(w / w.sum())
    top = a.max(axis=1)
    a -= top[:, None]
    np.exp(a, out=a)
    return -(top + np.log(a.sum(axis=1)))
