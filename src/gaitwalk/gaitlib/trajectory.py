"""Paths on the ground for a walker to follow, as time-sampled positions and velocities.

Ground coordinates are ``(x, z)`` in metres (Y is up), time is in seconds. A *heading* is the
direction of travel in radians: 0 walks along +Z and the heading increases toward +X, so a
direction is ``(sin h, cos h)`` (the walker's ``atan2(vx, vz)``). A character faces +Z with its
left at +X, so an increasing heading is a **left** turn.

A :class:`Trajectory` is ``T`` samples of time, position and velocity. Between samples the path is
the cubic Hermite curve through the positions with the velocities as slopes: it passes through
every sample, its derivative is the velocity at every sample, and it reproduces exactly the
piecewise-quadratic path of piecewise-linear velocities (so :meth:`Trajectory.from_velocities`
loses nothing). The synthesizer is driven one frame at a time and Euler-integrates the velocity it
is given into its *ideal position*; :meth:`Trajectory.frame_velocities` gives, for each frame, the
chord velocity ``(p(t_{k+1}) - p(t_k)) * fps`` so that integral lands on the path at every frame.

Paths can also be built from segments (:class:`Straight`, :class:`Arc`, :class:`SpeedRamp`,
:class:`Waypoints`, :class:`Stand`): :func:`layout` turns them into analytic :class:`Span` pieces (straight lines
and circular arcs with constant tangential acceleration) and :meth:`Trajectory.from_segments`
samples those exactly at a fine rate. Segment angles are in degrees (``*_deg`` names) because
they are authored by hand; everything else in the library is in radians.

Generated paths for sweeps of many walks are segment paths too: :func:`circle`, :func:`speed_ramp`
and :func:`random_walk` (arcs of random turn rate, reproducible from a seed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

SAMPLE_RATE = 240.0  # Hz: segment paths are sampled this finely (chord error under 1e-6 m)
MAX_SAMPLES = 10_000_000  # a sampled path is 5 float64 per sample: 400 MB at this limit
MAX_DURATION = 10 * 3600.0  # seconds: a segment path longer than this is a typo (8.6 M samples at 240 Hz)
MIN_SPAN_DURATION = 1e-6  # seconds: anything shorter is a typo, and would crowd the sample times
MIN_SPEED = 0.01  # m/s: the slowest speed a segment may walk at
_MIN_LEG = 1e-6  # metres: waypoint legs shorter than this are a repeated point, not a leg
MAX_STAND = 24 * 3600.0  # seconds: a stand longer than a day is a typo


def direction(heading: ArrayLike) -> Array:
    """Unit ground vectors (..., 2) of headings (...,) in radians: 0 → +Z, π/2 → +X."""
    h = np.asarray(heading, dtype=np.float64)
    return np.stack((np.sin(h), np.cos(h)), axis=-1)


def heading_of(vectors: ArrayLike) -> Array:
    """Headings (...,) in radians of ground vectors (..., 2) (x, z)."""
    v = np.asarray(vectors, dtype=np.float64)
    return np.arctan2(v[..., 0], v[..., 1])


# --- the sampled path ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled ground path: ``times`` (T,) s, ``positions`` (T, 2) and ``velocities`` (T, 2)
    as (x, z) in metres and m/s. T >= 2, times strictly increasing, every value finite; the arrays
    are stored read-only. Times need not start at 0."""

    times: Array
    positions: Array
    velocities: Array

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=np.float64)
        if times.ndim != 1 or times.shape[0] < 2:
            raise ValueError(f"times: expected a 1-D array of at least 2 samples, got shape {times.shape}")
        for name in ("times", "positions", "velocities"):
            a = np.array(getattr(self, name), dtype=np.float64)
            if name != "times" and a.shape != (times.shape[0], 2):
                raise ValueError(f"{name}: expected shape ({times.shape[0]}, 2), got {a.shape}")
            bad = np.nonzero(~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1))[0]
            if bad.size:
                raise ValueError(f"{name}: values must be finite (sample {int(bad[0])} is not)")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        steps = np.diff(self.times)
        if np.any(steps <= 0.0):
            i = int(np.nonzero(steps <= 0.0)[0][0]) + 1
            raise ValueError(f"times: must increase strictly (times[{i}] = {self.times[i]:g} after {self.times[i - 1]:g})")

    # --- constructors ------------------------------------------------------------------------------

    @classmethod
    def from_positions(cls, times: ArrayLike, positions: ArrayLike) -> Trajectory:
        """Velocities by finite differences: second-order central inside (exact for quadratic paths
        on uneven spacing), one-sided at the ends (second order from 3 samples on); nil at both
        ends of a stretch whose positions stay put (a stand), so the path comes to rest on the
        point and sets off from it, not running past it and back (the central difference there is
        half the speed, and the curve overshot by up to 0.14 m/s backwards: a standing walker
        turned round to face it)."""
        p = np.asarray(positions, dtype=np.float64)
        base = cls(np.asarray(times, dtype=np.float64), p, np.zeros(p.shape))  # validates before differencing
        edge: Literal[1, 2] = 2 if base.times.shape[0] >= 3 else 1
        velocities = np.gradient(base.positions, base.times, axis=0, edge_order=edge)
        stays = np.all(np.diff(base.positions, axis=0) == 0.0, axis=1)
        velocities[:-1][stays] = 0.0
        velocities[1:][stays] = 0.0
        return cls(base.times, base.positions, velocities)

    @classmethod
    def from_velocities(cls, times: ArrayLike, velocities: ArrayLike, start: ArrayLike = (0.0, 0.0)) -> Trajectory:
        """Positions by trapezoid integration from ``start``: the exact path of velocities that are
        linear between samples (which is also what the Hermite interpolation then gives)."""
        v = np.asarray(velocities, dtype=np.float64)
        base = cls(np.asarray(times, dtype=np.float64), np.zeros(v.shape), v)  # validates before integrating
        v = base.velocities
        steps = 0.5 * np.diff(base.times)[:, None] * (v[1:] + v[:-1])
        origin = np.asarray(start, dtype=np.float64).reshape(1, 2)
        return cls(base.times, origin + np.concatenate((np.zeros((1, 2)), np.cumsum(steps, axis=0))), v)

    @classmethod
    def from_segments(
        cls,
        segments: Sequence[Segment],
        start: ArrayLike = (0.0, 0.0),
        heading_deg: float = 0.0,
        sample_rate: float = SAMPLE_RATE,
    ) -> Trajectory:
        """The path of ``segments`` walked from ``start`` at ``heading_deg`` (0 = +Z, 90 = +X),
        sampled exactly (analytic lines and arcs) at ``sample_rate`` Hz or finer; every segment
        boundary is a sample. See :func:`layout`; raises :class:`SegmentError`."""
        return sample_spans(layout(segments, start, heading_deg), sample_rate)

    # --- queries -----------------------------------------------------------------------------------

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def start(self) -> Array:
        """The first position (2,)."""
        return self.positions[0]

    @property
    def start_heading(self) -> float:
        """Heading (radians) of the first non-zero velocity; 0 for a path that never moves."""
        moving = np.nonzero(np.linalg.norm(self.velocities, axis=1) > 1e-9)[0]
        return float(heading_of(self.velocities[moving[0]])) if moving.size else 0.0

    def positions_at(self, t: ArrayLike) -> Array:
        """Positions (..., 2) at times (...,); held at the end points outside the sampled span."""
        return self._hermite(t)[0]

    def velocities_at(self, t: ArrayLike) -> Array:
        """Velocities (..., 2) at times (...,): the exact derivative of :meth:`positions_at`
        (so zero outside the sampled span, where the position is held)."""
        return self._hermite(t)[1]

    def frame_times(self, fps: float) -> Array:
        """The F + 1 frame boundaries ``t0 + k / fps`` for k = 0..F, F = whole frames that fit."""
        if not (math.isfinite(fps) and fps > 0.0):
            raise ValueError(f"fps: expected a positive number, got {fps!r}")
        count = math.floor(self.duration * fps + 1e-6)
        return self.times[0] + np.arange(count + 1) / fps

    def frame_velocities(self, fps: float) -> Array:
        """Velocities (F, 2) to give the walker on frames k = 0..F-1 (``dt = 1 / fps``): the chord
        ``(p(t_{k+1}) - p(t_k)) * fps``, so Euler-integrating them from :attr:`start` lands on
        :meth:`positions_at` of every frame time. A last partial frame is dropped."""
        return np.diff(self.positions_at(self.frame_times(fps)), axis=0) * fps

    def _hermite(self, t: ArrayLike) -> tuple[Array, Array]:
        t = np.asarray(t, dtype=np.float64)
        times, p, v = self.times, self.positions, self.velocities
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 2)
        t0, h = times[i], times[i + 1] - times[i]
        inside = ((t >= times[0]) & (t <= times[-1]))[..., None]
        u = (np.clip(t, times[0], times[-1]) - t0) / h
        u = u[..., None]
        u2, u3 = u * u, u * u * u
        p0, p1, m0, m1 = p[i], p[i + 1], v[i] * h[..., None], v[i + 1] * h[..., None]
        pos = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
        vel = ((6 * u2 - 6 * u) * (p0 - p1) + (3 * u2 - 4 * u + 1) * m0 + (3 * u2 - 2 * u) * m1) / h[..., None]
        return pos, np.where(inside, vel, 0.0)


# --- segments ------------------------------------------------------------------------------------


class SegmentError(ValueError):
    """A segment that cannot be walked. ``field`` names the dataclass field (``None``: the whole
    segment); ``index`` is the segment's position in the list when known."""

    def __init__(self, field: str | None, problem: str, index: int | None = None) -> None:
        self.field = field
        self.problem = problem
        self.index = index
        place = ".".join(p for p in (None if index is None else f"segments[{index}]", field) if p)
        super().__init__(f"{place}: {problem}" if place else problem)


def _positive(field: str, value: float | None, optional: bool = True) -> None:
    if value is None:
        if not optional:
            raise SegmentError(field, "is required")
        return
    if not (math.isfinite(value) and value > 0.0):
        raise SegmentError(field, f"must be a positive number, got {value!r}")


def _speed(field: str, value: float | None, optional: bool = True) -> None:
    """A walking speed: positive and at least MIN_SPEED (a crawl slower than that is not a path
    one could walk, and a straight kept at it would last ages)."""
    _positive(field, value, optional)
    if value is not None and value < MIN_SPEED:
        raise SegmentError(field, f"must be at least {MIN_SPEED:g} m/s, got {value!r}")


def _one_of(a: str, va: float | None, b: str, vb: float | None) -> None:
    if (va is None) == (vb is None):
        raise SegmentError(a, f"give exactly one of {a!r} and {b!r}")


@dataclass(frozen=True, kw_only=True)
class Straight:
    """A straight line along the current heading, ``length`` metres or ``duration`` seconds long.
    ``speed`` (m/s) ``None`` keeps the speed the path is at."""

    length: float | None = None
    duration: float | None = None
    speed: float | None = None

    def __post_init__(self) -> None:
        _one_of("length", self.length, "duration", self.duration)
        _positive("length", self.length)
        _positive("duration", self.duration)
        _speed("speed", self.speed)

    def duration_at(self, speed: float) -> float:
        return self.length / speed if self.length is not None else float(self.duration)  # type: ignore[arg-type]


@dataclass(frozen=True, kw_only=True)
class Arc:
    """A circular arc turning the heading by ``angle_deg`` (> 0 turns left, the heading increases
    toward +X; < 0 turns right; beyond 360 it loops), of ``radius`` metres or at ``turn_rate_deg_s``
    degrees per second (radius = speed / rate). ``speed`` ``None`` keeps the current speed."""

    angle_deg: float
    radius: float | None = None
    turn_rate_deg_s: float | None = None
    speed: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.angle_deg) and self.angle_deg != 0.0):
            raise SegmentError("angle_deg", f"must be a non-zero number of degrees, got {self.angle_deg!r}")
        _one_of("radius", self.radius, "turn_rate_deg_s", self.turn_rate_deg_s)
        _positive("radius", self.radius)
        _positive("turn_rate_deg_s", self.turn_rate_deg_s)
        _speed("speed", self.speed)

    def radius_at(self, speed: float) -> float:
        return self.radius if self.radius is not None else speed / math.radians(self.turn_rate_deg_s)  # type: ignore[arg-type]


@dataclass(frozen=True, kw_only=True)
class SpeedRamp:
    """A straight line along the current heading while the speed changes linearly from
    ``from_speed`` (``None``: the current speed) to ``to_speed`` over ``duration`` seconds; it
    covers ``(from + to) / 2 * duration`` metres."""

    duration: float
    to_speed: float
    from_speed: float | None = None

    def __post_init__(self) -> None:
        _positive("duration", self.duration, optional=False)
        _speed("to_speed", self.to_speed, optional=False)
        _speed("from_speed", self.from_speed)

    @property
    def speed(self) -> float | None:
        """The speed it starts at (what the other segments call ``speed``)."""
        return self.from_speed


@dataclass(frozen=True, kw_only=True)
class Waypoints:
    """Straight legs from the current position through each of ``points`` ((x, z) in world
    metres) in turn, at ``speed`` (``None``: the current speed). Corners are sharp; the walker
    spreads them over its steps. A point equal to the previous one is skipped."""

    points: Sequence[Sequence[float]]
    speed: float | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
            raise SegmentError("points", f"expected a non-empty list of (x, z) points, got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise SegmentError("points", "coordinates must be finite")
        # Stored as a tuple of tuples so the frozen segment stays hashable and immutable.
        object.__setattr__(self, "points", tuple((float(x), float(z)) for x, z in pts))
        _speed("speed", self.speed)


@dataclass(frozen=True, kw_only=True)
class Stand:
    """Standing still where the path is for ``duration`` seconds (the walker stops there, stands,
    and starts again). The speed the path walked at before carries over past it."""

    duration: float

    def __post_init__(self) -> None:
        _positive("duration", self.duration, optional=False)
        if self.duration > MAX_STAND:
            raise SegmentError("duration", f"must be at most a day ({MAX_STAND:g} s), got {self.duration:g}")

    @property
    def speed(self) -> None:
        """A stand sets no walking speed."""
        return None


Segment = Straight | Arc | SpeedRamp | Waypoints | Stand


@dataclass(frozen=True)
class Span:
    """One analytic piece of a laid-out path: from ``start`` (x, z) at ``heading`` (radians) and
    ``speed`` (m/s) at time ``start_time``, for ``duration`` seconds, with constant tangential
    acceleration ``accel`` (m/s²) and signed ``curvature`` (1/m, > 0 turns left). ``segment`` is
    the index of the segment it came from (a waypoint segment gives one span per leg)."""

    segment: int
    start_time: float
    duration: float
    start: tuple[float, float]
    heading: float
    speed: float
    accel: float
    curvature: float

    def at(self, tau: ArrayLike) -> tuple[Array, Array]:
        """Positions and velocities (..., 2) at local times ``tau`` (...,) in [0, duration]."""
        tau = np.asarray(tau, dtype=np.float64)
        s = self.speed * tau + 0.5 * self.accel * tau * tau
        h = self.heading + self.curvature * s
        if self.curvature == 0.0:
            offset = s[..., None] * direction(self.heading)
        else:
            # Integral of (sin h, cos h) ds with h = h0 + k s; written with the half-angle sine so
            # it stays accurate for tiny turns.
            half = 0.5 * self.curvature * s
            chord = np.where(half == 0.0, s, np.sin(half) / np.where(half == 0.0, 1.0, half) * s)
            offset = chord[..., None] * direction(self.heading + half)
        velocity = (self.speed + self.accel * tau)[..., None] * direction(h)
        return np.asarray(self.start) + offset, velocity

    @property
    def end_time(self) -> float:
        return self.start_time + self.duration

    @property
    def end_speed(self) -> float:
        return self.speed + self.accel * self.duration

    @property
    def end_heading(self) -> float:
        return self.heading + self.curvature * self.length

    @property
    def length(self) -> float:
        return self.duration * 0.5 * (self.speed + self.end_speed)

    @property
    def end(self) -> tuple[float, float]:
        x, z = self.at(self.duration)[0]
        return float(x), float(z)


def layout(segments: Sequence[Segment], start: ArrayLike = (0.0, 0.0), heading_deg: float = 0.0) -> list[Span]:
    """Lay ``segments`` end to end from ``start`` (x, z) at ``heading_deg`` (0 = +Z, 90 = +X):
    position, heading and speed carry over from one segment to the next (only a waypoint corner or
    a segment's own ``speed`` breaks them). Raises :class:`SegmentError` naming the segment: no
    segments, a first segment without a speed, waypoints that do not move, a piece shorter than
    :data:`MIN_SPAN_DURATION` or a path longer than :data:`MAX_DURATION`."""
    if not segments:
        raise SegmentError(None, "a trajectory needs at least one segment")
    x0, z0 = (float(c) for c in np.asarray(start, dtype=np.float64).reshape(2))
    position = (x0, z0)
    if not (math.isfinite(x0) and math.isfinite(z0) and math.isfinite(heading_deg)):
        raise SegmentError(None, "start and heading must be finite")
    heading, speed, time = math.radians(heading_deg), None, 0.0
    spans: list[Span] = []
    for index, seg in enumerate(segments):
        if isinstance(seg, Stand):
            spans.append(Span(index, time, seg.duration, position, heading, 0.0, 0.0, 0.0))
            time += seg.duration
            if time > MAX_DURATION:
                raise SegmentError(None, f"the path is {time:.0f} s long; the limit is {MAX_DURATION:.0f} s", index)
            continue
        v = seg.speed if seg.speed is not None else speed
        if v is None:
            raise SegmentError("from_speed" if isinstance(seg, SpeedRamp) else "speed", "the first segment needs a speed", index)
        pieces: list[tuple[float, float, float, float]] = []  # (duration, heading, accel, curvature)
        if isinstance(seg, Straight):
            pieces.append((seg.duration_at(v), heading, 0.0, 0.0))
        elif isinstance(seg, Arc):
            radius = seg.radius_at(v)
            pieces.append((radius * math.radians(abs(seg.angle_deg)) / v, heading, 0.0, math.copysign(1.0 / radius, seg.angle_deg)))
        elif isinstance(seg, SpeedRamp):
            pieces.append((seg.duration, heading, (seg.to_speed - v) / seg.duration, 0.0))
        else:
            here = np.asarray(position)
            for point in np.asarray(seg.points):
                leg = point - here
                distance = float(np.linalg.norm(leg))
                if distance > _MIN_LEG:
                    pieces.append((distance / v, float(heading_of(leg)), 0.0, 0.0))
                    here = point
            if not pieces:
                raise SegmentError("points", f"the waypoints do not move from ({position[0]:g}, {position[1]:g})", index)
        for duration, h, accel, curvature in pieces:
            if duration < MIN_SPAN_DURATION:
                raise SegmentError(None, f"lasts only {duration:.3g} s", index)
            span = Span(index, time, duration, position, h, v, accel, curvature)
            spans.append(span)
            time, position, heading, v = span.end_time, span.end, span.end_heading, span.end_speed
        if time > MAX_DURATION:
            raise SegmentError(None, f"the path is {time:.0f} s long; the limit is {MAX_DURATION:.0f} s", index)
        speed = v
    return spans


def sample_spans(spans: Sequence[Span], sample_rate: float = SAMPLE_RATE) -> Trajectory:
    """Sample laid-out spans at ``sample_rate`` Hz or finer, each span evenly, every span boundary
    a sample. Where the velocity jumps at a boundary (a waypoint corner, a new speed) the sample
    takes the mean of both sides, as a central difference of the path would."""
    if not (math.isfinite(sample_rate) and sample_rate > 0.0):
        raise ValueError(f"sample_rate: expected a positive number, got {sample_rate!r}")
    if not spans:
        raise ValueError("spans: expected at least one span")
    count = sum(max(1, math.ceil(span.duration * sample_rate)) for span in spans)
    if count > MAX_SAMPLES:
        raise ValueError(f"sample_rate: {count} samples; the limit is {MAX_SAMPLES}")
    first_p, first_v = spans[0].at(0.0)
    times, positions, velocities = [np.array([spans[0].start_time])], [first_p[None]], [first_v[None]]
    for span in spans:
        n = max(1, math.ceil(span.duration * sample_rate - 1e-9))
        tau = span.duration * np.arange(1, n + 1) / n
        p, v = span.at(tau)
        velocities[-1][-1] = 0.5 * (velocities[-1][-1] + span.at(0.0)[1])
        times.append(span.start_time + tau)
        positions.append(p)
        velocities.append(v)
    return Trajectory(np.concatenate(times), np.concatenate(positions), np.concatenate(velocities))


# --- generated paths -----------------------------------------------------------------------------

RANDOM_WALK_PIECE_S = 1.0  # seconds: a random walk changes its turn rate this often


def circle(radius: float, speed: float, duration: float, heading_deg: float = 0.0) -> Trajectory:
    """``duration`` seconds round a circle of ``radius`` metres at ``speed`` m/s from the origin at
    ``heading_deg``; a positive radius turns left, a negative one right. Raises :class:`SegmentError`."""
    if not (math.isfinite(radius) and radius != 0.0):
        raise SegmentError("radius", f"must be a non-zero number of metres, got {radius!r}")
    _positive("speed", speed, optional=False)
    _positive("duration", duration, optional=False)
    angle = math.copysign(math.degrees(speed * duration / abs(radius)), radius)
    return Trajectory.from_segments([Arc(angle_deg=angle, radius=abs(radius), speed=speed)], heading_deg=heading_deg)


def speed_ramp(duration: float, from_speed: float, to_speed: float, heading_deg: float = 0.0) -> Trajectory:
    """A straight line from the origin along ``heading_deg`` while the speed goes linearly from
    ``from_speed`` to ``to_speed`` (m/s) over ``duration`` seconds. Raises :class:`SegmentError`."""
    return Trajectory.from_segments([SpeedRamp(duration=duration, from_speed=from_speed, to_speed=to_speed)], heading_deg=heading_deg)


def random_walk(duration: float, speed: float, seed: int, turn_deg_s: float = 20.0) -> Trajectory:
    """A wandering walk of ``duration`` seconds at ``speed`` m/s from the origin: a random heading,
    then arcs of :data:`RANDOM_WALK_PIECE_S` seconds each, turning at rates drawn from a normal
    distribution of standard deviation ``turn_deg_s`` (deg/s). The same ``seed`` gives the same
    path on every machine (numpy's PCG64). Raises :class:`SegmentError`."""
    _positive("duration", duration, optional=False)
    _positive("speed", speed, optional=False)
    if not (math.isfinite(turn_deg_s) and turn_deg_s >= 0.0):
        raise SegmentError("turn_deg_s", f"must be a number of degrees per second >= 0, got {turn_deg_s!r}")
    rng = np.random.default_rng(seed)
    heading_deg = float(rng.uniform(-180.0, 180.0))
    pieces = max(1, math.ceil(duration / RANDOM_WALK_PIECE_S - 1e-9))
    piece = duration / pieces
    segments: list[Segment] = []
    for rate in rng.normal(0.0, turn_deg_s, pieces) if turn_deg_s > 0.0 else np.zeros(pieces):
        # A rate that turns less than a millidegree is a straight piece (an arc needs an angle).
        if abs(rate * piece) < 1e-3:
            segments.append(Straight(duration=piece, speed=speed))
        else:
            segments.append(Arc(angle_deg=float(rate * piece), turn_rate_deg_s=float(abs(rate)), speed=speed))
    return Trajectory.from_segments(segments, heading_deg=heading_deg)
