"""Trajectories: the sampled path type, segment layout, and the CSV / YAML / JSON trajectory files.

Oracles: closed-form geometry (arc centres rotated with scipy's Rotation about +Y, ramp distance
(v0 + v1) / 2 · T, leg lengths), Euler integration of the frame velocities, and hand-written files
with known bad lines.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gaitwalk.gaitlib.trajectory import (
    Arc,
    Segment,
    SegmentError,
    SpeedRamp,
    Straight,
    Trajectory,
    Waypoints,
    circle,
    direction,
    heading_of,
    layout,
    random_walk,
    speed_ramp,
)
from gaitwalk.io import trajectory_file
from gaitwalk.io.errors import InputError
from gaitwalk.io.trajectory_file import load_trajectory, parse_trajectory

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "configs" / "trajectories"


def euler_path(trajectory: Trajectory, fps: float) -> np.ndarray:
    """What the walker's ideal position does: start, then += v * dt each frame."""
    v = trajectory.frame_velocities(fps)
    path = [np.array(trajectory.start, dtype=np.float64)]
    for vk in v:
        path.append(path[-1] + vk * (1.0 / fps))
    return np.array(path)


def rotate_about_y(points: np.ndarray, centre: np.ndarray, angle: float) -> np.ndarray:
    """Rotate ground points (x, z) about ``centre`` by ``angle`` about +Y (scipy as the oracle)."""
    rel = np.array([points[0] - centre[0], 0.0, points[1] - centre[1]])
    out = Rotation.from_rotvec([0.0, angle, 0.0]).apply(rel)
    return centre + out[[0, 2]]


def heading_deg(v: np.ndarray) -> float:
    return math.degrees(math.atan2(v[0], v[1]))


# --- the data type -------------------------------------------------------------------------------


def test_construction_validates_and_names_the_field() -> None:
    t = np.array([0.0, 1.0, 2.0])
    p = np.zeros((3, 2))
    with pytest.raises(ValueError, match="times"):
        Trajectory(np.array([0.0, 1.0, 1.0]), p, p)
    with pytest.raises(ValueError, match="times"):
        Trajectory(np.array([0.0]), p[:1], p[:1])
    with pytest.raises(ValueError, match="positions"):
        Trajectory(t, np.zeros((3, 3)), p)
    with pytest.raises(ValueError, match="velocities"):
        Trajectory(t, p, np.zeros((2, 2)))
    bad = p.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"positions.*sample 1"):
        Trajectory(t, bad, p)
    with pytest.raises(ValueError, match="times"):
        Trajectory(np.array([0.0, np.inf, 3.0]), p, p)
    tr = Trajectory(t, p, p)
    with pytest.raises(ValueError):
        tr.positions[0, 0] = 1.0  # stored read-only


def test_from_positions_is_exact_for_quadratic_paths_on_uneven_times() -> None:
    t = np.array([0.0, 0.3, 0.5, 1.1, 1.2, 2.0])
    a, v0, p0 = np.array([0.4, -0.2]), np.array([1.0, 0.5]), np.array([2.0, -1.0])
    tr = Trajectory.from_positions(t, p0 + v0 * t[:, None] + 0.5 * a * t[:, None] ** 2)
    np.testing.assert_allclose(tr.velocities, v0 + a * t[:, None], atol=1e-12)
    # Two samples: a straight chord.
    two = Trajectory.from_positions([0.0, 2.0], [[0.0, 0.0], [1.0, 3.0]])
    np.testing.assert_allclose(two.velocities, [[0.5, 1.5], [0.5, 1.5]])


def test_from_velocities_is_the_exact_integral_of_linear_velocities() -> None:
    t = np.array([1.0, 1.5, 2.5, 2.6, 4.0])
    v = np.array([[0.0, 1.0], [0.5, 1.2], [1.0, 0.0], [1.0, -0.3], [0.2, 0.2]])
    tr = Trajectory.from_velocities(t, v, start=(3.0, -2.0))
    fine = np.linspace(t[0], t[-1], 2001)
    lin = np.stack([np.interp(fine, t, v[:, 0]), np.interp(fine, t, v[:, 1])], axis=1)
    # velocities_at reproduces the piecewise-linear velocity and positions_at its integral.
    np.testing.assert_allclose(tr.velocities_at(fine), lin, atol=1e-12)
    steps = 0.5 * np.diff(fine)[:, None] * (lin[1:] + lin[:-1])
    integral = np.array([3.0, -2.0]) + np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
    np.testing.assert_allclose(tr.positions_at(fine), integral, atol=1e-6)
    np.testing.assert_allclose(tr.positions[0], [3.0, -2.0])


def test_interpolation_passes_through_samples_and_holds_outside() -> None:
    tr = Trajectory.from_positions([0.0, 0.4, 1.0, 1.7], [[0, 0], [0.1, 0.5], [0.5, 1.1], [1.2, 1.5]])
    np.testing.assert_allclose(tr.positions_at(tr.times), tr.positions, atol=1e-14)
    np.testing.assert_allclose(tr.velocities_at(tr.times), tr.velocities, atol=1e-12)
    np.testing.assert_allclose(tr.positions_at([-1.0, 5.0]), tr.positions[[0, -1]])
    np.testing.assert_allclose(tr.velocities_at([-1.0, 5.0]), 0.0)
    # velocities_at is the derivative of positions_at.
    t = np.linspace(0.01, 1.69, 300)
    numeric = (tr.positions_at(t + 1e-6) - tr.positions_at(t - 1e-6)) / 2e-6
    np.testing.assert_allclose(tr.velocities_at(t), numeric, atol=1e-6)
    assert tr.positions_at(0.2).shape == (2,)


def test_start_heading_is_the_first_moving_velocity() -> None:
    tr = Trajectory.from_velocities([0, 1, 2, 3], [[0, 0], [0, 0], [1, 0], [1, 1]])
    assert tr.start_heading == pytest.approx(math.pi / 2)  # +X
    assert Trajectory.from_velocities([0, 1], [[0, 0], [0, 0]]).start_heading == 0.0
    assert Trajectory.from_velocities([0, 1], [[0, -1], [0, -1]]).start_heading == pytest.approx(math.pi)


@pytest.mark.parametrize("fps", [24.0, 30.0, 59.94, 60.0, 120.0])
def test_euler_integrated_frame_velocities_hit_the_path_every_frame(fps: float) -> None:
    trajectories = [
        Trajectory.from_segments([Straight(length=2, speed=1.3), Arc(angle_deg=120, radius=1.5), Waypoints(points=[[0, 0]], speed=1.0)]),
        Trajectory.from_positions([0.5, 0.9, 1.0, 2.3, 3.0, 4.1], [[0, 0], [0.3, 0.4], [0.4, 0.5], [1.0, 2.0], [2.0, 2.0], [2.0, 0.5]]),
        load_trajectory(EXAMPLES / "velocities.csv"),
    ]
    for tr in trajectories:
        frames = tr.frame_times(fps)
        assert frames[0] == tr.times[0] and frames[-1] <= tr.times[-1] + 1e-12
        assert tr.times[-1] - frames[-1] < 1.0 / fps
        ideal = euler_path(tr, fps)
        assert ideal.shape == (len(frames), 2)
        assert np.abs(ideal - tr.positions_at(frames)).max() < 1e-9


def test_frame_velocities_rejects_bad_fps() -> None:
    tr = Trajectory.from_velocities([0, 1], [[0, 1], [0, 1]])
    for fps in (0.0, -30.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="fps"):
            tr.frame_velocities(fps)


# --- segments: analytic geometry -----------------------------------------------------------------


@pytest.mark.parametrize(("angle", "radius", "heading"), [(90.0, 3.0, 0.0), (-45.0, 1.5, 30.0), (270.0, 0.8, -120.0), (720.0, 2.0, 10.0)])
def test_arc_length_end_point_and_end_heading(angle: float, radius: float, heading: float) -> None:
    start = np.array([1.0, -2.0])
    speed = 1.2
    tr = Trajectory.from_segments([Arc(angle_deg=angle, radius=radius, speed=speed)], start, heading)
    length = radius * math.radians(abs(angle))
    assert tr.duration == pytest.approx(length / speed, rel=1e-12)
    h = math.radians(heading)
    left = np.array([math.cos(h), -math.sin(h)])  # +90° from the direction (sin h, cos h)
    centre = start + math.copysign(radius, angle) * left
    np.testing.assert_allclose(tr.positions[-1], rotate_about_y(start, centre, math.radians(angle)), atol=1e-12)
    end_heading = heading_deg(tr.velocities[-1])
    assert (end_heading - (heading + angle) + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
    # Every sample is on the circle at the segment's speed; the path's length is R·θ.
    np.testing.assert_allclose(np.linalg.norm(tr.positions - centre, axis=1), radius, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(tr.velocities, axis=1), speed, atol=1e-12)
    fine = tr.positions_at(np.linspace(0.0, tr.duration, 200_001))
    assert np.linalg.norm(np.diff(fine, axis=0), axis=1).sum() == pytest.approx(length, rel=1e-9)
    # The first quarter-turn to the left from heading 0 goes toward +X.
    if heading == 0.0 and angle > 0:
        assert tr.positions_at(tr.duration / 4)[0] > 0.0


def test_turn_rate_arcs() -> None:
    arc = Arc(angle_deg=-60, turn_rate_deg_s=30, speed=1.5)
    (span,) = layout([arc])
    assert span.duration == pytest.approx(2.0)  # 60° at 30°/s
    assert abs(1.0 / span.curvature) == pytest.approx(1.5 / math.radians(30))  # R = v / ω
    assert span.curvature < 0  # right turn: the heading decreases
    assert math.degrees(span.end_heading) == pytest.approx(-60.0)
    tr = Trajectory.from_segments([arc])
    omega = np.diff(np.unwrap(np.arctan2(tr.velocities[:, 0], tr.velocities[:, 1]))) / np.diff(tr.times)
    np.testing.assert_allclose(omega, -math.radians(30), rtol=1e-9)


def test_ramp_distance_and_speed_profile() -> None:
    v0, v1, T = 0.5, 2.0, 6.0
    tr = Trajectory.from_segments([SpeedRamp(duration=T, from_speed=v0, to_speed=v1)], (2.0, 1.0), 90.0)
    assert tr.duration == pytest.approx(T)
    np.testing.assert_allclose(tr.positions[-1], [2.0 + (v0 + v1) / 2 * T, 1.0], atol=1e-12)
    t = np.linspace(0.0, T, 1001)
    s = v0 * t + (v1 - v0) * t**2 / (2 * T)
    np.testing.assert_allclose(tr.positions_at(t), np.stack([2.0 + s, np.ones_like(s)], axis=1), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(tr.velocities_at(t), axis=1), v0 + (v1 - v0) * t / T, atol=1e-12)


def test_ramp_and_speed_carry_over() -> None:
    tr = Trajectory.from_segments([Straight(duration=1.0, speed=0.8), SpeedRamp(duration=2.0, to_speed=1.6), Straight(length=3.2)])
    # 0.8 m, then (0.8 + 1.6) / 2 · 2 = 2.4 m, then 3.2 m at 1.6 m/s = 2 s.
    assert tr.duration == pytest.approx(5.0)
    np.testing.assert_allclose(tr.positions[-1], [0.0, 6.4], atol=1e-12)


def test_waypoint_legs_and_sharp_corners() -> None:
    points = [[0.0, 4.0], [3.0, 4.0], [3.0, 4.0], [6.0, 8.0]]
    tr = Trajectory.from_segments([Waypoints(points=points, speed=1.25)])
    lengths = [4.0, 3.0, 5.0]  # the repeated point adds no leg
    assert tr.duration == pytest.approx(sum(lengths) / 1.25)
    corners = np.cumsum(lengths) / 1.25
    np.testing.assert_allclose(tr.positions_at(corners), [[0, 4], [3, 4], [6, 8]], atol=1e-12)
    for (a, b), t0, t1 in zip([([0, 0], [0, 4]), ([0, 4], [3, 4]), ([3, 4], [6, 8])], [0.0, *corners[:2]], corners, strict=True):
        # Strictly inside a leg, samples are on the straight line at the leg speed.
        inside = (tr.times > t0 + 0.01) & (tr.times < t1 - 0.01)
        u = (tr.times[inside] - t0) / (t1 - t0)
        np.testing.assert_allclose(tr.positions[inside], np.array(a) + u[:, None] * (np.array(b) - a), atol=1e-12)
        leg_velocity = 1.25 * np.subtract(b, a) / np.linalg.norm(np.subtract(b, a))
        np.testing.assert_allclose(tr.velocities[inside], np.broadcast_to(leg_velocity, (int(inside.sum()), 2)), atol=1e-12)
    # The corner sample's velocity is the mean of both legs (a central difference's answer).
    i = int(np.argmin(np.abs(tr.times - corners[0])))
    np.testing.assert_allclose(tr.velocities[i], [0.625, 0.625], atol=1e-12)
    assert heading_deg(tr.velocities[-1]) == pytest.approx(heading_deg(np.array([3.0, 4.0])))


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Straight(speed=1.0), "length"),
        (lambda: Straight(length=1.0, duration=1.0, speed=1.0), "length"),
        (lambda: Straight(length=-1.0, speed=1.0), "length"),
        (lambda: Straight(length=1.0, speed=0.0), "speed"),
        (lambda: Arc(angle_deg=0.0, radius=1.0), "angle_deg"),
        (lambda: Arc(angle_deg=90.0), "radius"),
        (lambda: Arc(angle_deg=90.0, radius=0.0), "radius"),
        (lambda: Arc(angle_deg=90.0, turn_rate_deg_s=-5.0), "turn_rate_deg_s"),
        (lambda: SpeedRamp(duration=0.0, to_speed=1.0), "duration"),
        (lambda: SpeedRamp(duration=1.0, to_speed=math.nan), "to_speed"),
        (lambda: SpeedRamp(duration=1.0, to_speed=1.0, from_speed=-1.0), "from_speed"),
        (lambda: Waypoints(points=[]), "points"),
        (lambda: Waypoints(points=[[1.0, 2.0, 3.0]]), "points"),
        (lambda: Waypoints(points=[[1.0, math.inf]]), "points"),
    ],
)
def test_bad_segments_name_their_field(make: Callable[[], Segment], field: str) -> None:
    with pytest.raises(SegmentError) as info:
        make()
    assert info.value.field == field


def test_layout_errors_name_the_segment() -> None:
    with pytest.raises(SegmentError) as info:
        layout([Straight(length=1.0)])
    assert (info.value.index, info.value.field) == (0, "speed")
    with pytest.raises(SegmentError) as info:
        layout([Straight(length=1.0, speed=1.0), Waypoints(points=[[0.0, 1.0]])])
    assert (info.value.index, info.value.field) == (1, "points")
    with pytest.raises(SegmentError, match="at least one"):
        layout([])
    with pytest.raises(SegmentError, match="limit"):
        layout([Straight(duration=1e6, speed=1.0)])
    with pytest.raises(SegmentError, match="lasts only"):
        layout([Straight(length=1e-9, speed=1.0)])


# --- segments: properties ------------------------------------------------------------------------

_speed = st.floats(0.3, 2.5)
_maybe_speed = st.none() | _speed
_segment = st.one_of(
    st.builds(Straight, length=st.floats(0.05, 6.0), speed=_maybe_speed),
    st.builds(Straight, duration=st.floats(0.05, 4.0), speed=_maybe_speed),
    st.builds(Arc, angle_deg=st.floats(-400, 400).filter(lambda a: abs(a) > 1.0), radius=st.floats(0.2, 5.0), speed=_maybe_speed),
    st.builds(
        Arc, angle_deg=st.floats(-200, 200).filter(lambda a: abs(a) > 1.0), turn_rate_deg_s=st.floats(5.0, 120.0), speed=_maybe_speed
    ),
    st.builds(SpeedRamp, duration=st.floats(0.1, 4.0), to_speed=_speed, from_speed=_maybe_speed),
    st.builds(Waypoints, points=st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=1, max_size=4), speed=_maybe_speed),
)


def turtle(segments: list[Segment], start: np.ndarray, heading: float) -> list[dict[str, Any]]:
    """An independent walk through the segments, by rotation (scipy) and leg lengths: per segment
    its start/end time, end position and heading, and speeds; ``None`` if waypoints do not move."""
    p, h, v, t = start.astype(float), math.radians(heading), None, 0.0
    out = []
    for seg in segments:
        given = seg.from_speed if isinstance(seg, SpeedRamp) else seg.speed
        v0: float = v if given is None else given  # type: ignore[assignment]
        info: dict[str, Any] = {"t0": t, "v0": v0, "kind": type(seg), "h0": h, "corners": []}
        if isinstance(seg, Straight):
            d = seg.duration if seg.length is None else seg.length / v0
            p = p + v0 * d * np.array([math.sin(h), math.cos(h)])
            v1, curvature = v0, 0.0
        elif isinstance(seg, SpeedRamp):
            d, v1 = seg.duration, seg.to_speed
            p = p + (v0 + v1) / 2 * d * np.array([math.sin(h), math.cos(h)])
            curvature = 0.0
        elif isinstance(seg, Arc):
            angle = math.radians(seg.angle_deg)
            r = seg.radius if seg.radius is not None else v0 / math.radians(seg.turn_rate_deg_s)
            centre = p + math.copysign(r, angle) * np.array([math.cos(h), -math.sin(h)])
            p, h, d, v1, curvature = rotate_about_y(p, centre, angle), h + angle, r * abs(angle) / v0, v0, 1.0 / r
        else:
            d, v1, curvature = 0.0, v0, 0.0
            for q in np.asarray(seg.points, dtype=float):
                if np.linalg.norm(q - p) > 1e-6:
                    d += np.linalg.norm(q - p) / v0
                    h = math.atan2(q[0] - p[0], q[1] - p[1])
                    p = q
                    info["corners"].append(t + d)
            if d == 0.0:
                return []
        t += d
        info.update(t1=t, end=p.copy(), h1=h, v1=v1, curvature=curvature)
        out.append(info)
        v = v1
    return out


@settings(max_examples=60, deadline=None)
@given(
    segments=st.lists(_segment, min_size=1, max_size=6),
    first_speed=_speed,
    start=st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
    heading=st.floats(-180, 180),
)
def test_random_segment_lists(segments: list[Segment], first_speed: float, start: tuple[float, float], heading: float) -> None:
    if (segments[0].from_speed if isinstance(segments[0], SpeedRamp) else segments[0].speed) is None:
        with pytest.raises(SegmentError, match="first segment needs a speed"):
            Trajectory.from_segments(segments, start, heading)
        return
    expected = turtle(segments, np.array(start), heading)
    if not expected:
        with pytest.raises(SegmentError, match="do not move"):
            Trajectory.from_segments(segments, start, heading)
        return
    tr = Trajectory.from_segments(segments, start, heading)
    assert tr.duration == pytest.approx(expected[-1]["t1"], rel=1e-9)
    dt = np.diff(tr.times)
    assert dt.max() <= 1.0 / 240.0 + 1e-12
    speeds = np.linalg.norm(tr.velocities, axis=1)
    # No jumps anywhere: consecutive samples are no farther apart than the fastest speed allows.
    fastest = max(max(seg["v0"], seg["v1"]) for seg in expected)
    assert np.all(np.linalg.norm(np.diff(tr.positions, axis=0), axis=1) <= fastest * dt * (1 + 1e-9) + 1e-12)
    for k, seg in enumerate(expected):
        # Each segment ends where the independent turtle says, at the time it says.
        np.testing.assert_allclose(tr.positions_at(seg["t1"]), seg["end"], atol=1e-8)
        inside = (tr.times > seg["t0"] + 1e-9) & (tr.times < seg["t1"] - 1e-9)
        for corner in seg["corners"]:  # a waypoint corner's sample averages both legs
            inside &= np.abs(tr.times - corner) > 1e-9
        want = seg["v0"] + (seg["v1"] - seg["v0"]) * (tr.times[inside] - seg["t0"]) / (seg["t1"] - seg["t0"])
        np.testing.assert_allclose(speeds[inside], want, rtol=1e-9)  # the segment's speed (ramps: linear)
        j = int(np.argmin(np.abs(tr.times - seg["t1"])))
        window = (tr.times[max(j - 1, 0)], tr.times[min(j + 1, len(tr.times) - 1)])
        # Waypoint corners turn sharply by design; a segment shorter than a sample puts its own
        # end (maybe such a corner) inside the window about this join, which then says nothing.
        others = [e["t1"] for e in expected if e is not seg] + [c for e in expected for c in e["corners"]]
        alone = not any(window[0] - 1e-9 <= t <= window[1] + 1e-9 for t in others)
        if k + 1 < len(expected) and expected[k + 1]["kind"] is not Waypoints and alone:
            # Heading is continuous into the next segment: one sample either side of the join
            # differs by no more than the turning over those two samples.
            turn = max(seg["curvature"] * seg["v1"], expected[k + 1]["curvature"] * expected[k + 1]["v0"])
            before, after = tr.velocities[j - 1], tr.velocities[j + 1]
            change = math.atan2(before[0] * after[1] - before[1] * after[0], before @ after)
            assert abs(change) <= turn * (tr.times[j + 1] - tr.times[j - 1]) + 1e-9


# --- CSV files -----------------------------------------------------------------------------------


def csv_text(header: str, t: np.ndarray, a: np.ndarray) -> str:
    rows = "\n".join(f"{float(ti)!r}, {float(x)!r}, {float(z)!r}" for ti, (x, z) in zip(t, a, strict=True))
    return f"# written by the test\n{header}\n{rows}\n"


def test_csv_round_trip_is_exact_for_a_quadratic_path() -> None:
    t = np.sort(np.random.default_rng(3).uniform(0.0, 5.0, 40))
    p = np.stack([0.3 * t + 0.05 * t**2, 1.0 * t - 0.02 * t**2], axis=1)
    from_p = parse_trajectory(csv_text("t,x,z", t, p), "csv")
    from_v = parse_trajectory(csv_text("t,vx,vz", t, from_p.velocities), "csv")
    np.testing.assert_allclose(from_v.positions, p - p[0], atol=1e-9)
    back = parse_trajectory(csv_text("t,x,z", t, from_v.positions), "csv")
    np.testing.assert_allclose(back.velocities, from_p.velocities, atol=1e-9)


def test_csv_round_trip_converges_on_a_circle() -> None:
    errors = []
    for n in (50, 100, 200):
        t = np.linspace(0.0, 3 * math.pi, n)  # a 1.5 m circle at 1 m/s
        p = 1.5 * np.stack([1 - np.cos(t / 1.5), np.sin(t / 1.5)], axis=1)
        from_p = parse_trajectory(csv_text("t, x, z", t, p), "csv")
        from_v = parse_trajectory(csv_text("t, vx, vz", t, from_p.velocities), "csv")
        errors.append(np.abs(from_v.positions - p).max())
    assert errors[0] < 0.02  # 50 samples round a 1.5 m circle: about 1 cm
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5  # second order


def test_csv_columns_in_any_order_with_y_and_comments(tmp_path: Path) -> None:
    text = "\ufeff# header comes after comments\n\n  Z , y, T ,x   # trailing comment\n"
    text += "0.0, 9, 0.0, 1.0\n0.5, 9, 0.5, 1.0\n\n1.5, 9, 1.5, 2.0\n"
    path = tmp_path / "path.CSV"
    path.write_text(text, encoding="utf-8")
    tr = load_trajectory(path)
    np.testing.assert_allclose(tr.times, [0.0, 0.5, 1.5])
    np.testing.assert_allclose(tr.positions, [[1.0, 0.0], [1.0, 0.5], [2.0, 1.5]])
    v = load_trajectory(EXAMPLES / "velocities.csv")
    assert v.positions[0].tolist() == [0.0, 0.0]
    assert v.duration == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("", None, "empty file"),
        ("# only a comment\n\n", None, "empty file"),
        ("0,0,0\n1,0,1\n", "line 1", "no header"),
        ("t,x,q\n0,0,0\n", "line 1", "unknown column 'q'"),
        ("t,x,x\n0,0,0\n", "line 1", "twice"),
        ("t,x,z,vx\n0,0,0,0\n", "line 1", "both"),
        ("t,y\n0,0\n1,0\n", "line 1", "missing column 'x'"),
        ("t\n0\n1\n", "line 1", "no position"),
        ("x,z\n0,0\n1,1\n", "line 1", "missing column 't'"),
        ("t,vx\n0,0\n", "line 1", "missing column 'vz'"),
        ("t,x,z\n0,0,0\n1,0\n", "line 3", "expected 3 values"),
        ("t,x,z\n0,0,0\n1,a,0\n", "line 3", "'a' in column 'x' is not a number"),
        ("t,x,z\n0,0,0\n1,,0\n", "line 3", "empty value in column 'x'"),
        ("t,x,z\n0,0,0\n1,0,inf\n", "line 3", "not a finite number"),
        ("t,x,z\n0,0,0\nNaN,0,0\n", "line 3", "not a finite number"),
        ("t,x,z\n0,0,0\n# c\n1,0,1\n0.5,0,2\n", "line 5", "does not increase"),
        ("t,x,z\n0,0,0\n0,0,1\n", "line 3", "does not increase"),
        ("t,x,z\n0,0,0\n", "line 1", "at least 2 rows, found 1"),
        ("t,x,z\n", "line 1", "found 0"),
        ("t,x,z\n0,0,0\n0.1,0,0.13\n0.2,0,0.26\n0.3,2,0.39\n0.4,2,0.52\n", "line 5", "teleport"),
        ("t,vx,vz\n0,0,1\n1,11,0\n", "line 3", "above the 10 m/s limit"),
    ],
)
def test_csv_errors_name_the_line(text: str, line: str | None, words: str) -> None:
    with pytest.raises(InputError) as info:
        parse_trajectory(text, "csv", "path.csv")
    assert info.value.file == "path.csv"
    assert info.value.where == line
    assert words in info.value.problem
    assert str(info.value).startswith("path.csv:")


def test_csv_size_limits_refuse_before_reading(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "long.csv"
    path.write_text("t,x,z\n" + "".join(f"{i},0,{i}\n" for i in range(50)))
    monkeypatch.setattr(trajectory_file, "MAX_ROWS", 10)
    with pytest.raises(InputError) as info:
        load_trajectory(path)
    assert info.value.where == "line 12" and "more than 10 rows" in info.value.problem
    monkeypatch.setattr(trajectory_file, "MAX_CSV_BYTES", 100)
    opened = []
    monkeypatch.setattr(Path, "open", lambda *a, **k: opened.append(a))
    with pytest.raises(InputError, match="bytes; the limit is 100"):
        load_trajectory(path)
    assert not opened


def test_csv_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read"):
        load_trajectory(tmp_path / "missing.csv")
    bad = tmp_path / "latin1.csv"
    bad.write_bytes("t,x,z\n0,0,0\n1,0,1 # caf\xe9\n".encode("latin-1"))
    with pytest.raises(InputError, match="UTF-8"):
        load_trajectory(bad)
    with pytest.raises(InputError, match=r"unknown trajectory file type '\.txt'"):
        load_trajectory(tmp_path / "path.txt")


# --- YAML / JSON files ---------------------------------------------------------------------------


def test_default_trajectory_is_bundled_and_identical_to_the_config_copy() -> None:
    bundled = Path(str(resources.files("gaitwalk") / "data" / "default_trajectory.yaml"))
    assert bundled.read_bytes() == (EXAMPLES / "default.yaml").read_bytes()
    tr = load_trajectory(bundled)
    assert 16.0 <= tr.duration <= 17.0
    # 2 s standing, 5 m along +Z, a left quarter of radius 3 to (3, 8) facing +X, 3 m of ramp,
    # 5 m straight, 2 s standing.
    np.testing.assert_allclose(tr.positions[-1], [11.0, 8.0], atol=1e-9)
    speed = np.linalg.norm(tr.velocities, axis=1)
    assert np.all(speed[tr.times < 2.0 - 1e-9] == 0.0) and np.all(speed[tr.times > tr.times[-1] - 2.0 + 1e-9] == 0.0)
    last_moving = tr.velocities[np.nonzero(speed > 0.5)[0][-2]]  # [-1]: the stand's first sample, half way down
    assert heading_deg(last_moving) == pytest.approx(90.0)
    assert np.linalg.norm(last_moving) == pytest.approx(1.8)
    assert np.linalg.norm(tr.velocities[tr.times > 2.0 + 1e-9][1]) == pytest.approx(1.3)


def test_every_example_loads() -> None:
    files = sorted(p for p in EXAMPLES.iterdir() if p.suffix in {".yaml", ".csv"})
    assert {p.name for p in files} >= {"default.yaml", "circle.yaml", "corner.yaml", "s_curve.yaml", "speed_ramp.yaml", "waypoints.yaml"}
    for path in files:
        tr = load_trajectory(path)
        speeds = np.linalg.norm(tr.velocities, axis=1)
        assert 0.5 <= np.median(speeds) <= 2.0, path.name  # inside the default profile's range
    circle = load_trajectory(EXAMPLES / "circle.yaml")
    assert circle.duration == pytest.approx(3 * math.pi)
    np.testing.assert_allclose(circle.positions[-1], circle.positions[0], atol=1e-12)
    np.testing.assert_allclose(circle.positions[len(circle.times) // 2], [3.0, 0.0], atol=1e-3)  # opposite point, on the +X side
    ramp = load_trajectory(EXAMPLES / "speed_ramp.yaml")
    assert np.linalg.norm(ramp.velocities, axis=1).min() == pytest.approx(0.5)
    assert np.linalg.norm(ramp.velocities, axis=1).max() == pytest.approx(2.0)
    corner = load_trajectory(EXAMPLES / "corner.yaml")
    np.testing.assert_allclose(corner.positions[-1], [4.0, 4.0], atol=1e-12)


def test_yaml_and_json_give_the_same_path(tmp_path: Path) -> None:
    yaml_text = "start: [1, 2]\nheading: 45\nsegments:\n  - straight: {length: 2, speed: 1.1}\n  - arc: {angle: -30, turn_rate: 15}\n"
    # Tab indentation and an exponent without a dot: valid JSON that YAML 1.1 alone would refuse.
    json_text = '{\n\t"start": [1, 2], "heading": 4.5e1,\n\t"segments": [\n'
    json_text += '\t\t{"straight": {"length": 2, "speed": 1.1}}, {"arc": {"angle": -30, "turn_rate": 15}}\n\t]\n}\n'
    (tmp_path / "a.yml").write_text(yaml_text)
    (tmp_path / "a.json").write_text(json_text)
    a, b = load_trajectory(tmp_path / "a.yml"), load_trajectory(tmp_path / "a.json")
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.duration == pytest.approx(2 / 1.1 + 2.0)
    assert heading_deg(a.velocities[1]) == pytest.approx(45.0)


_HEAD = "format: gaitwalk-trajectory\nversion: 1\nsegments:\n  - straight: {length: 5, speed: 1.3}\n"


@pytest.mark.parametrize(
    ("text", "line", "key", "words"),
    [
        ("- 1\n- 2\n", 1, None, "must be a mapping"),
        ("segments: []\n", 1, "segments", "non-empty list"),
        ("name: x\n", 1, None, "expected 'segments'"),
        ("format: gaitwalk-profile\n" + _HEAD[27:], 1, "format", "gaitwalk-trajectory"),
        ("version: 2\nsegments:\n  - straight: {length: 5, speed: 1.3}\n", 1, "version", "unsupported"),
        (_HEAD + "colour: red\n", 5, "colour", "unknown key 'colour'"),
        ("start: [0]\n" + _HEAD, 1, "start", "expected [x, z]"),
        ("heading: north\n" + _HEAD, 1, "heading", "finite number"),
        ("name: 3\n" + _HEAD, 1, "name", "a string"),
        (_HEAD + "  - arc: {angle: 90, radius: -1.5}\n", 5, "segments[1].arc.radius", "positive"),
        (_HEAD + "  - arc:\n      angle: 90\n      radius: 0\n", 7, "segments[1].arc.radius", "positive"),
        (_HEAD + "  - arc: {angle: 90}\n", 5, "segments[1].arc.radius", "exactly one of 'radius' and 'turn_rate'"),
        (_HEAD + "  - arc: {angle: 90, radius: 1, turn_rate: 20}\n", 5, "segments[1].arc.radius", "exactly one"),
        (_HEAD + "  - arc: {angle: 0, radius: 1}\n", 5, "segments[1].arc.angle", "non-zero"),
        (_HEAD + "  - arc: {radius: 1}\n", 5, "segments[1].arc", "missing key 'angle'"),
        (_HEAD + "  - arc: {angle: 90, turn_rate: -3}\n", 5, "segments[1].arc.turn_rate", "positive"),
        (_HEAD + "  - arc: {angle: ninety, radius: 1}\n", 5, "segments[1].arc.angle", "finite number"),
        (_HEAD + "  - arc: {angle: .inf, radius: 1}\n", 5, "segments[1].arc.angle", "finite number"),
        (_HEAD + "  - straight: {length: 5, speed: 0}\n", 5, "segments[1].straight.speed", "positive"),
        (_HEAD + "  - straight: {length: 5, speed: -1}\n", 5, "segments[1].straight.speed", "positive"),
        (_HEAD + "  - straight: {length: 5, speed: 40}\n", 5, "segments[1].straight.speed", "above the 10 m/s limit"),
        (_HEAD + "  - straight: {length: true}\n", 5, "segments[1].straight.length", "finite number"),
        (_HEAD + "  - straight: {length: '5'}\n", 5, "segments[1].straight.length", "finite number"),
        (_HEAD + "  - straight: {length: 5, duration: 2}\n", 5, "segments[1].straight.length", "exactly one"),
        (_HEAD + "  - straight: {duration: -2}\n", 5, "segments[1].straight.duration", "positive"),
        (_HEAD + "  - straight: {lenght: 5}\n", 5, "segments[1].straight.lenght", "unknown key 'lenght'"),
        (_HEAD + "  - straight: 5\n", 5, "segments[1].straight", "expected a mapping"),
        (_HEAD + "  - hop: {length: 5}\n", 5, "segments[1].hop", "unknown segment kind 'hop'"),
        (_HEAD + "  - {straight: {length: 1}, arc: {angle: 9, radius: 1}}\n", 5, "segments[1]", "one-key mapping"),
        (_HEAD + "  - just a string\n", 5, "segments[1]", "one-key mapping"),
        (_HEAD + "  - ramp: {duration: 3, from: 0.5}\n", 5, "segments[1].ramp", "missing key 'to'"),
        (_HEAD + "  - ramp: {duration: -3, to: 2}\n", 5, "segments[1].ramp.duration", "positive"),
        (_HEAD + "  - ramp: {duration: 3, from: 0, to: 2}\n", 5, "segments[1].ramp.from", "positive"),
        (_HEAD + "  - ramp: {duration: 3, to: 2, speed: 1}\n", 5, "segments[1].ramp.speed", "unknown key 'speed'"),
        (_HEAD + "  - waypoints: {points: [[1, 2], [3]]}\n", 5, "segments[1].waypoints.points[1]", "expected [x, z]"),
        (_HEAD + "  - waypoints: {points: [[1, 2], [3, x]]}\n", 5, "segments[1].waypoints.points[1][1]", "finite number"),
        (_HEAD + "  - waypoints: {points: []}\n", 5, "segments[1].waypoints.points", "non-empty list"),
        (_HEAD + "  - waypoints: {speed: 1}\n", 5, "segments[1].waypoints", "missing key 'points'"),
        (_HEAD + "  - waypoints:\n      points: [[0, 5]]\n", 6, "segments[1].waypoints.points", "do not move"),
        ("segments:\n  - arc: {angle: 90, radius: 1}\n", 2, "segments[0].arc.speed", "first segment needs a speed"),
        ("segments:\n  - ramp: {duration: 2, to: 1}\n", 2, "segments[0].ramp.from", "first segment needs a speed"),
        (_HEAD + "  - straight: {duration: 1.0e6}\n", 5, "segments[1].straight", "limit"),
        ("segments:\n  - straight: {length: 5, speed: 1.3\n", 3, None, "not valid YAML"),
    ],
)
def test_yaml_errors_name_the_line_and_key(text: str, line: int, key: str | None, words: str) -> None:
    with pytest.raises(InputError) as info:
        parse_trajectory(text, "yaml", "path.yaml")
    err = info.value
    assert err.file == "path.yaml"
    assert err.where is not None and err.where.startswith(f"line {line}")
    if key is not None:
        assert err.where == f"line {line} ({key})"
    assert words in err.problem


def test_missing_and_malformed_documents(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read"):
        load_trajectory(tmp_path / "nope.yaml")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(InputError, match="must be a mapping"):
        load_trajectory(empty)


# --- generated paths -------------------------------------------------------------------------------


def _speeds(path: Trajectory) -> np.ndarray:
    return np.linalg.norm(path.velocities, axis=1)


@given(radius=st.floats(0.5, 20.0), sign=st.sampled_from([1.0, -1.0]), speed=st.floats(0.3, 3.0), heading=st.floats(-180.0, 180.0))
@settings(max_examples=30, deadline=None)
def test_a_circle_keeps_radius_and_speed_and_turns_the_side_of_its_sign(radius: float, sign: float, speed: float, heading: float) -> None:
    duration = 1.5 * 2 * math.pi * radius / speed  # one and a half turns
    path = circle(sign * radius, speed, duration, heading_deg=heading)
    left = direction(math.radians(heading + 90.0))  # facing along the heading, the left is 90° further
    centre = sign * radius * left
    assert path.duration == pytest.approx(duration)
    np.testing.assert_allclose(np.linalg.norm(path.positions - centre, axis=1), radius, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(_speeds(path), speed, rtol=1e-9)
    # Half a turn in, the walker stands across the centre from where it began.
    np.testing.assert_allclose(path.positions_at(path.times[0] + duration / 3), 2 * centre, atol=1e-6)


def test_a_speed_ramp_changes_speed_linearly_along_a_line() -> None:
    path = speed_ramp(4.0, 0.5, 2.5, heading_deg=90.0)
    t = path.times - path.times[0]
    np.testing.assert_allclose(_speeds(path), 0.5 + 0.5 * t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(path.positions[:, 1], 0.0, atol=1e-12)
    assert path.positions[-1, 0] == pytest.approx((0.5 + 2.5) / 2 * 4.0)


def test_random_walks_are_reproducible_smooth_and_keep_their_speed() -> None:
    a, b = random_walk(12.0, 1.3, seed=7), random_walk(12.0, 1.3, seed=7)
    np.testing.assert_array_equal(a.positions, b.positions)
    other = random_walk(12.0, 1.3, seed=8)
    assert np.max(np.linalg.norm(a.positions[-1] - other.positions[-1])) > 0.1
    assert a.duration == pytest.approx(12.0)
    np.testing.assert_allclose(_speeds(a), 1.3, rtol=1e-9)
    # Arcs join tangentially: the heading never jumps between samples (240 Hz).
    turn = np.diff(np.unwrap(heading_of(a.velocities)))
    assert np.max(np.abs(turn)) < math.radians(2.0)
    assert np.ptp(np.unwrap(heading_of(a.velocities))) > math.radians(5.0)
    straight = random_walk(5.0, 1.0, seed=3, turn_deg_s=0.0)
    np.testing.assert_allclose(np.linalg.norm(straight.positions[-1] - straight.positions[0]), 5.0, rtol=1e-9)


def test_generated_paths_refuse_what_cannot_be_walked() -> None:
    with pytest.raises(SegmentError, match="radius"):
        circle(0.0, 1.0, 3.0)
    with pytest.raises(SegmentError, match="speed"):
        random_walk(3.0, -1.0, seed=1)
    with pytest.raises(SegmentError, match="turn_deg_s"):
        random_walk(3.0, 1.0, seed=1, turn_deg_s=-5.0)
