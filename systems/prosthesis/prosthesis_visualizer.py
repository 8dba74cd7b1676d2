"""ProsthesisVisualizer: the prosthesis scene and its estimate, drawn in Drake's Meshcat."""

from __future__ import annotations

import math
import re

import numpy as np
from pydrake.geometry import Box, Cylinder, MeshcatCone, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from intentsim.models import model_path
from intentsim.systems.prosthesis.scene import GRASPS, Scene
from intentsim.systems.shared import meshcat_display as md
from intentsim.systems.shared.meshcat_visualizer import MeshcatSignalVisualizer

#: Drake's world is z-up, the scene frame y-up (x along the table, z toward the user).
R_WorldScene = RotationMatrix.MakeXRotation(math.pi / 2)
#: Orientation, in the scene frame, of everything drawn "upright" (the z-up SDF models,
#: the bars): model z = scene y (up), model y = scene −z (away from the user).
R_SceneUpright = RotationMatrix.MakeXRotation(-math.pi / 2)

#: What a particle's three coordinates are: the paper filter's ``[p_x, p_y, t_a]`` on Γ
#: (drawn at its crossing point on Γ), or a goal point ``[g_x, g_y, g_z]`` in the scene
#: frame (the plane-free filter's, drawn where it is).
PARTICLE_FRAMES = ("plane", "scene")
#: Particle colour bins by local posterior mass (see :func:`meshcat_display.local_posterior_mass`):
#: < 0.1, 0.1–0.25, 0.25–0.5, 0.5–0.75, ≥ 0.75 of the belief within a region radius.
PARTICLE_MASS_EDGES = (0.1, 0.25, 0.5, 0.75)
#: viridis at 0, 1/4, 1/2, 3/4, 1: dark violet (little mass) to yellow (most of it).
PARTICLE_COLORS = (
    Rgba(0.267, 0.005, 0.329, 1.0), Rgba(0.231, 0.322, 0.546, 1.0),
    Rgba(0.128, 0.567, 0.551, 1.0), Rgba(0.370, 0.789, 0.383, 1.0),
    Rgba(0.993, 0.906, 0.144, 1.0))
PARTICLE_RADIUS = 0.004  # m
BAR_HEIGHT = 0.12  # m, probability 1
BAR_WIDTH = 0.025  # m
BAR_COLOR = Rgba(0.27, 0.51, 0.71, 1.0)  # steel blue
PREDICTED_COLOR = Rgba(1.0, 0.75, 0.0, 1.0)  # gold: the estimate
PREDICTED_DISC_COLOR = Rgba(1.0, 0.75, 0.0, 0.8)
INTENDED_COLOR = Rgba(0.10, 0.75, 0.25, 1.0)  # green: the ground truth
REGION_COLOR = Rgba(0.5, 0.5, 0.55, 0.12)
GAUGE_LENGTH = 0.4  # m, the time-to-arrive gauge at full scale
GAUGE_FRAME_COLOR = Rgba(0.2, 0.2, 0.2, 0.25)
#: Height of the table top above Drake's world origin (the floor, where Meshcat draws its
#: grid): the legs of table.sdf are this long.
TABLE_TOP_HEIGHT_W = 0.75
#: The prosthetic hand (issue 15): two fingers that open to the aperture, under the
#: true palm, and a grip marker above it, one colour per pattern (shown or hidden).
FINGER_SIZE = (0.012, 0.045, 0.012)  # m, scene x (across the aperture), y (down), z
FINGER_COLOR = Rgba(0.55, 0.55, 0.6, 1.0)
GRIP_MARKER_RADIUS = 0.012  # m
GRIP_COLORS = {"neutral": Rgba(0.6, 0.6, 0.6, 1.0), "power": Rgba(0.85, 0.2, 0.2, 1.0),
               "precision": Rgba(0.2, 0.45, 0.9, 1.0), "lateral": Rgba(0.6, 0.3, 0.8, 1.0),
               "tripod": Rgba(1.0, 0.55, 0.1, 1.0)}
#: Where the camera looks from, relative to the items' centroid, in Drake's world frame
#: (above the user's right shoulder).
CAMERA_OFFSET_W = np.array([0.18, -0.62, 0.42])


def _path_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "_"


class ProsthesisVisualizer(MeshcatSignalVisualizer):
    """Draws the prosthesis scene, the palm, a particle filter's belief (on Γ, or as a
    cloud of 3D goal points) and the estimate against the ground truth in Drake's Meshcat.

    .. pydrake_system::

        name: ProsthesisVisualizer
        input_ports:
        - true_palm
        - measured_palm
        - item_probabilities
        - predicted_item
        - intended_item
        - time_to_arrive
        - true_time_to_arrive
        - particles (when num_particles > 0)
        - particle_weights (when num_particles > 0)
        - grip (when hand)
        - aperture (when hand)

    Ports (scene frame, metres, seconds): ``true_palm`` (3), ``measured_palm``
    (3), ``item_probabilities`` (K), ``predicted_item`` (1; −1 = none),
    ``intended_item`` (1, ground truth), ``time_to_arrive`` (1; −1 = not
    estimated), ``true_time_to_arrive`` (1), and when ``num_particles`` M > 0
    ``particles`` (3M) and ``particle_weights`` (M). With ``particle_frame``
    ``"plane"`` (the paper filter) a particle is ``[p_x, p_y, t_a]``, p in Γ's
    in-plane coordinates; with ``"scene"`` (the plane-free filter) it is a goal
    point ``[g_x, g_y, g_z]`` in the scene frame. With ``hand`` (a prosthetic hand
    in the diagram) also ``grip`` (1; an index into
    :data:`~intentsim.systems.prosthesis.scene.GRASPS`, −1 none) and ``aperture``
    (1, m).

    What is drawn, below the Meshcat path ``prefix`` (default
    ``/prosthesis``; Drake's z-up world is rotated to the scene's y-up frame
    there):

    - ``table``, ``items/<name>/model``, ``gamma`` (the SDF models
      ``table.sdf``, ``prosthesis_item.sdf``, ``gamma_plane.sdf``): the table
      is stretched along x to hold the item row (and in depth to hold items
      toward the user, as a plane-free scene has them), its top under the
      lowest item's base; Γ's translucent patch covers the items' projections
      with a margin (a plane-free scene has no Γ: no ``gamma``); each item's
      region R_k is a faint sphere (``items/<name>/region``).
    - ``true_palm`` (green) and ``measured_palm`` (orange, smaller) from
      ``palm_marker.sdf``; a non-finite palm is hidden (tracker dropout).
    - ``particles/<m>``: each particle a small sphere, on Γ at
      ``scene.from_plane([p_x, p_y, 0])`` (t_a is not drawn) or at its 3D goal
      point, coloured by the posterior mass within one region radius of it
      (in the plane or in 3D; weights *and* density,
      see :func:`~intentsim.systems.shared.meshcat_display.local_posterior_mass`),
      binned by :data:`PARTICLE_MASS_EDGES` into viridis colours (violet:
      little belief, yellow: most of it). Weights are linear, any scale;
      negative/non-finite weights count as 0 and all-zero weights as uniform;
      a non-finite particle is hidden.
    - per item, ``items/<name>/bar``: a bar above the item whose height is its
      probability (``BAR_HEIGHT`` = 1, inside a faint full-height frame);
      the predicted item's bar is gold instead of blue and a gold disc lies
      under it (``items/<name>/predicted``); a green cone above the bar marks
      the ground-truth intended item (``items/<name>/intended``). NaN
      probabilities draw as 0, values are clipped to [0, 1]; an index that is
      not a valid item (−1, NaN, out of range) highlights nothing.
    - ``time_to_arrive``: a gauge along the table's front edge: the estimate
      (blue, hidden while −1) and the truth (green) as bars that shrink as the
      hand nears its item, full length at ``max_time_to_arrive`` seconds
      (longer times are clipped), with a tick every second.
    - with ``hand``, ``hand`` at the true palm: ``hand/thumb/bar`` and
      ``hand/finger/bar``, two bars below the palm ``aperture`` apart along the scene's x (a NaN
      aperture keeps the last drawn), and ``hand/grip/<pattern>``, a ball above the
      palm in the pattern's colour (:data:`GRIP_COLORS`; ``neutral`` for −1), only
      the current pattern's shown.

    Every object is created here, in the constructor, so that a recording
    started later replays; publishing only moves, scales and shows/hides
    (the skeleton of
    :class:`~intentsim.systems.shared.meshcat_visualizer.MeshcatSignalVisualizer`).
    Colours are never animated -- a recorded ``color`` does not replay
    (drake #20879) -- each colour is its own object, shown or hidden.

    Publishes with a periodic publish event every ``period`` seconds from
    ``offset`` (and on ``ForcedPublish``). At offset 0 the publish at t_k
    shows the palm at t_k with the estimate of frame k−1 (an estimator that
    updates at an offset within the frame has not run yet); a builder may
    pass an offset just after its estimator's to show each frame's own
    estimate (keep it below one recording frame). The time given to a
    Meshcat recording is the context time plus
    :data:`~intentsim.systems.shared.meshcat_display.RECORDING_TIME_EPSILON` so that
    frame k of a recording at 1/period frames per second is publish k.
    ``max_time_to_arrive`` is the gauge's full scale (s); ``prefix`` the
    Meshcat path owned (deleted and redrawn at construction); ``set_view``
    points the camera at the items and hides Meshcat's world axes.
    """

    def __init__(self, meshcat, scene: Scene, num_particles: int, period: float = 1.0 / 30.0,
                 *, max_time_to_arrive: float = 3.0, prefix: str = "/prosthesis",
                 offset: float = 0.0, set_view: bool = True, particle_frame: str = "plane",
                 hand: bool = False, no_item: bool = False):
        super().__init__(meshcat, period, offset, prefix)
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be an intentsim Scene, got {type(scene).__name__}")
        if int(num_particles) != num_particles or num_particles < 0:
            raise ValueError(f"num_particles must be a non-negative integer, got {num_particles!r}")
        if not max_time_to_arrive > 0:
            raise ValueError(f"max_time_to_arrive must be > 0, got {max_time_to_arrive!r}")
        if particle_frame not in PARTICLE_FRAMES:
            raise ValueError(f"particle_frame must be one of {PARTICLE_FRAMES}, "
                             f"got {particle_frame!r}")
        if particle_frame == "plane" and num_particles > 0 and not scene.has_plane:
            raise ValueError("particles on Γ (particle_frame 'plane') need a scene with a "
                             "plane; this scene has none (3D goal points: 'scene')")
        self._particle_frame = particle_frame
        self._scene = scene
        self._num_particles = int(num_particles)
        self._max_time_to_arrive = float(max_time_to_arrive)
        k = scene.num_items
        self._num_probabilities = k + int(no_item)  # the last entry: "no item"
        for name, size in [("true_palm", 3), ("measured_palm", 3),
                           ("item_probabilities", self._num_probabilities),
                           ("predicted_item", 1), ("intended_item", 1), ("time_to_arrive", 1),
                           ("true_time_to_arrive", 1)]:
            self.DeclareVectorInputPort(name, size)
        if self._num_particles > 0:
            self.DeclareVectorInputPort("particles", 3 * self._num_particles)
            self.DeclareVectorInputPort("particle_weights", self._num_particles)
        self._hand = bool(hand)
        if self._hand:
            self.DeclareVectorInputPort("grip", 1)
            self.DeclareVectorInputPort("aperture", 1)
        self._item_paths = self._make_item_paths()
        self._create_objects()
        if set_view:
            self._set_view(self._X_WorldScene @ scene.item_positions.mean(axis=0),
                           CAMERA_OFFSET_W)

    # -- construction -------------------------------------------------------------

    def _make_item_paths(self) -> list[str]:
        names = [_path_name(n) for n in self._scene.item_names]
        if len(set(names)) != len(names):  # names that differ only in unsafe characters
            names = [f"item{k}" for k in range(len(names))]
        return [f"{self._prefix}/items/{n}" for n in names]

    def _upright(self, p_S) -> RigidTransform:
        return RigidTransform(R_SceneUpright, np.asarray(p_S, dtype=float))

    def _create_objects(self) -> None:
        meshcat, scene, root = self._meshcat, self._scene, self._prefix
        item = md.load_sdf_links(model_path("prosthesis_item.sdf"))
        md.require_links(item, ["item"], "prosthesis_item.sdf")
        item_lo, item_hi = md.link_bounds(item["item"])  # upright: z is up
        positions = scene.item_positions
        table_top = positions[:, 1].min() + item_lo[2]  # under the lowest item's base
        self._X_WorldScene = RigidTransform(R_WorldScene, [0, 0, TABLE_TOP_HEIGHT_W - table_top])
        meshcat.Delete(root)  # a visualiser owns its subtree: no stale objects from before
        meshcat.SetTransform(root, self._X_WorldScene)
        self._create_table(table_top)
        if scene.has_plane:
            self._create_gamma()
        for k, path in enumerate(self._item_paths):
            meshcat.SetTransform(path, self._upright(positions[k]))
            md.add_link(meshcat, f"{path}/model", item["item"])
            self._create_item_marks(path, item_lo, item_hi)
        self._create_palms()
        self._create_gauge()
        self._create_particles()
        if self._hand:
            self._create_hand()

    def _create_item_marks(self, path: str, item_lo, item_hi) -> None:
        """Region sphere, prediction disc, probability bar and truth cone of one item
        (upright item frame: z up, bounds of the item model ``item_lo``/``item_hi``)."""
        meshcat = self._meshcat
        md.add_shape(meshcat, f"{path}/region", Sphere(self._scene.region_radius), REGION_COLOR)
        md.add_shape(meshcat, f"{path}/predicted",
                     Cylinder(1.6 * max(item_hi[0], item_hi[1]), 0.004), PREDICTED_DISC_COLOR,
                     [0, 0, item_lo[2] + 0.002])
        bar = f"{path}/bar"
        meshcat.SetTransform(bar, RigidTransform([0, 0, item_hi[2] + 0.015]))
        # unit-probability boxes with their base at the bar's origin; "fill" is scaled in z
        md.add_shape(meshcat, f"{bar}/frame", Box(1.3 * BAR_WIDTH, 1.3 * BAR_WIDTH, BAR_HEIGHT),
                     GAUGE_FRAME_COLOR, [0, 0, BAR_HEIGHT / 2])
        for child, color in [("box", BAR_COLOR), ("box_predicted", PREDICTED_COLOR)]:
            md.add_shape(meshcat, f"{bar}/fill/{child}", Box(BAR_WIDTH, BAR_WIDTH, BAR_HEIGHT),
                         color, [0, 0, BAR_HEIGHT / 2])
        md.add_shape(meshcat, f"{path}/intended", MeshcatCone(0.04, 0.018, 0.018),
                     INTENDED_COLOR, [0, 0, item_hi[2] + 0.03 + BAR_HEIGHT])

    def _create_table(self, top_height: float) -> None:
        table = md.load_sdf_links(model_path("table.sdf"))
        md.require_links(table, ["top"], "table.sdf")
        lo, hi = md.link_bounds(table["top"])
        positions = self._scene.item_positions
        # Stretch the table along x to hold the row with 0.25 m to spare on each side,
        # its back edge 0.15 m behind the rearmost item; in depth too if items stand
        # near the user (a plane-free scene), with 0.15 m to spare in front of them.
        width = np.ptp(positions[:, 0]) + 0.5
        sx = max(1.0, width / (hi[0] - lo[0]))
        sy = max(1.0, (np.ptp(positions[:, 2]) + 0.3) / (hi[1] - lo[1]))
        centre = np.array([positions[:, 0].mean(), top_height, positions[:, 2].min() - 0.15])
        centre[2] += sy * hi[1]  # model y (away from the user) is scene −z
        self._table_top = top_height
        self._table_front_z = centre[2] - sy * lo[1]
        self._table_left_x = centre[0] + sx * lo[0]
        X = self._upright(centre) @ table["top"].X_ModelLink
        self._meshcat.SetTransform(f"{self._prefix}/table", md.stretched(X, [sx, sy, 1.0]))
        md.add_link(self._meshcat, f"{self._prefix}/table", table["top"])

    def _create_gamma(self) -> None:
        scene, path = self._scene, f"{self._prefix}/gamma"
        gamma = md.load_sdf_links(model_path("gamma_plane.sdf"))
        md.require_links(gamma, ["patch", "normal"], "gamma_plane.sdf")
        self._meshcat.SetTransform(
            path, RigidTransform(RotationMatrix(scene.plane_axes.T), scene.plane_origin))
        mu = scene.items_on_plane
        margin = max(0.1, 2 * scene.region_radius)
        lo, hi = mu.min(axis=0) - margin, mu.max(axis=0) + margin
        patch_lo, patch_hi = md.link_bounds(gamma["patch"])
        scale = [(hi[0] - lo[0]) / (patch_hi[0] - patch_lo[0]),
                 (hi[1] - lo[1]) / (patch_hi[1] - patch_lo[1]), 1.0]
        X = RigidTransform([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
        self._meshcat.SetTransform(f"{path}/patch", md.stretched(X, scale))
        md.add_link(self._meshcat, f"{path}/patch", gamma["patch"])
        self._meshcat.SetTransform(f"{path}/normal", gamma["normal"].X_ModelLink)
        md.add_link(self._meshcat, f"{path}/normal", gamma["normal"])

    def _create_palms(self) -> None:
        palms = md.load_sdf_links(model_path("palm_marker.sdf"))
        md.require_links(palms, ["true_palm", "measured_palm"], "palm_marker.sdf")
        for name in ("true_palm", "measured_palm"):
            md.add_link(self._meshcat, f"{self._prefix}/{name}", palms[name])

    def _create_gauge(self) -> None:
        meshcat, path = self._meshcat, f"{self._prefix}/time_to_arrive"
        origin = [self._table_left_x + 0.05, self._table_top + 0.006, self._table_front_z - 0.05]
        meshcat.SetTransform(path, self._upright(origin))
        rows = [("estimate", BAR_COLOR, 0.0), ("truth", INTENDED_COLOR, 0.03)]
        for name, color, y in rows:  # the truth 3 cm behind the estimate (upright y)
            meshcat.SetTransform(f"{path}/{name}", RigidTransform([0, y, 0]))
            md.add_shape(meshcat, f"{path}/{name}/fill/box", Box(GAUGE_LENGTH, 0.018, 0.008),
                         color, [GAUGE_LENGTH / 2, 0, 0])
        md.add_shape(meshcat, f"{path}/frame", Box(GAUGE_LENGTH, 0.056, 0.002),
                     GAUGE_FRAME_COLOR, [GAUGE_LENGTH / 2, 0.015, -0.005])
        for s in range(int(math.floor(self._max_time_to_arrive)) + 1):  # a tick each second
            md.add_shape(meshcat, f"{path}/ticks/{s}", Box(0.003, 0.066, 0.004),
                         GAUGE_FRAME_COLOR,
                         [GAUGE_LENGTH * s / self._max_time_to_arrive, 0.015, -0.004])

    def _create_hand(self) -> None:
        path = f"{self._prefix}/hand"
        for name, side in (("thumb", -1.0), ("finger", 1.0)):  # moved, the bars hang below
            self._meshcat.SetTransform(f"{path}/{name}", RigidTransform([side * 0.05, 0, 0]))
            md.add_shape(self._meshcat, f"{path}/{name}/bar", Box(*FINGER_SIZE), FINGER_COLOR,
                         [0, -FINGER_SIZE[1] / 2 - 0.02, 0])
        for name, color in GRIP_COLORS.items():
            md.add_shape(self._meshcat, f"{path}/grip/{name}", Sphere(GRIP_MARKER_RADIUS),
                         color, [0, 0.05, 0])

    def _create_particles(self) -> None:
        for m in range(self._num_particles):
            for b, color in enumerate(PARTICLE_COLORS):
                self._meshcat.SetObject(f"{self._prefix}/particles/{m}/c{b}",
                                        Sphere(PARTICLE_RADIUS), color)

    # -- publishing --------------------------------------------------------------------

    def _draw(self, context, t: float) -> None:
        self._publish_palms(context, t)
        self._publish_items(context, t)
        self._publish_gauge(context, t)
        if self._num_particles > 0:
            self._publish_particles(context, t)
        if self._hand:
            self._publish_hand(context, t)

    def _publish_palms(self, context, t: float) -> None:
        for name in ("true_palm", "measured_palm"):
            p = self.GetInputPort(name).Eval(context)
            path = f"{self._prefix}/{name}"
            finite = bool(np.all(np.isfinite(p)))
            if finite:
                self._meshcat.SetTransform(path, RigidTransform(p), t)
            self._meshcat.SetProperty(path, "visible", finite, t)

    def _publish_items(self, context, t: float) -> None:
        k = self._scene.num_items
        p = md.sanitized_probabilities(self.GetInputPort("item_probabilities").Eval(context),
                                       self._num_probabilities)[:k]
        predicted = md.decode_index(self.GetInputPort("predicted_item").Eval(context), k)
        intended = md.decode_index(self.GetInputPort("intended_item").Eval(context), k)
        for i, path in enumerate(self._item_paths):
            self._meshcat.SetProperty(f"{path}/bar/fill", "scale",
                                      [1.0, 1.0, max(p[i], md.MIN_SCALE)], t)
            self._meshcat.SetProperty(f"{path}/bar/fill/box", "visible", i != predicted, t)
            self._meshcat.SetProperty(f"{path}/bar/fill/box_predicted", "visible",
                                      i == predicted, t)
            self._meshcat.SetProperty(f"{path}/predicted", "visible", i == predicted, t)
            self._meshcat.SetProperty(f"{path}/intended", "visible", i == intended, t)

    def _publish_gauge(self, context, t: float) -> None:
        for name, port in [("estimate", "time_to_arrive"), ("truth", "true_time_to_arrive")]:
            shown, fraction = md.bar_fraction(self.GetInputPort(port).Eval(context),
                                              self._max_time_to_arrive)
            path = f"{self._prefix}/time_to_arrive/{name}/fill"
            self._meshcat.SetProperty(path, "scale", [fraction, 1.0, 1.0], t)
            self._meshcat.SetProperty(path, "visible", shown, t)

    def _publish_hand(self, context, t: float) -> None:
        path = f"{self._prefix}/hand"
        palm = self.GetInputPort("true_palm").Eval(context)
        finite = bool(np.all(np.isfinite(palm)))
        if finite:
            self._meshcat.SetTransform(path, RigidTransform(palm), t)
        self._meshcat.SetProperty(path, "visible", finite, t)
        aperture = md.scalar(self.GetInputPort("aperture").Eval(context))
        if math.isfinite(aperture):
            for name, side in (("thumb", -1.0), ("finger", 1.0)):
                self._meshcat.SetTransform(f"{path}/{name}",
                                           RigidTransform([side * aperture / 2, 0, 0]), t)
        grip = md.decode_index(self.GetInputPort("grip").Eval(context), len(GRASPS))
        shown = GRASPS[grip] if grip >= 0 else "neutral"
        for name in GRIP_COLORS:
            self._meshcat.SetProperty(f"{path}/grip/{name}", "visible", name == shown, t)

    def _publish_particles(self, context, t: float) -> None:
        m = self._num_particles
        particles = np.asarray(self.GetInputPort("particles").Eval(context)).reshape(m, 3)
        weights = md.normalized_weights(self.GetInputPort("particle_weights").Eval(context))
        if self._particle_frame == "scene":  # 3D goal points, drawn where they are
            located = particles
            points = particles
        else:  # crossings of Γ, drawn on it
            located = particles[:, :2]
            points = self._scene.from_plane(np.column_stack([located, np.zeros(m)]))
        mass = md.local_posterior_mass(located, weights, self._scene.region_radius)
        bins = md.bin_index(mass, PARTICLE_MASS_EDGES)
        finite = np.all(np.isfinite(located), axis=1)
        for i in range(m):
            path = f"{self._prefix}/particles/{i}"
            if finite[i]:
                self._meshcat.SetTransform(path, RigidTransform(points[i]), t)
            shown = bins[i] if finite[i] else -1
            for b in range(len(PARTICLE_COLORS)):
                self._meshcat.SetProperty(f"{path}/c{b}", "visible", b == shown, t)
