"""Shared core of the Meshcat visualisers: SDF visuals into Meshcat, and display maths.

Two parts, both free of any LeafSystem:

- **SDF visual geometry into Meshcat.** The models in ``intentsim.models``
  (``table.sdf``, ``prosthesis_item.sdf``, ``gamma_plane.sdf``,
  ``palm_marker.sdf``, ``teleop_rail.sdf``) are parsed with Drake's own
  :class:`~pydrake.multibody.parsing.Parser` into a throw-away
  ``MultibodyPlant`` + ``SceneGraph``, and their illustration geometry
  (shape, pose in its link, diffuse colour) is copied into Meshcat once with
  ``Meshcat.SetObject``. Why this way and not a ``SceneGraph`` +
  ``MeshcatVisualizer`` in the user's diagram: what moves in these scenes
  (palms, particles, bars, the knob) is driven by signals, not by a
  multibody plant, so a plant in the diagram would only add a second
  visualiser and a geometry pipeline that does nothing per step; parsing
  with ``Parser`` still gives the SDF's exact shapes and colours (and its
  errors), without a hand-written SDF reader. Each SDF link becomes one
  Meshcat path (the frame a visualiser moves); its visuals are children of it.

- **Display maths** (pure numpy): sanitising estimator outputs into what is
  drawn, with a defined behaviour for every bad value (non-finite, out of
  range) -- a visualiser never raises on, nor draws, a NaN.

Why not colour animation: Drake's Meshcat recordings replay ``color`` and
``opacity`` properties on a path's group, where three.js finds no material
(drake issue #20879; the browser logs ``THREE.PropertyBinding`` errors). So
every colour change here is done by pre-creating one object per colour and
animating ``visible``; sizes are animated with the ``scale`` property, which
replays (``.scale`` is a property of every three.js object).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Rgba, SceneGraph, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

#: Smallest scale sent to Meshcat: a zero scale makes three.js invert a singular matrix.
MIN_SCALE = 1e-4
#: Added to the publish time given to Meshcat recordings: ``MeshcatAnimation.frame``
#: floors ``t * fps``, and ``k * (1/30) * 30`` is just below ``k`` for some k, which
#: would put two publishes into one frame and leave a frame empty.
RECORDING_TIME_EPSILON = 1e-6
#: Colour of SDF visuals that declare none (Drake's default illustration grey).
DEFAULT_RGBA = Rgba(0.9, 0.9, 0.9, 1.0)


@dataclasses.dataclass(frozen=True)
class SdfVisual:
    """One visual of an SDF link: its shape, pose in the link frame, colour."""

    name: str
    shape: object  # a pydrake.geometry.Shape
    X_LinkVisual: RigidTransform
    rgba: Rgba


@dataclasses.dataclass(frozen=True)
class SdfLink:
    """One SDF link: its pose in the model frame and its visuals."""

    name: str
    X_ModelLink: RigidTransform
    visuals: tuple[SdfVisual, ...]


def load_sdf_links(path: str | Path) -> dict[str, SdfLink]:
    """Visual geometry of every link of the model(s) in the SDF/URDF file ``path``.

    Parsed by Drake's ``Parser`` (so a malformed file raises Drake's error,
    naming the file). Link poses are the model's default poses. Cached per
    resolved path: the returned objects are shared and must not be mutated.
    """
    return _load_sdf_links(str(Path(path).resolve()))


@functools.lru_cache(maxsize=16)
def _load_sdf_links(path: str) -> dict[str, SdfLink]:
    plant = MultibodyPlant(0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    model_instances = Parser(plant).AddModels(path)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    links: dict[str, SdfLink] = {}
    for instance in model_instances:
        for body_index in plant.GetBodyIndices(instance):
            body = plant.get_body(body_index)
            visuals = []
            for geometry_id in plant.GetVisualGeometriesForBody(body):
                properties = inspector.GetIllustrationProperties(geometry_id)
                rgba = DEFAULT_RGBA
                if properties is not None and properties.HasProperty("phong", "diffuse"):
                    rgba = properties.GetProperty("phong", "diffuse")
                visuals.append(SdfVisual(
                    inspector.GetName(geometry_id).split("::")[-1],
                    inspector.GetShape(geometry_id),
                    inspector.GetPoseInFrame(geometry_id), rgba))
            links[body.name()] = SdfLink(
                body.name(), plant.EvalBodyPoseInWorld(context, body), tuple(visuals))
    return links


def _local_half_extents(shape) -> np.ndarray | None:
    if isinstance(shape, Box):
        return np.array([shape.width(), shape.depth(), shape.height()]) / 2
    if isinstance(shape, Cylinder):
        return np.array([shape.radius(), shape.radius(), shape.length() / 2])
    if isinstance(shape, Sphere):
        return np.full(3, shape.radius())
    if isinstance(shape, Ellipsoid):
        return np.array([shape.a(), shape.b(), shape.c()])
    if isinstance(shape, Capsule):
        return np.array([shape.radius(), shape.radius(), shape.length() / 2 + shape.radius()])
    return None


def link_bounds(link: SdfLink) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lo, hi) of ``link``'s primitive visuals in the link frame.

    Each visual contributes its own box's corners, posed in the link (so a
    rotated cylinder is bounded conservatively). Meshes and other shapes are
    ignored; a link with no primitive visual is a ValueError.
    """
    corners = []
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    for visual in link.visuals:
        half = _local_half_extents(visual.shape)
        if half is not None:
            corners.append((signs * half) @ visual.X_LinkVisual.rotation().matrix().T
                           + visual.X_LinkVisual.translation())
    if not corners:
        raise ValueError(f"link {link.name!r} has no primitive visual to bound")
    points = np.vstack(corners)
    return points.min(axis=0), points.max(axis=0)


def require_links(links: dict[str, SdfLink], names, source) -> None:
    """Raise ValueError naming ``source`` if any link in ``names`` is missing."""
    missing = [n for n in names if n not in links]
    if missing:
        raise ValueError(f"{source}: model has no link(s) {missing}; it has {sorted(links)}")


def add_link(meshcat, path: str, link: SdfLink, rgba: Rgba | None = None) -> None:
    """Create ``link``'s visuals below ``path`` (one child per visual, at its pose).

    ``rgba`` overrides every visual's colour (e.g. one copy per phase colour).
    The transform of ``path`` itself is the caller's: it is the link frame.
    """
    for visual in link.visuals:
        child = f"{path}/{visual.name}"
        meshcat.SetObject(child, visual.shape, rgba if rgba is not None else visual.rgba)
        meshcat.SetTransform(child, visual.X_LinkVisual)


def add_shape(meshcat, path: str, shape, rgba: Rgba, X=None) -> None:
    """``SetObject(path, shape, rgba)``, then place it at ``X`` (a RigidTransform or a
    translation; default: where its parent is)."""
    meshcat.SetObject(path, shape, rgba)
    if X is not None:
        meshcat.SetTransform(path, X if isinstance(X, RigidTransform) else RigidTransform(X))


def stretched(X: RigidTransform, scale) -> np.ndarray:
    """Homogeneous 4x4 matrix of ``X`` followed by a per-axis ``scale`` (for static
    geometry only: Meshcat recordings keep position and rotation, not a scale)."""
    matrix = X.GetAsMatrix4()
    matrix[:3, :3] = matrix[:3, :3] @ np.diag(np.asarray(scale, dtype=float))
    return matrix


def scalar(value) -> float:
    """First entry of a port value as a float (NaN if it has none)."""
    array = np.asarray(value, dtype=float).ravel()
    return float(array[0]) if array.size else math.nan


def decode_index(value, count: int) -> int:
    """An index-valued signal (e.g. ``predicted_item``) as an int in [0, count), else -1.

    Values within 1e-6 of an integer round to it; anything else -- the
    contract's −1 ("none"), NaN, out of range, not near an integer -- is −1.
    """
    value = scalar(value)
    if not math.isfinite(value):
        return -1
    index = round(value)
    if abs(value - index) > 1e-6 or not 0 <= index < count:
        return -1
    return int(index)


def bar_fraction(value, full_scale: float) -> tuple[bool, float]:
    """(shown, fraction of full length) for a non-negative quantity drawn as a bar.

    Negative values (the contracts' −1 = "not estimated") and NaN hide the
    bar; values are clipped to ``[0, full_scale]``; the fraction is at least
    :data:`MIN_SCALE` so the scale stays invertible.
    """
    if not full_scale > 0:
        raise ValueError(f"full_scale must be > 0, got {full_scale!r}")
    value = scalar(value)
    if not math.isfinite(value) or value < 0:
        return False, MIN_SCALE
    return True, max(min(value / full_scale, 1.0), MIN_SCALE)


def sanitized_probabilities(probabilities, count: int) -> np.ndarray:
    """``count`` probabilities in [0, 1] for drawing: NaN -> 0, clipped, not renormalised
    (a bar shows what the estimator said). Wrong length is a ValueError."""
    p = np.asarray(probabilities, dtype=float).ravel()
    if p.shape != (count,):
        raise ValueError(f"expected {count} probabilities, got shape {p.shape}")
    return np.clip(np.nan_to_num(p, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def normalized_weights(weights) -> np.ndarray:
    """Particle weights (M,) as a probability vector.

    Weights are linear and of any scale. Non-finite or negative entries count
    as 0; if none is left positive the weights are uniform (the defined
    fallback, also right after resampling where all are equal).
    """
    w = np.asarray(weights, dtype=float).ravel()
    if w.size == 0:
        return w
    w = np.where(np.isfinite(w) & (w > 0), w, 0.0)
    peak = w.max()
    if not peak > 0:
        return np.full(w.size, 1.0 / w.size)
    w = w / peak  # so that huge weights do not overflow the sum
    return w / w.sum()


def local_posterior_mass(points, weights, radius: float, *, block: int = 512) -> np.ndarray:
    """Posterior mass near each particle: ``m_i = Σ_j w_j [‖p_i − p_j‖ ≤ radius]``.

    ``points`` (M, D), ``weights`` (M,) normalised (see :func:`normalized_weights`).
    This is the weighted particle count in a ball (a box-kernel density
    estimate times the ball's area), so it reads the same whether the filter
    spreads belief through weights or -- after resampling, with equal
    weights -- through the particles' density. Particles with non-finite
    coordinates neither receive nor contribute mass (their m is 0).
    O(M²) in blocks of ``block`` rows: meant for the few hundred particles a
    viewer can draw.
    """
    p = np.asarray(points, dtype=float)
    w = np.asarray(weights, dtype=float).ravel()
    if p.ndim != 2 or w.shape != (p.shape[0],):
        raise ValueError(f"points must be (M, D) and weights (M,), got {p.shape} and {w.shape}")
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius!r}")
    finite = np.all(np.isfinite(p), axis=1)
    w = np.where(finite, w, 0.0)
    p = np.where(finite[:, None], p, 0.0)
    mass = np.zeros(p.shape[0])
    for start in range(0, p.shape[0], block):
        d2 = np.sum((p[start:start + block, None, :] - p[None, :, :]) ** 2, axis=-1)
        mass[start:start + block] = (d2 <= radius * radius) @ w
    return np.where(finite, mass, 0.0)


def bin_index(values, edges) -> np.ndarray:
    """Index of the bin of each value for increasing ``edges`` (len(edges)+1 bins)."""
    edges = np.asarray(edges, dtype=float)
    if edges.ndim != 1 or np.any(np.diff(edges) <= 0):
        raise ValueError(f"edges must be strictly increasing, got {edges}")
    return np.searchsorted(edges, np.asarray(values, dtype=float), side="right")
