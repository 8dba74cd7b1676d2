"""The four HMM observation feature sets of Sharif et al., section 2.4 (pure numpy).

Eq. 25 of the paper (the list of candidate feature sets) is missing from the
text; the surrounding text defines its pieces, and this module reads them as
follows (κ is the class / item, ``o^[κ]`` its position, ``z_t`` the palm):

- ``z^[κ]_t = z_t − o^[κ]``, the palm relative to item κ;
- ``z̃^[κ]_t = MovingAverage(z^[κ]_t)``, window 10 (as for the particle
  filter); the average is *causal* (the last ``min(n, W)`` valid samples, so
  the first samples average what has been seen) because the HMM runs online;
- ``Δz_t = z_t − z_{t−1}``, with ``Δz = 0`` at the first sample (there is no
  earlier one; a zero keeps one observation per tracker frame);
- ``z^[κ]_0``, the relative position at the first sample.

Feature sets (dimension D):

1. ``O(1) = z^[κ]_t`` (3)
2. ``O(2) = z̃^[κ]_t`` (3)
3. ``O(3) = [z^[κ]_t, Δz_t]`` (6) -- the paper's best
4. ``O(4) = [z^[κ]_t − z^[κ]_0, Δz_t]`` (6): displacement from the start and
   velocity, the translation-invariant set of the motion-recognition
   literature the paper contrasts with. Since ``z^[κ]_t − z^[κ]_0 = z_t − z_0``
   it is the same stream for every κ: item knowledge enters only through what
   each class model learnt (the direction and length of reaches to its item),
   which is why the paper finds it worst ("optimised for translational
   invariance, not a desirable property for this problem").

5. ``O(5)``, candidate-relative (not the paper's; issue 23): for candidate κ,
   with ``d_0 = max(‖o^[κ] − z_0‖, D_MIN)`` the scale of the reach toward it,
   ``u_0`` the unit direction from z_0 to it, ``u_t`` from z_t to it, and the
   velocity ``v_t = (z_t − z_{t−m}) / m``, ``m = min(t, 3)`` samples (0 at the
   first; a 3-frame difference, smoother than Δz):

   * progress ``1 − ‖z_t − o^[κ]‖ / d_0`` (0 at the start, 1 at the item),
   * lateral deviation ``‖w − (w·u_0) u_0‖ / d_0``, ``w = z_t − z_0``, from the
     straight line toward κ,
   * speed toward κ ``(v_t · u_t) / d_0`` and across ``‖v_t − (v_t·u_t) u_t‖ / d_0``
     (per frame, in units of the reach's length),
   * alignment ``(v_t · u_t) / max(‖v_t‖, V_MIN)``: the cosine of the angle between
     the velocity and the direction to κ (heading's cue), speed-gated: below
     ``V_MIN`` (5 cm/s at the 30 Hz tracker clock, per sample) it shrinks toward 0
     with the speed, so a hand at rest, whose velocity is tracker noise, points
     at nothing (issue 23's tuning, ``docs/hmm_tuning.md``).

   Every feature but the last is invariant to where the table is, how it is turned
   and how large the reach is (the last to place and turn; its gate is a speed), and
   each is computed the same way for every candidate: one
   model can score any candidate of any scene, so a bank of O(5) is not one
   model per item but one *shared* pair (the reach toward the target, and the
   reach as seen from a candidate that is not the target) scored once per
   candidate (:class:`~intentsim.systems.prosthesis.item_hmm_bank.CandidateHmmBank`).
   ``D_MIN`` (1 cm) only keeps a candidate at the start point finite; an item
   that close is where the hand already is. It needs a window W ≥ 4 (the
   stream's ring holds the last W positions).

Samples whose position is not finite (tracker dropouts) are skipped, not
propagated: they produce no feature row, do not enter the moving average, and
``Δz`` of the next valid sample is taken against the last valid one.

Two forms that give identical features: :func:`batch_features` over a whole
sequence (training) and :func:`stream_step` one sample at a time over a small
flat state vector (the
:class:`~intentsim.systems.prosthesis.item_hmm_classifier.ItemHmmClassifier`
keeps it in its discrete state). The item bank that scores them is
:mod:`~intentsim.systems.prosthesis.item_hmm_bank`.
"""

from __future__ import annotations

import numpy as np

#: Feature set number -> description; dimensions in :data:`FEATURE_DIMENSIONS`.
FEATURE_SETS = {
    1: "relative position z^k_t",
    2: "moving average of the relative position",
    3: "relative position and first difference [z^k_t, dz_t]",
    4: "displacement from the first sample and first difference [z_t - z_0, dz_t]",
    5: "candidate-relative: progress, lateral deviation, speed toward and across, "
       "alignment",
}
FEATURE_DIMENSIONS = {1: 3, 2: 3, 3: 6, 4: 6, 5: 5}
#: The candidate-relative feature set, whose models are shared by all items.
CANDIDATE_FEATURE_SET = 5
#: O(5)'s velocity: a difference over this many samples.
VELOCITY_SAMPLES = 3
#: O(5)'s smallest reach scale d_0 (m): keeps a candidate at the start point finite.
D_MIN = 0.01
#: O(5)'s speed gate of the alignment (m per sample: 5 cm/s at 30 Hz).
V_MIN = 0.05 / 30.0

#: The paper's moving-average window (section 3).
DEFAULT_WINDOW = 10


def check_feature_set(feature_set) -> int:
    """The feature set number as int; ValueError unless it is one of 1..5."""
    if isinstance(feature_set, (bool, np.bool_)) or feature_set not in FEATURE_SETS:
        raise ValueError(f"feature_set must be one of {sorted(FEATURE_SETS)}, got {feature_set!r}")
    return int(feature_set)


def _check_window(window, feature_set: int = 1) -> int:
    if isinstance(window, (bool, np.bool_)) or not isinstance(window, (int, np.integer)) or (
        window < 1
    ):
        raise ValueError(f"moving-average window must be an integer >= 1, got {window!r}")
    if feature_set == CANDIDATE_FEATURE_SET and window <= VELOCITY_SAMPLES:
        raise ValueError(f"feature set 5 needs a window >= {VELOCITY_SAMPLES + 1} (its "
                         f"velocity reads the last {VELOCITY_SAMPLES} samples), got {window}")
    return int(window)


def _check_items(items) -> np.ndarray:
    items = np.asarray(items, dtype=float)
    if items.ndim != 2 or items.shape[1] != 3 or items.shape[0] < 1:
        raise ValueError(f"items must be (K, 3) positions, got shape {items.shape}")
    if not np.all(np.isfinite(items)):
        raise ValueError("item positions must be finite")
    return items


def valid_rows(z) -> np.ndarray:
    """Boolean mask (T,) of the samples of z (T, 3) that carry a finite position."""
    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or z.shape[1] != 3:
        raise ValueError(f"positions must be (T, 3), got shape {z.shape}")
    return np.all(np.isfinite(z), axis=1)


def candidate_features(z, z0, v, items) -> np.ndarray:
    """O(5) (module docstring) of samples ``z`` (..., 3) with velocities ``v`` (..., 3) from
    the reach's start ``z0`` (3,), w.r.t. every item: (K, ..., 5)."""
    items = items.reshape((items.shape[0],) + (1,) * (z.ndim - 1) + (3,))
    start = items - z0  # (K, 1.., 3)
    length = np.linalg.norm(start, axis=-1, keepdims=True)
    scale = np.maximum(length, D_MIN)
    u0 = np.divide(start, length, out=np.zeros_like(start), where=length > 1e-12)
    w = z - z0
    along = np.sum(w * u0, axis=-1, keepdims=True)
    lateral = np.linalg.norm(w - along * u0, axis=-1, keepdims=True) / scale
    to_item = items - z
    distance = np.linalg.norm(to_item, axis=-1, keepdims=True)
    u = np.where(distance > 1e-12, to_item / np.maximum(distance, 1e-12), u0)
    toward = np.sum(v * u, axis=-1, keepdims=True)
    across = np.linalg.norm(v - toward * u, axis=-1, keepdims=True)
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.concatenate([1.0 - distance / scale, lateral, toward / scale, across / scale,
                           toward / np.maximum(speed, V_MIN)], axis=-1)


def _assemble(feature_set, z, z_avg, z0, dz, items) -> np.ndarray:
    """Features (K, T, D) from per-sample z, z̃, z_0 and Δz, each (T, 3)."""
    if feature_set == CANDIDATE_FEATURE_SET:
        lag = np.minimum(np.arange(len(z)), VELOCITY_SAMPLES)
        v = np.zeros_like(z)
        v[1:] = (z[1:] - z[np.arange(1, len(z)) - lag[1:]]) / lag[1:, None]
        return candidate_features(z, z0, v, items)
    rel = z[None, :, :] - items[:, None, :]
    k = items.shape[0]
    if feature_set == 1:
        return rel
    if feature_set == 2:
        return z_avg[None, :, :] - items[:, None, :]
    if feature_set == 3:
        return np.concatenate([rel, np.broadcast_to(dz, (k, *dz.shape))], axis=2)
    disp = np.broadcast_to(z - z0, (k, *z.shape))
    return np.concatenate([disp, np.broadcast_to(dz, (k, *dz.shape))], axis=2)


def batch_features(z, items, feature_set: int, window: int = DEFAULT_WINDOW) -> np.ndarray:
    """Class-relative features of a whole sequence.

    Args:
        z: palm positions (T, 3); non-finite rows are skipped.
        items: item positions (K, 3), in the same frame as z.
        feature_set: 1..5 (module docstring).
        window: moving-average window W (feature set 2; set 5 needs W >= 4).

    Returns:
        (K, T', D) float array, T' the number of valid rows: row ``[κ, t]`` is
        the observation of the t-th valid sample computed w.r.t. item κ.
    """
    feature_set = check_feature_set(feature_set)
    window = _check_window(window, feature_set)
    items = _check_items(items)
    z = np.asarray(z, dtype=float)
    z = z[valid_rows(z)]
    t = z.shape[0]
    if t == 0:
        return np.zeros((items.shape[0], 0, FEATURE_DIMENSIONS[feature_set]))
    dz = np.zeros_like(z)
    dz[1:] = z[1:] - z[:-1]
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(z, axis=0)])
    idx = np.arange(1, t + 1)
    start = np.maximum(idx - window, 0)
    z_avg = (csum[idx] - csum[start]) / (idx - start)[:, None]
    return _assemble(feature_set, z, z_avg, z[0], dz, items)


# Streaming state layout (flat float vector): [n, z_0 (3), z_prev (3), ring (W x 3)].
_N, _Z0, _ZPREV, _RING = 0, slice(1, 4), slice(4, 7), 7


def stream_state_size(window: int = DEFAULT_WINDOW) -> int:
    """Length of the flat streaming state for moving-average window W."""
    return _RING + 3 * _check_window(window)


def initial_stream_state(window: int = DEFAULT_WINDOW) -> np.ndarray:
    """Streaming state before the first sample (all zeros, count 0)."""
    return np.zeros(stream_state_size(window))


def stream_count(state) -> int:
    """Number of valid samples the stream has consumed."""
    return int(state[_N])


def stream_step(
    state, z, items, feature_set: int, window: int = DEFAULT_WINDOW
) -> tuple[np.ndarray, np.ndarray | None]:
    """Consume one sample.

    Args:
        state: flat state from :func:`initial_stream_state` or a previous step.
        z: palm position (3,).
        items, feature_set, window: as in :func:`batch_features`.

    Returns:
        ``(new_state, features)``: features (K, D) of this sample, or
        ``(state, None)`` (state unchanged) if z is not finite.
    """
    feature_set = check_feature_set(feature_set)
    window = _check_window(window, feature_set)
    items = _check_items(items)
    state = np.asarray(state, dtype=float)
    if state.shape != (stream_state_size(window),):
        raise ValueError(
            f"stream state must have shape ({stream_state_size(window)},) for window "
            f"{window}, got {state.shape}"
        )
    z = np.asarray(z, dtype=float).reshape(-1)
    if z.shape != (3,):
        raise ValueError(f"a position must have 3 components, got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        return state, None
    new = state.copy()
    n = int(state[_N])
    if n == 0:
        new[_Z0] = z
        dz = np.zeros(3)
    else:
        dz = z - state[_ZPREV]
    new[_N] = n + 1
    new[_ZPREV] = z
    ring = new[_RING:].reshape(window, 3)
    ring[n % window] = z
    filled = min(n + 1, window)
    if feature_set == CANDIDATE_FEATURE_SET:
        lag = min(n, VELOCITY_SAMPLES)
        v = (z - ring[(n - lag) % window]) / lag if lag else np.zeros(3)
        return new, candidate_features(z, new[_Z0], v, items)
    return new, _assemble_one(feature_set, z, ring, filled, new[_Z0], dz, items)


def _assemble_one(feature_set, z, ring, filled, z0, dz, items) -> np.ndarray:
    """:func:`_assemble` for one sample, (K, D): the online hot path, so no broadcasting."""
    if feature_set == 1:
        return z - items
    if feature_set == 2:
        return ring[:filled].mean(axis=0) - items
    out = np.empty((items.shape[0], 6))
    out[:, :3] = z - items if feature_set == 3 else z - z0
    out[:, 3:] = dz
    return out
