"""The prosthesis scene: known items, the plane Γ in front of them (if any), regions R_k.

A pure core shared by every prosthesis system (no Drake here). The YAML form is
the contract of ARCHITECTURE.md::

    items:                                   # 2 to 12 items (MIN_ITEMS, MAX_ITEMS)
      - {name: item1, position: [x, y, z],   # metres, scene frame
         grasp: power, width: 0.08}          # optional (issue 15): see below
    plane: {origin: [x, y, z], normal: [x, y, z]}   # Γ; normal toward the user
    # plane: none                            # (or no `plane` key): a plane-free scene
    region_radius: 0.05

**Scenes with and without Γ.** A scene with a plane (the paper's,
``models/prosthesis_scene.yaml``) has every item on or behind Γ (the hand must
cross Γ before it reaches an item; :func:`make_scene` rejects an item on the
user's side). A *plane-free* scene (``plane: none``, ``plane: null`` or no
``plane`` key in the YAML; ``make_scene(..., plane_free=True)`` in Python) has
its items anywhere: beside, above, behind the hand's rest position.
:attr:`Scene.has_plane` tells them apart; on a plane-free scene
``plane_origin``, ``plane_normal`` and ``plane_axes`` are ``None`` and every
Γ-frame method raises the :meth:`Scene.require_plane` error, so a system that
needs Γ (the paper's particle filter) fails at construction with a clear
message instead of computing nonsense. Region tests (:meth:`Scene.region_of`)
work on both. ``to_yaml`` writes ``plane: none`` for a plane-free scene, and
``scene_from_yaml`` reads it back.

The Γ frame (the paper's frame, section 2.1) has its origin at ``plane.origin``,
``z`` along the normal (toward the user), ``x`` in the plane along the scene's x
axis projected onto Γ (the table direction), and ``y = z × x``. When Γ's normal
is the scene's +z (the default scene), the Γ frame is the scene frame shifted.

**Grasps (issue 15).** Each item may say how a hand takes it: ``grasp``, one of
:data:`GRASPS` (``power``, ``precision``, ``lateral``, ``tripod``: the grip
patterns multi-grip prosthetic hands offer), and ``width``, the object's size
across the grasp (metres: the hand's aperture when its fingers touch it). Both
are optional so that every scene written before them still loads (and every
reach dataset, which stores its scene's YAML): a missing ``grasp`` is
:data:`DEFAULT_GRASP` (``power``, the whole-hand grip of the cups and boxes the
paper's set-up assumes) and a missing ``width`` is :data:`DEFAULT_WIDTH`
(0.08 m, the ~8 cm cups/boxes of ``prosthesis_scene.yaml``). A bad value is a
:class:`SceneError` naming the item and the key. :meth:`Scene.to_yaml` writes
them; ``to_yaml(grasps=False)`` writes the geometry alone, the text written
before grasps existed (what a dataset fingerprint hashes: the HMM never sees a
grasp, so adding grasps to a scene invalidates no cached training result).

In Python, :func:`make_scene` called without a plane (and without
``plane_free=True``) keeps its documented default for backward compatibility:
the plane normal to the scene's +z axis (the scene frame's convention is that
+z points at the user) through the item nearest the user, so every item is on
or behind Γ. (The YAML reader does not apply it: no ``plane`` key in a file
means plane-free.)
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import yaml

from intentsim.systems.shared.yaml_loader import load_yaml


class SceneError(ValueError):
    """A scene description that cannot be used (malformed or degenerate)."""


#: The item index of "no item": the intent of a movement toward none of the scene's items,
#: and the ``predicted_item`` of an estimator that judges so (issue 25).
NO_ITEM = -2
#: Largest coordinate (m) of a scene's points and vectors.
MAX_COORDINATE = 100.0
#: Items closer than this (metres) are "on top of each other".
COINCIDENT_TOLERANCE = 1e-6
#: The number of items a scene may hold (issue 12: K from 2 to 12).
MIN_ITEMS = 2
MAX_ITEMS = 12
#: The YAML spellings of "no plane" besides a missing key (``plane: null`` parses as None).
_NO_PLANE_WORDS = ("none",)
#: The grip patterns an item may ask for (issue 15), in the order the hand numbers them.
GRASPS = ("power", "precision", "lateral", "tripod")
#: An item without ``grasp`` / ``width`` (a scene written before issue 15).
DEFAULT_GRASP = "power"
DEFAULT_WIDTH = 0.08  # m
#: Widths an item may have (m): thinner than a hand can sense is not an object to
#: grasp, wider than a hand opens is not one hand's.
MIN_WIDTH, MAX_WIDTH = 0.002, 0.3
_ITEM_KEYS = {"name", "position"}
_OPTIONAL_ITEM_KEYS = {"grasp", "width"}


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """Validated scene. Build with :func:`make_scene` or :func:`scene_from_yaml`.

    ``plane_origin``, ``plane_normal`` and ``plane_axes`` are ``None`` on a
    plane-free scene (:attr:`has_plane` False).
    """

    item_names: tuple[str, ...]
    item_positions: np.ndarray  # (K, 3), scene frame
    plane_origin: np.ndarray | None  # (3,); None: plane-free
    plane_normal: np.ndarray | None  # (3,), unit, toward the user; None: plane-free
    region_radius: float
    plane_axes: np.ndarray | None  # (3, 3); rows are the Γ frame's x, y, z in the scene frame
    #: Where the scene came from (a file name), for error messages; not part of the YAML.
    source: str = "<scene>"
    #: Per item, its grip pattern (one of :data:`GRASPS`); () means all :data:`DEFAULT_GRASP`.
    item_grasps: tuple[str, ...] = ()
    #: Per item, the object's width across the grasp (m), (K,); None: all DEFAULT_WIDTH.
    item_widths: np.ndarray | None = None

    def __post_init__(self):
        k = len(self.item_names)
        if not self.item_grasps:
            object.__setattr__(self, "item_grasps", (DEFAULT_GRASP,) * k)
        if self.item_widths is None:
            object.__setattr__(self, "item_widths", np.full(k, DEFAULT_WIDTH))

    @property
    def item_grasp_indices(self) -> np.ndarray:
        """Per item, the index of its grasp in :data:`GRASPS`, (K,) int."""
        return np.array([GRASPS.index(g) for g in self.item_grasps], dtype=int)

    @property
    def num_items(self) -> int:
        return len(self.item_names)

    @property
    def has_plane(self) -> bool:
        """True if the scene has a plane Γ (the paper's set-up), False if plane-free."""
        return self.plane_normal is not None

    def require_plane(self, who: str) -> None:
        """Raise ValueError (a :class:`SceneError`) unless the scene has a plane Γ.

        ``who`` names the part that needs Γ, e.g. ``"the paper's particle filter"``.
        """
        if not self.has_plane:
            raise SceneError(
                f"{who} needs a plane Γ; scene {self.source} has none (use pf3d, the "
                "plane-free particle filter, or another plane-free estimator)")

    def to_plane(self, points: np.ndarray) -> np.ndarray:
        """Scene-frame points (..., 3) expressed in the Γ frame (..., 3)."""
        self.require_plane("Scene.to_plane")
        return (np.asarray(points, dtype=float) - self.plane_origin) @ self.plane_axes.T

    def from_plane(self, points: np.ndarray) -> np.ndarray:
        """Γ-frame points (..., 3) expressed in the scene frame."""
        self.require_plane("Scene.from_plane")
        return np.asarray(points, dtype=float) @ self.plane_axes + self.plane_origin

    def direction_to_plane(self, vectors: np.ndarray) -> np.ndarray:
        """Free vectors (velocities) rotated from the scene frame to the Γ frame."""
        self.require_plane("Scene.direction_to_plane")
        return np.asarray(vectors, dtype=float) @ self.plane_axes.T

    @property
    def items_in_plane_frame(self) -> np.ndarray:
        """Item centres in the Γ frame, (K, 3)."""
        return self.to_plane(self.item_positions)

    @property
    def items_on_plane(self) -> np.ndarray:
        """Projections μ_k of the item centres onto Γ, as (K, 2) in-plane coordinates."""
        return self.items_in_plane_frame[:, :2]

    def region_of(self, point: np.ndarray) -> int:
        """Index k of the region R_k (sphere around item k) holding the scene-frame
        ``point``, else -1. Works with and without a plane."""
        if not self.has_plane:
            return _region_of(point, self._scene_centres, self.region_radius)
        return self.region_of_plane_point(self.to_plane(point))

    @functools.cached_property
    def _plane_centres(self) -> tuple[tuple[float, float, float], ...]:
        return tuple(map(tuple, self.items_in_plane_frame.tolist()))

    @functools.cached_property
    def _scene_centres(self) -> tuple[tuple[float, float, float], ...]:
        return tuple(map(tuple, self.item_positions.tolist()))

    def region_of_plane_point(self, point) -> int:
        """:meth:`region_of` for a Γ-frame point (distances do not change between the
        frames). Plain floats: the particle filter asks once per step. A non-finite
        point is in no region."""
        self.require_plane("Scene.region_of_plane_point")
        return _region_of(point, self._plane_centres, self.region_radius)

    def to_yaml(self, *, grasps: bool = True) -> str:
        """The scene as YAML text (the same contract it is read from; ``plane: none``
        for a plane-free scene). ``grasps=False`` leaves out each item's grasp and
        width: the geometry alone, as written before grasps existed."""
        plane = "none"
        if self.has_plane:
            plane = {
                "origin": [float(v) for v in self.plane_origin],
                "normal": [float(v) for v in self.plane_normal],
            }
        items = [{"name": n, "position": [float(v) for v in p]}
                 for n, p in zip(self.item_names, self.item_positions, strict=True)]
        if grasps:
            for item, grasp, width in zip(items, self.item_grasps, self.item_widths,
                                          strict=True):
                item.update(grasp=grasp, width=float(width))
        data = {
            "items": items,
            "plane": plane,
            "region_radius": float(self.region_radius),
        }
        return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def _region_of(point, centres, radius: float) -> int:
    px, py, pz = (float(v) for v in point)
    if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
        return -1
    r2 = radius**2
    for k, (cx, cy, cz) in enumerate(centres):
        if (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2 <= r2:
            return k  # regions are disjoint (make_scene checks): at most one holds it
    return -1


def _vector3(value, what: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise SceneError(f"{what} must be three numbers, got {value!r}") from e
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise SceneError(f"{what} must be three finite numbers, got {value!r}")
    if np.abs(v).max() > MAX_COORDINATE:  # squared distances of 1e300 overflow
        raise SceneError(f"{what} must lie within {MAX_COORDINATE:g} m of the origin (a scene "
                         f"is a table or a room, in metres), got {value!r}")
    return v


def _plane_axes(normal: np.ndarray) -> np.ndarray:
    z = normal
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z  # scene x projected onto Γ
    if np.linalg.norm(x) < 1e-6:  # Γ is normal to the scene's x: use its y instead
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.vstack([x, y, z])


def make_scene(
    names,
    positions,
    plane_origin=None,
    plane_normal=None,
    region_radius: float = 0.05,
    *,
    plane_free: bool = False,
    source: str = "<scene>",
    grasps=None,
    widths=None,
) -> Scene:
    """Validate and build a :class:`Scene`; raises :class:`SceneError` on bad input.

    ``grasps`` (K names from :data:`GRASPS`) and ``widths`` (K metres) default to
    :data:`DEFAULT_GRASP` and :data:`DEFAULT_WIDTH` for every item; an entry None
    takes the default too.

    ``plane_free=True`` builds a scene without Γ (then no plane argument may be
    given); without it and without a plane the documented default plane is used.
    ``source`` names the scene in later error messages (:meth:`Scene.require_plane`).
    """
    names = tuple(str(n) for n in names)
    if len(names) < MIN_ITEMS:
        raise SceneError(f"a scene needs at least {MIN_ITEMS} items, got {len(names)}")
    if len(names) > MAX_ITEMS:
        raise SceneError(f"a scene holds at most {MAX_ITEMS} items, got {len(names)}")
    if len(set(names)) != len(names):
        raise SceneError(f"item names must be unique, got {list(names)}")
    positions = np.array(
        [_vector3(p, f"position of item {n!r}") for n, p in zip(names, positions, strict=True)]
    )
    if not (isinstance(region_radius, (int, float)) and math.isfinite(region_radius)
            and region_radius > 0):
        raise SceneError(f"region_radius must be a positive number, got {region_radius!r}")
    region_radius = float(region_radius)
    item_grasps, item_widths = _grasps_and_widths(names, grasps, widths)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            d = float(np.linalg.norm(positions[i] - positions[j]))
            if d < COINCIDENT_TOLERANCE:
                raise SceneError(f"items {names[i]!r} and {names[j]!r} are on top of each other")
            if d <= 2 * region_radius:
                raise SceneError(
                    f"regions R_k of items {names[i]!r} and {names[j]!r} overlap: centres "
                    f"{d:.3f} m apart, region_radius {region_radius:.3f} m (need distance > "
                    "2 x radius; the paper's eq. 17 needs mutually exclusive regions)"
                )
    if plane_free:
        if plane_origin is not None or plane_normal is not None:
            raise SceneError("a plane-free scene takes no plane origin or normal")
        return Scene(names, positions, None, None, region_radius, None, str(source),
                     item_grasps, item_widths)
    if plane_normal is None:
        plane_normal = np.array([0.0, 0.0, 1.0])
        if plane_origin is None:
            plane_origin = positions[np.argmax(positions[:, 2])] * np.array([0.0, 0.0, 1.0])
    normal = _vector3(plane_normal, "plane normal")
    norm = float(np.linalg.norm(normal))
    if norm < 1e-9:
        raise SceneError("plane normal is zero")
    normal = normal / norm
    origin = _vector3(plane_origin if plane_origin is not None else [0, 0, 0], "plane origin")
    depth = (positions - origin) @ normal
    in_front = [n for n, d in zip(names, depth, strict=True) if d > COINCIDENT_TOLERANCE]
    if in_front:
        raise SceneError(
            f"items {in_front} are on the user's side of Γ (the hand must cross Γ before "
            "reaching them); move the plane or flip its normal"
        )
    return Scene(names, positions, origin, normal, region_radius, _plane_axes(normal),
                 str(source), item_grasps, item_widths)


def _grasps_and_widths(names, grasps, widths) -> tuple[tuple[str, ...], np.ndarray]:
    """Validated per-item grasps and widths (defaults for None); errors name the item."""
    k = len(names)
    grasps = [None] * k if grasps is None else list(grasps)
    widths = [None] * k if widths is None else list(widths)
    if len(grasps) != k or len(widths) != k:
        raise SceneError(f"need one grasp and one width per item ({k}), got {len(grasps)} "
                         f"grasps and {len(widths)} widths")
    out_grasps, out_widths = [], []
    for name, grasp, width in zip(names, grasps, widths, strict=True):
        grasp = DEFAULT_GRASP if grasp is None else grasp
        if not isinstance(grasp, str) or grasp not in GRASPS:
            raise SceneError(f"grasp of item {name!r} must be one of {', '.join(GRASPS)}; "
                             f"got {grasp!r}")
        width = DEFAULT_WIDTH if width is None else width
        if (isinstance(width, bool) or not isinstance(width, (int, float, np.floating))
                or not math.isfinite(width) or not MIN_WIDTH <= width <= MAX_WIDTH):
            raise SceneError(f"width of item {name!r} must be a number of metres in "
                             f"[{MIN_WIDTH}, {MAX_WIDTH}]; got {width!r}")
        out_grasps.append(grasp)
        out_widths.append(float(width))
    return tuple(out_grasps), np.array(out_widths)


def scene_from_dict(data, source: str = "<scene>") -> Scene:
    """Build a scene from the parsed YAML mapping; errors name ``source``."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a scene must be a mapping, got {type(data).__name__}")
    unknown = set(data) - {"items", "plane", "region_radius"}
    if unknown:
        raise SceneError(f"{source}: unknown scene keys {sorted(unknown)}")
    items = data.get("items")
    if not isinstance(items, list):
        raise SceneError(f"{source}: 'items' must be a list of {{name, position}}")
    names, positions, grasps, widths = [], [], [], []
    for i, item in enumerate(items):
        if (not isinstance(item, dict) or not _ITEM_KEYS <= set(item)
                or not set(item) <= _ITEM_KEYS | _OPTIONAL_ITEM_KEYS):
            raise SceneError(f"{source}: item {i} must have exactly the keys name and "
                             f"position (and optionally grasp and width); got {item!r}")
        names.append(item["name"])
        positions.append(item["position"])
        grasps.append(item.get("grasp"))
        widths.append(item.get("width"))
    plane = data.get("plane")
    origin = normal = None
    plane_free = plane is None or (isinstance(plane, str)
                                   and plane.strip().lower() in _NO_PLANE_WORDS)
    if not plane_free:
        if not isinstance(plane, dict) or set(plane) != {"origin", "normal"}:
            raise SceneError(f"{source}: 'plane' must have exactly the keys origin and "
                             f"normal, or be 'none' for a plane-free scene; got {plane!r}")
        origin, normal = plane["origin"], plane["normal"]
    try:
        return make_scene(names, positions, origin, normal, data.get("region_radius", 0.05),
                          plane_free=plane_free, source=source, grasps=grasps,
                          widths=widths)
    except SceneError as e:
        raise SceneError(f"{source}: {e}") from None


def scene_from_yaml(text: str, source: str = "<scene>") -> Scene:
    """Parse scene YAML text; errors name ``source``."""
    try:
        data = load_yaml(text)
    except yaml.YAMLError as e:
        one_line = " ".join(str(e).split())  # error messages are one line (the CLI's rule)
        raise SceneError(f"{source}: malformed YAML: {one_line}") from None
    return scene_from_dict(data, source)


def load_scene(path) -> Scene:
    """Read a scene YAML file."""
    with open(path) as f:
        return scene_from_yaml(f.read(), str(path))
