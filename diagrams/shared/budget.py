"""What a run will need, estimated from its size before it starts, and the limits past
which it is refused unless asked for (``--no-limits``).

A particle filter with 10⁹ particles would die in numpy's allocator after its
diagram was built; one with 10⁷, or a teleoperation run of ``duration: 1e9``, would
simply never end. So a run's memory and time are estimated first, from the
per-unit costs below, and a run above :data:`MEMORY_LIMIT` or :data:`TIME_LIMIT`
stops before any work with the estimate and the option that allows it.

The unit costs were measured on the project's reference machine (2 cores, AMD
EPYC, 2026-12-21): a particle's peak memory with ``tracemalloc`` (320-350 bytes
for the paper's PF and 580 for pf3d, at 2·10⁴-8·10⁴ particles: both taken as
:data:`PARTICLE_BYTES`), a particle-iteration from ``intentsim bench``
(``pf_us_per_particle_iteration`` 0.20-0.25 µs; pf3d's step is 2.3 times the
PF's), and the teleoperation diagram's headless real-time factor (17x at 1 kHz:
:data:`TELEOP_SECONDS_PER_SECOND` takes 10x). They are estimates, rounded up: a
faster machine only moves the limit's meaning, never lets a run through that
would not fit in memory.
"""

from __future__ import annotations

#: Memory and wall time above which a run is refused without ``--no-limits``.
MEMORY_LIMIT = 8 * 2**30
TIME_LIMIT = 3600.0
#: Peak bytes per particle (paper PF and pf3d alike, rounded up).
PARTICLE_BYTES = 600
#: Seconds per particle and iteration of one frame's update.
PARTICLE_ITERATION_SECONDS = {"ParticleFilter": 0.25e-6, "ParticleFilter3D": 0.6e-6}
#: Wall seconds per simulated second of the teleoperation diagram (1 kHz).
TELEOP_SECONDS_PER_SECOND = 0.1


class BudgetError(ValueError):
    """A run whose estimated memory or time is above the limits."""


def _size(n: float) -> str:
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def _duration(s: float) -> str:
    return f"{s / 3600:.3g} h" if s >= 3600 else f"{s:.3g} s"


def check(what: str, *, memory: float = 0.0, seconds: float = 0.0,
          allowed: bool = False) -> None:
    """Refuse (a :class:`BudgetError`) a run of ``what`` estimated above the limits,
    unless ``allowed``."""
    if allowed or (memory <= MEMORY_LIMIT and seconds <= TIME_LIMIT):
        return
    needs = " and ".join(([_size(memory)] if memory else [])
                         + ([_duration(seconds)] if seconds else []))
    raise BudgetError(f"{what}: needs about {needs} (limits {_size(MEMORY_LIMIT)}, "
                      f"{_duration(TIME_LIMIT)}; --no-limits to run it anyway)")


def estimator_cost(config) -> tuple[float, float]:
    """(peak bytes, seconds per frame) of a scenario's estimator entry; small for every
    estimator but the particle filters, whose cost grows with their particles."""
    per_iteration = PARTICLE_ITERATION_SECONDS.get(type(config).__name__)
    if per_iteration is None:
        return 0.0, 0.0
    particles = float(config.num_particles)
    return (particles * PARTICLE_BYTES,
            particles * float(getattr(config, "iterations", 1)) * per_iteration)


def check_estimator(what: str, config, frames: float, allowed: bool = False) -> None:
    """:func:`check` for ``frames`` frames of the estimator ``config``."""
    memory, per_frame = estimator_cost(config)
    check(what, memory=memory, seconds=per_frame * frames, allowed=allowed)


def check_teleop(what: str, simulated_seconds: float, allowed: bool = False) -> None:
    """:func:`check` for ``simulated_seconds`` of the teleoperation diagram."""
    check(what, seconds=simulated_seconds * TELEOP_SECONDS_PER_SECOND, allowed=allowed)


def add_argument(parser) -> None:
    """``--no-limits``: run past the memory and time limits."""
    parser.add_argument("--no-limits", action="store_true",
                        help=f"run even when the estimate is above {_size(MEMORY_LIMIT)} or "
                             f"{_duration(TIME_LIMIT)}")
