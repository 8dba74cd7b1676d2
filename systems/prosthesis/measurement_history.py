"""What the cues of the intent particle filter see: the measurement history and its curve fits.

Sharif et al., section 2.3: the trajectory weight (eqs. 12-16) and the
time-to-arrive weight (eqs. 19-20) are built on least-squares fits of the last
T hand positions, one fit per instant ``i = t-Q, ..., t``. Those quantities
depend on the measurements only, not on a particle, so they are computed here,
once per time step, and shared by every cue of
:mod:`~intentsim.systems.prosthesis.intent_cues`:

- :class:`MeasurementHistory`: the kept (valid) measurements, the current
  time and the values of the cues' extra input ports -- what a cue's
  ``prepare`` receives;
- :func:`instant_features` (one instant: the 1st- and 2nd-order fits, the
  tangent velocity, the crossings c_1 and c_2 with Γ), :func:`curve_features`
  (the last Q+1 instants, newest first) and :class:`CurveFeatures` (their
  fields, and the regimes s_i of eq. 12);
- :func:`region_index`: the region R_k holding a hand position (eq. 17).

**Geometry in the Γ frame** of :class:`~intentsim.systems.prosthesis.scene.Scene`:
history points are Γ-frame positions, ``n̂`` is the Γ frame's z axis (toward
the user), so ``v·n̂ = v_z`` and the signed distance to Γ is ``H_z``.

**Reproducible fits.** Sample times enter a fit relative to the window's newest
sample and quantised to :data:`TIME_QUANTUM`; the least-squares projectors are
cached per quantised set of offsets, so a fit is a function of its window alone,
whatever ran before.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from intentsim.systems.prosthesis.scene import Scene

#: Regimes of eq. 12 (codes used in :class:`CurveFeatures` consumers).
OUTWARDS, PARALLEL, INWARDS, UNFITTED = 1, 0, -1, 2


#: Columns of a per-instant feature row (see :func:`instant_features`): an index for a
#: scalar, a slice for a vector. Cues that loop over :attr:`CurveFeatures.rows` index
#: with these names, so the layout is written here only.
FEATURE_COLUMNS = 15
COL_TIME = 0  # t_i
COL_POSITION = slice(1, 4)  # H_i
COL_FITTED = 4  # 1.0 when T measurements up to instant i exist
COL_VELOCITY = slice(5, 8)  # v_i
COL_LINEAR_CROSSING = slice(8, 10)  # c_{1,i}
COL_LINEAR_OK = 10
COL_QUADRATIC_CROSSING = slice(11, 13)  # c_{2,i}
COL_QUADRATIC_OK = 13
COL_FILLED = 14
#: Parts of the vectors above that the cues read on their own.
COL_PROJECTION = slice(COL_POSITION.start, COL_POSITION.start + 2)  # (H_x, H_y), eq. 16
COL_DEPTH = COL_POSITION.start + 2  # H_z: signed distance to Γ, > 0 in front of it
COL_NORMAL_VELOCITY = COL_VELOCITY.start + 2  # v_z = v_i·n̂, < 0 inwards


class CurveFeatures:
    """Per-instant curve-fit quantities of section 2.3, newest instant first.

    Row ``i`` (``i = 0 ... L-1``) is instant ``t - i`` of eq. 13, where
    ``L = min(instants, number of measurements)``. Everything is in the Γ frame.
    An instant is ``fitted`` when T measurements up to it exist; the other
    fields of an unfitted instant are zero / ``False``. Built from the rows of
    :func:`instant_features`; the array views are made on first access, and
    :attr:`rows` gives the same numbers as lists of floats for fast scalar code.
    """

    __slots__ = ("array", "_rows")

    def __init__(self, array: np.ndarray):
        self.array = np.asarray(array, dtype=float).reshape(-1, FEATURE_COLUMNS)
        self._rows = None

    @classmethod
    def from_rows(cls, rows: np.ndarray) -> CurveFeatures:
        """From feature rows (L, FEATURE_COLUMNS) as :func:`instant_features` makes them."""
        return cls(rows)

    def __len__(self) -> int:
        return self.array.shape[0]

    @property
    def rows(self) -> list:
        """The rows as lists of floats, indexed with the ``COL_*`` names of this module.

        Columns: ``[t_i, H(3), fitted, v(3), c1(2), c1_ok, c2(2), c2_ok, filled]``.
        """
        if self._rows is None:
            self._rows = self.array.tolist()
        return self._rows

    @property
    def times(self) -> np.ndarray:
        """(L,) seconds: when the hand was at ``positions[i]``."""
        return self.array[:, COL_TIME]

    @property
    def positions(self) -> np.ndarray:
        """(L, 3) H_i, the measured hand position."""
        return self.array[:, COL_POSITION]

    @property
    def fitted(self) -> np.ndarray:
        """(L,) bool: T measurements up to instant i exist."""
        return self.array[:, COL_FITTED] > 0.5

    @property
    def velocities(self) -> np.ndarray:
        """(L, 3) v_i, the derivative of the 2nd-order fit at instant i (m/s)."""
        return self.array[:, COL_VELOCITY]

    @property
    def linear_crossing(self) -> np.ndarray:
        """(L, 2) c_{1,i} on Γ."""
        return self.array[:, COL_LINEAR_CROSSING]

    @property
    def linear_ok(self) -> np.ndarray:
        """(L,) bool: the 1st-order fit meets Γ."""
        return self.array[:, COL_LINEAR_OK] > 0.5

    @property
    def quadratic_crossing(self) -> np.ndarray:
        """(L, 2) c_{2,i} on Γ."""
        return self.array[:, COL_QUADRATIC_CROSSING]

    @property
    def quadratic_ok(self) -> np.ndarray:
        """(L,) bool: the 2nd-order fit enters Γ ahead of the hand (see instant_features)."""
        return self.array[:, COL_QUADRATIC_OK] > 0.5

    def regimes(self, threshold: float) -> np.ndarray:
        """s_i of eq. 12 (OUTWARDS/PARALLEL/INWARDS; UNFITTED where no fit exists)."""
        vn = self.velocities[:, 2]
        out = np.where(vn > threshold, OUTWARDS, np.where(vn < -threshold, INWARDS, PARALLEL))
        return np.where(self.fitted, out, UNFITTED)


class MeasurementHistory:
    """What a cue sees at one time step: the kept measurements, oldest first.

    ``times`` (n,) seconds and ``points`` (n, 3) Γ-frame metres hold only *valid*
    measurements (an invalid one never enters the history), so "the last T
    points" of the paper are the last T real points. ``now`` is the time of the
    current step; ``inputs`` maps each extra input port of a cue to its value.
    Curve features are computed once per step and shared by all cues
    (:meth:`curve_features` memoises them; the filter pre-seeds the memo with
    the features it keeps in its state, so only the newest instant is ever fitted).
    """

    __slots__ = ("times", "points", "now", "inputs", "_cache")

    def __init__(self, times, points, now: float, inputs: Mapping | None = None):
        self.times = np.asarray(times, dtype=float).reshape(-1)
        self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        if self.times.shape[0] != self.points.shape[0]:
            raise ValueError(f"times ({self.times.shape[0]}) and points "
                             f"({self.points.shape[0]}) differ in length")
        self.now = float(now)
        self.inputs = dict(inputs) if inputs else {}
        self._cache: dict = {}

    @property
    def size(self) -> int:
        return self.times.shape[0]

    @property
    def newest(self) -> np.ndarray | None:
        """The newest hand position (Γ frame), or ``None`` for an empty history."""
        return self.points[-1] if self.size else None

    def region(self, scene: Scene) -> int:
        """:func:`region_index` of the newest point (memoised): k if in R_k, else -1."""
        key = ("region", id(scene))
        found = self._cache.get(key)
        if found is None:
            found = region_index(scene, self.newest)
            self._cache[key] = found
        return found

    def curve_features(self, fit_points: int, instants: int) -> CurveFeatures:
        """:func:`curve_features` of this history (memoised per argument pair)."""
        key = (fit_points, instants)
        found = self._cache.get(key)
        if found is None:
            found = curve_features(self.times, self.points, fit_points, instants)
            self._cache[key] = found
        return found

    def seed_curve_features(self, fit_points: int, instants: int, features: CurveFeatures):
        """Pre-fill the memo (the filter's cached features, equal to a fresh computation)."""
        self._cache[(fit_points, instants)] = features


def curve_features(times, points, fit_points: int, instants: int) -> CurveFeatures:
    """The per-instant features of the last ``instants`` measurements, newest first.

    Row i is :func:`instant_features` of the ``fit_points`` measurements ending
    at measurement ``n-1-i`` (unfitted when fewer exist).
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = t.shape[0]
    length = min(int(instants), n)
    rows = np.empty((length, FEATURE_COLUMNS))
    for i in range(length):
        end = n - i
        start = max(0, end - fit_points)
        rows[i] = instant_features(t[start:end], p[start:end], fit_points)
    return CurveFeatures.from_rows(rows)


#: Cache of least-squares projectors keyed by the quantised sample offsets.
_PROJECTORS: dict = {}
_PROJECTOR_CACHE_SIZE = 512
#: Sample times enter the fits quantised to this (seconds, relative to the newest
#: sample of the window), so a projector is a function of its cache key alone and
#: results never depend on what ran before.
TIME_QUANTUM = 1e-9


def _projectors(offsets: np.ndarray):
    """(linear (2, T), quadratic (3, T) least-squares projectors, span) for quantised offsets.

    Time is centred on the newest sample and scaled by the window span
    (s in [-1, 0]) so the problem is well conditioned. The projectors are
    pseudo-inverses (SVD), so duplicate or constant times (rank-deficient fits)
    give the minimum-norm solution -- zero slope for constant times -- instead
    of raising. Cached: computed once per distinct set of offsets.
    """
    key = offsets.tobytes()
    found = _PROJECTORS.get(key)
    if found is not None:
        return found
    span_us = float(-offsets[0])
    span = span_us * TIME_QUANTUM if span_us > 0 else 1.0
    s = offsets * (TIME_QUANTUM / span)
    vander = np.stack([np.ones_like(s), s, s * s], axis=1)  # (T, 3)
    quad = np.linalg.pinv(vander)
    lin = np.linalg.pinv(vander[:, :2])
    if len(_PROJECTORS) >= _PROJECTOR_CACHE_SIZE:
        _PROJECTORS.clear()
    found = (lin, quad, span)
    _PROJECTORS[key] = found
    return found


def instant_features(times, points, fit_points: int) -> np.ndarray:
    """Curve-fit features of one instant: the newest of ``times``/``points``.

    ``times`` (n,) and ``points`` (n, 3, Γ frame) end at the instant i; the
    instant is *fitted* when ``n >= fit_points`` (the last ``fit_points`` are
    used). Fit ``H(τ) = a0 + a1 τ`` and ``H(τ) = b0 + b1 τ + b2 τ²`` (each
    coordinate, τ the time relative to t_i) by least squares. Then

    - ``v_i = b1`` (the tangent at instant i, Fig. 3): the newest slope of the
      2nd-order fit, which does not lag like the 1st-order slope (the average
      velocity over the window);
    - ``c_{1,i}``: the point where the line meets Γ (``z = 0``); missing when
      the line is parallel to Γ;
    - ``c_{2,i}``: where the parabola meets Γ. It has two real roots or none
      (one when b2 = 0: then it is the line). The paper keeps "the one in the
      direction of hand velocity" and writes ``v_i·(H_i - c_{2,i}) > 0``; the
      words and Fig. 3 mean the point *ahead* of the hand, i.e.
      ``v_i·(c_{2,i} - H_i) > 0``, which is what is used. A parabola has an
      entry and an exit root, and the exit (where the fitted curve would come
      back out of Γ towards the user) can pass that test too -- for a hand
      already behind Γ it is the only one ahead, possibly metres away -- so a
      root must also be an *entry*: the curve crosses Γ moving inwards there
      (``dz/dτ < 0``), i.e. where the hand intercepts Γ. If two roots qualify,
      the one nearest in time is kept.

    Returns a row of :data:`FEATURE_COLUMNS` floats
    ``[t_i, H(3), fitted, v(3), c1(2), c1_ok, c2(2), c2_ok, 1]``. Degenerate
    input is defined behaviour, never an exception: duplicate or constant
    times give zero velocity (a stationary hand); collinear points are fine
    (b2 = 0, c2 = c1).
    """
    row = np.zeros(FEATURE_COLUMNS)
    n = len(times)
    if n == 0:
        return row
    row[COL_TIME] = times[-1]
    row[COL_POSITION] = points[-1]
    row[COL_FILLED] = 1.0
    if n < fit_points or fit_points < 3:
        return row
    tw = times[n - fit_points:]
    pw = points[n - fit_points:]
    offsets = np.rint((tw - tw[-1]) * (1.0 / TIME_QUANTUM)).astype(np.int64)
    lin_proj, quad_proj, span = _projectors(offsets)
    lin = lin_proj @ pw  # (2, 3)
    quad = quad_proj @ pw  # (3, 3)
    velocity = quad[1] / span
    row[COL_FITTED] = 1.0
    row[COL_VELOCITY] = velocity
    ok, c1 = _line_crossing(lin)
    if ok:
        row[COL_LINEAR_OK] = 1.0
        row[COL_LINEAR_CROSSING] = c1
    ok, c2 = _parabola_crossing(quad, points[-1], velocity)
    if ok:
        row[COL_QUADRATIC_OK] = 1.0
        row[COL_QUADRATIC_CROSSING] = c2
    return row


def _line_crossing(coef):
    """Where ``a0 + a1 s`` meets z = 0: (ok, (x, y))."""
    a0z, a1z = float(coef[0, 2]), float(coef[1, 2])
    if not abs(a1z) > 1e-12 * max(1.0, abs(a0z)):
        return False, (0.0, 0.0)
    s = -a0z / a1z
    return True, (float(coef[0, 0] + coef[1, 0] * s), float(coef[0, 1] + coef[1, 1] * s))


def _parabola_crossing(coef, position, velocity):
    """Where ``b0 + b1 s + b2 s²`` enters z = 0 ahead of the hand: (ok, (x, y))."""
    (x0, y0, c), (x1, y1, b), (x2, y2, a) = coef.tolist()
    hx, hy, hz = position.tolist()
    vx, vy, vz = velocity.tolist()
    tiny = 1e-12 * max(1.0, abs(c))  # coefficients at rounding level are zero
    if abs(a) <= tiny:
        a = 0.0
        if abs(b) <= tiny:
            return False, (0.0, 0.0)
    disc = b * b - 4.0 * a * c
    if not disc >= 0.0:
        return False, (0.0, 0.0)
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    roots = []
    if q != 0.0:
        roots.append(c / q)
        if a != 0.0:
            roots.append(q / a)
    elif a != 0.0:  # b = 0 and disc = 0: c = 0, the double root s = 0
        roots.append(0.0)
    best, best_s = None, math.inf
    for s in roots:
        if not math.isfinite(s):
            continue
        if b + 2.0 * a * s >= 0.0:  # an exit: the curve leaves Γ towards the user
            continue
        x = x0 + x1 * s + x2 * s * s
        y = y0 + y1 * s + y2 * s * s
        ahead = vx * (x - hx) + vy * (y - hy) - vz * hz
        if ahead > 0.0 and abs(s) < best_s:
            best, best_s = (x, y), abs(s)
    if best is None:
        return False, (0.0, 0.0)
    return True, best


def region_index(scene: Scene, point) -> int:
    """Index k of the region R_k holding the Γ-frame ``point``, else -1 (eq. 17).

    R_k is the sphere of ``scene.region_radius`` around item k's centre; the
    scene guarantees the spheres are disjoint, so at most one holds the point.
    """
    return -1 if point is None else scene.region_of_plane_point(point)
