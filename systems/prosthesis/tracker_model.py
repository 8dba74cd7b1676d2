"""Sensor models: the paper's overhead depth camera + PCL particle-filter palm
tracker, and a skeleton tracker's wrist joint (Kinect-class).

A pure core (no Drake) behind
:class:`~intentsim.systems.prosthesis.depth_hand_tracker.DepthHandTracker`.
Two presets ship (:data:`TRACKER_PRESETS`): :class:`TrackerParams` defaults
(``depth_palm``, the paper world) and :func:`skeleton_wrist_tracker`
(``skeleton_wrist``, the surround world). Each camera frame the tracker:

1. sees the true palm as it was ``latency`` ago (acquisition, RANSAC table
   removal, clustering and tracking take time; a whole number of frames);
2. moves its estimate toward it by at most ``max_speed · frame`` (a PCL
   particle tracker with a bounded search region loses, and lags behind, a hand
   faster than that; the paper had its subjects move slowly for this reason);
3. reports the estimate plus the session's calibration bias (AprilTag
   calibration, section 2.5) and measurement noise: white
   (``noise_correlation_time`` 0, the paper world) or a first-order
   Gauss–Markov process ``e_k = ρ e_{k−1} + √(1 − ρ²) σ w_k``,
   ``ρ = exp(−Δt / τ_c)``, whose stationary standard deviation is still
   ``noise_std`` and whose autocorrelation at lag ``j`` frames is ``ρ^j``, plus
   an optional white ``jitter_std`` on top;
4. drops frames in bursts (a Gilbert two-state chain: dropouts start with
   ``drop_probability`` per frame and last ``mean_dropout_frames`` on
   average). A dropped frame is flagged invalid and the position output holds
   its last valid value.

The state is a flat vector laid out by :func:`state_layout` (so that a
LeafSystem can keep it as discrete state). Noise for frame ``k`` comes from
``numpy.random.default_rng([seed, k, ...])``: a pure function of the seed and
the frame index.
"""


import dataclasses

import numpy as np

#: Highest camera rate (Hz): each frame's stages (prefilter, estimator, controller, hand,
#: visualiser) run 1-5 ms after its sample, so a frame must last longer than 5 ms.
MAX_FRAME_RATE = 150.0


@dataclasses.dataclass
class TrackerParams:
    """Tracker parameters; the defaults are a Kinect-class camera ~1 m above the table.

    - ``frame_rate`` 30 Hz: the frame rate of Kinect/RealSense-class depth cameras.
    - ``latency`` 0.066 s (2 frames): one frame of exposure/transfer plus one of
      point-cloud processing (RANSAC plane removal + clustering + particle tracking
      in PCL runs at frame rate, so its result is a frame old).
    - ``bias`` 0, ``bias_scatter`` 5 mm per axis: residual error of a tag-based
      extrinsic calibration at ~1 m; one draw per session (per seed).
    - ``noise_std`` [4, 6, 4] mm: jitter of a palm-cluster centroid from
      frame to frame; larger along y, the camera's optical axis (depth noise of
      structured-light/ToF cameras at 1 m is several mm, and the centroid of a
      partially seen hand moves with the visible part).
    - ``max_speed`` 0.6 m/s: the speed the tracker follows; slow reaches
      (peak 0.2–0.4 m/s) pass, faster ones lag.
    - ``drop_probability`` 0.02, ``mean_dropout_frames`` 2: occasional short
      losses (occlusion by the arm, the hand merging with an object's cluster).
    """

    frame_rate: float = 30.0
    latency: float = 0.066
    bias: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    bias_scatter: float = 0.005
    noise_std: list[float] = dataclasses.field(default_factory=lambda: [0.004, 0.006, 0.004])
    max_speed: float = 0.6
    drop_probability: float = 0.02
    mean_dropout_frames: float = 2.0
    #: Correlation time τ_c (s) of the ``noise_std`` part; 0: white (the paper world).
    noise_correlation_time: float = 0.0
    #: White noise (m, per axis) added on top of the correlated part; zero by default.
    jitter_std: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    @property
    def period(self) -> float:
        return 1.0 / self.frame_rate

    @property
    def latency_frames(self) -> int:
        return int(round(self.latency * self.frame_rate))

    @property
    def noise_correlation(self) -> float:
        """ρ, the frame-to-frame correlation of the ``noise_std`` part (0: white)."""
        if self.noise_correlation_time <= 0:
            return 0.0
        return float(np.exp(-self.period / self.noise_correlation_time))

    def validate(self) -> None:
        def bad(message):
            raise ValueError(f"tracker: {message}")
        if not np.isfinite(self.frame_rate) or self.frame_rate <= 0:
            bad(f"frame_rate must be > 0, got {self.frame_rate}")
        if self.frame_rate > MAX_FRAME_RATE:
            bad(f"frame_rate: {self.frame_rate:g} Hz gives frames {self.period:.3g} s apart, "
                "shorter than the 5 ms a frame's stages take after the camera sample "
                f"(prefilter to visualiser): at most {MAX_FRAME_RATE:g} Hz")
        if not 0 <= self.latency < 10:
            bad(f"latency must be in [0, 10) s, got {self.latency}")
        if len(self.bias) != 3 or len(self.noise_std) != 3 or len(self.jitter_std) != 3:
            bad("bias, noise_std and jitter_std need three values (x, y, z)")
        if not np.all(np.isfinite(self.bias)):
            bad("bias must be finite")
        if self.bias_scatter < 0 or min(self.noise_std) < 0 or min(self.jitter_std) < 0:
            bad("bias_scatter, noise_std and jitter_std must be >= 0")
        if not (np.isfinite(self.noise_correlation_time) and self.noise_correlation_time >= 0):
            bad(f"noise_correlation_time must be >= 0 s, got {self.noise_correlation_time}")
        if not self.max_speed > 0:
            bad(f"max_speed must be > 0 (use a large value for no lag), got {self.max_speed}")
        if not 0 <= self.drop_probability < 1:
            bad(f"drop_probability must be in [0, 1), got {self.drop_probability}")
        if not self.mean_dropout_frames >= 1:
            bad(f"mean_dropout_frames must be >= 1, got {self.mean_dropout_frames}")


def skeleton_wrist_tracker() -> TrackerParams:
    """A skeleton tracker's wrist joint (Kinect v2-class body tracking) seen from in
    front of the user: the surround world's tracker.

    Numbers and where they come from (what could and could not be checked):

    - ``frame_rate`` 30 Hz: the Kinect v2 body-frame rate (30 frames/s, Microsoft's
      specification); the issue's "~20–30 Hz".
    - ``latency`` 0.1 s (3 frames): exposure and transfer, the body-tracking
      inference and the SDK's joint smoothing, whose lag grows with the smoothing
      (Kinect SDK "Joint Filtering" page and M. Azimi, "Skeletal Joint Smoothing
      White Paper", Microsoft: Holt double-exponential smoothing trades jitter for
      latency). No published end-to-end figure for Kinect v2 body tracking was
      found; 0.1 s is an assumption of that order.
    - ``noise_std`` 1 cm per axis (1.25 cm along z, toward the camera: depth is
      the noisiest axis of a time-of-flight camera) with
      ``noise_correlation_time`` 2 s, plus ``jitter_std`` 0.5 mm white. Together
      with the session offset below, the wrist joint is off the true joint centre
      by ~1.5 cm per axis, the issue's Kinect-class 1–2 cm (Wang, Kurillo, Ofli and
      Bajcsy, "Evaluation of pose tracking accuracy in the first and second
      generations of Microsoft Kinect", ICHI 2015, compare Kinect 2 joints with
      motion capture; their per-joint figures could not be read here, so the
      level is the issue's, not theirs). The error is temporally correlated,
      not white: the skeleton is re-fitted each frame to a body whose pose
      changes over the reach, so its offset from the true joint is a function
      of the arm's pose, and the SDK then smooths the joints (the Holt filter
      above) — both make the error drift over a movement rather than jump
      frame to frame. A first-order Gauss–Markov process is the simplest model
      with a stated correlation time. **The correlation time (2 s) and the
      jitter (0.5 mm) are not published measurements**: no figure for them was
      found; they were chosen so that the measured reach paths of the surround
      world come out ~1.15–1.19 times their chord, the figure the issue reports
      for skeleton-tracker recordings of table-top reaches (with 0.5 s they come
      out ~1.4, with white noise of the same level ~3.4).
    - ``bias_scatter`` 1 cm per axis and session: the wrist joint of a fitted
      skeleton sits off the anatomical wrist by a body-shape-dependent amount
      (assumption).
    - ``max_speed`` 3 m/s: a per-frame skeleton fit has no bounded search window
      (unlike the paper's PCL particle tracker); 3 m/s is above any table-top reach.
    - ``drop_probability`` 0.015, ``mean_dropout_frames`` 3 (4.3 % of frames lost
      in bursts of ~0.1 s): the wrist is occasionally "not tracked" when the hand
      or an object occludes it (the SDK reports a per-joint tracking state); the
      rate is an assumption.
    """
    return TrackerParams(
        frame_rate=30.0,
        latency=0.1,
        bias=[0.0, 0.0, 0.0],
        bias_scatter=0.01,
        noise_std=[0.010, 0.010, 0.0125],
        max_speed=3.0,
        drop_probability=0.015,
        mean_dropout_frames=3.0,
        noise_correlation_time=2.0,
        jitter_std=[0.0005, 0.0005, 0.0005],
    )


#: Shipped tracker presets by name.
TRACKER_PRESETS = {"depth_palm": TrackerParams, "skeleton_wrist": skeleton_wrist_tracker}


@dataclasses.dataclass(frozen=True)
class StateLayout:
    output: slice  # last reported position (3)
    valid: int  # 1 if this frame's report is a fresh measurement
    tracked: slice  # the tracker's internal estimate (3)
    dropout: int  # 1 while in a dropout burst
    bias: slice  # this session's calibration bias (3)
    frame: int  # frames processed so far
    started: int  # 1 once the tracker has locked on (first finite hand position)
    history: slice  # true positions of the last latency_frames + 1 frames, newest last
    size: int
    noise: slice  # the correlated noise's current value (3), after the history


def state_layout(params: TrackerParams) -> StateLayout:
    n_hist = 3 * (params.latency_frames + 1)
    end = 13 + n_hist
    return StateLayout(slice(0, 3), 3, slice(4, 7), 7, slice(8, 11), 11, 12,
                       slice(13, end), end + 3, slice(end, end + 3))


def initial_state(params: TrackerParams, session: int) -> np.ndarray:
    """State before the first frame: nothing measured yet (invalid), bias drawn.

    The calibration bias is drawn from ``session`` (one calibration per session, e.g.
    per subject), the per-frame noise later from the tracker's seed.
    """
    layout = state_layout(params)
    state = np.zeros(layout.size)
    rng = np.random.default_rng([session, 0xB1A5])
    state[layout.bias] = np.asarray(params.bias) + rng.normal(0.0, params.bias_scatter, 3)
    return state


def step(state: np.ndarray, true_position: np.ndarray, seed: int,
         params: TrackerParams) -> np.ndarray:
    """Process one camera frame; returns the new state (the input is not modified)."""
    layout = state_layout(params)
    new = state.copy()
    k = int(state[layout.frame])
    new[layout.frame] = k + 1
    true_position = np.asarray(true_position, dtype=float)
    if true_position.shape != (3,) or not np.all(np.isfinite(true_position)):
        new[layout.valid] = 0.0  # nothing to see this frame: hold the last output
        return new
    started = state[layout.started] > 0.5
    new[layout.started] = 1.0
    history = new[layout.history].reshape(-1, 3)
    if not started:
        history[:] = true_position  # before the first frame, the hand was where it is now
    else:
        history[:-1] = history[1:]
        history[-1] = true_position
    new[layout.history] = history.ravel()
    seen = history[0]  # `latency` ago

    if not started:
        tracked = seen.copy()  # tracker initialised on the first cluster
    else:
        tracked = state[layout.tracked]
        gap = seen - tracked
        distance = float(np.linalg.norm(gap))
        reach = params.max_speed * params.period
        tracked = seen.copy() if distance <= reach else tracked + gap * (reach / distance)
    new[layout.tracked] = tracked

    rng = np.random.default_rng([seed, k, 0x7AC])
    noise = rng.normal(0.0, 1.0, 3) * np.asarray(params.noise_std)
    u = rng.random()
    rho = params.noise_correlation
    if rho > 0:  # Gauss-Markov; started from its stationary law on the first frame
        if started:
            noise = rho * state[layout.noise] + np.sqrt(1.0 - rho * rho) * noise
        new[layout.noise] = noise
    if any(params.jitter_std):  # drawn after u: the white-noise world's draws are unchanged
        noise = noise + rng.normal(0.0, 1.0, 3) * np.asarray(params.jitter_std)
    in_dropout = state[layout.dropout] > 0.5
    if in_dropout:
        in_dropout = u >= 1.0 / params.mean_dropout_frames  # burst goes on
    else:
        in_dropout = u < params.drop_probability
    new[layout.dropout] = float(in_dropout)
    if in_dropout:
        new[layout.valid] = 0.0  # hold the last valid output
    else:
        new[layout.output] = tracked + new[layout.bias] + noise
        new[layout.valid] = 1.0
    return new
