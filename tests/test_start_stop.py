"""Issue 14: a walker starts from standing, stops to standing where a trajectory file says, stands
still, and starts again, on the bundled walk and every shared real clip. Measured on FK of what is
synthesised (the Clip's own world(), an independent composition of the local transforms), and the
walks along a trajectory file on what ``gaitwalk synth`` writes (the glTF read back by
tests/independent.py's reader), against the path the file gives."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import terrain_walks
from gaitwalk.api import synthesize_trajectory
from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib.kernel import MODE_STAND, MODE_START
from gaitwalk.gaitlib.model import GaitModel, build_model
from gaitwalk.gaitlib.skeleton import forward_kinematics
from gaitwalk.gaitlib.trajectory import Stand, Straight, Trajectory
from gaitwalk.gaitlib.walker import Walker, initial_state, run
from gaitwalk.io.profile_file import load_profile
from prepare_clips import DATA, SHARED_CLIPS, clip_model
from walk_metrics import contact_runs, crowd_positions, planted_drift, second_differences

FPS = 30.0
SPEED = 1.3
WALK_M = 5.2
STAND_S = 2.5  # the walker stands over a second of it before its start, begun early (by up to 1.2 s)
END_STAND_S = 4.0  # the walker settles (it follows the path a little behind, from its start) and stands a while


# Measured and open in issue 14 (strict, so each mark goes when its case is fixed): (test, clip).
KNOWN = {
    (
        "on time",
        "gltf/RobotExpressive.glb:Walking",
    ): "0.18 m RMS: its pelvis surges within each 1.5 m step (the take's 0.33-1.7x its mean speed), up to 0.3 m either way",
    ("slow drift 0.6", "bvh/bandai1_walk_musical_001.bvh"): "1.35 mm: in the stop its right toe leaves the floor moving 1.35 mm "
    "forward in a frame while it rises 0.79 mm, seven frames before the left foot, skimming in 4-5 mm up at 20 mm a frame, lands: "
    "both feet are off the floor for six frames",
}
CLIPS = SHARED_CLIPS
# Clips whose written BVH gives `gaitwalk check` no toe tips (its feet are measured at the joints).
NO_TIPS = {"gltf/RobotExpressive.glb:Walking": "check reads its legs IK-style (feet not under the shins) and no toe tips"}


def _known(request: pytest.FixtureRequest, test: str, clip: str) -> None:
    reason = KNOWN.get((test, clip))
    if reason is not None:
        request.applymarker(pytest.mark.xfail(strict=True, reason=reason))


@pytest.fixture(scope="module", params=["bundled", *CLIPS])
def stop_walk(request: pytest.FixtureRequest):
    """Stand 2.5 s, walk 5.2 m at 1.3 m/s, stand 4 s: a trajectory file's start and stop."""
    model = clip_model(request.param)
    path = Trajectory.from_segments([Stand(duration=STAND_S), Straight(length=WALK_M, speed=SPEED), Stand(duration=END_STAND_S)])
    result = synthesize_trajectory(model, path, FPS)
    return request.param, model, result, result.clip.world()[1]


def _feet(model: GaitModel, positions: np.ndarray) -> np.ndarray:
    """(F, 4, 3): left and right ankle and toe."""
    legs = model.canon.legs
    return positions[:, [legs[0, 2], legs[0, 3], legs[1, 2], legs[1, 3]]]


def _walk_frames() -> tuple[int, int]:
    """The stop_walk's first frame after its opening stand and its first after the walk."""
    start = round(STAND_S * FPS)
    return start, start + round(WALK_M / SPEED * FPS)


def _begins(pos: np.ndarray) -> int:
    """The first frame in which any joint has moved from where it stood: where the start begins."""
    return int(np.argmax(np.abs(pos - pos[0]).max(axis=(1, 2)) > 1e-9))


def test_planted_feet_do_not_drift(stop_walk, request: pytest.FixtureRequest) -> None:
    """Planted drift <= 1 mm through the start and the stop."""
    name, model, result, pos = stop_walk
    _known(request, "drift", name)
    worst = planted_drift(result, model.canon.legs, pos)
    assert worst <= 1e-3, f"{name}: planted drift {worst * 1000:.2f} mm"


def _interior_drift(result) -> Q.FootJoint:
    """The foot joint that drifts furthest over the interior frames of a contact (the fidelity
    issue's measure: the frames a foot joint and its neighbours stand within 3 mm of the height it
    stands at, found from the motion alone, not from our contact flags)."""
    return max(Q.fidelity(Q.motion_from_clip(result.clip)).feet, key=lambda f: f.drift_mm)


def test_interior_planted_drift(stop_walk, request: pytest.FixtureRequest) -> None:
    """Planted drift over the interior frames of each contact <= 1 mm through the start and the stop."""
    name, _, result, _ = stop_walk
    _known(request, "interior", name)
    worst = _interior_drift(result)
    assert worst.drift_mm <= 1.0, f"{name}: {worst.label} drifts {worst.drift_mm:.2f} mm over a contact's interior"


@pytest.mark.parametrize("speed", [0.5, 0.6])
@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_a_slow_start_walk_and_stop_keep_planted_feet_still(spec: str, speed: float, request: pytest.FixtureRequest) -> None:
    """Stand 2.5 s, walk 8 s straight at the profile's slowest speeds, stand 4 s: planted drift,
    over our contacts and over each contact's interior, <= 1 mm through the start, the walk and
    the stop. A slower step flexes its rolling foot less than the clip's, which lowers a heel the
    clip lifts: CMU 131's, which prepare clears by only 3.5 mm at its heel-off, came down to
    2.9 mm while it swept 31 mm sideways (9.1 mm of interior drift at 0.6 m/s, 3.8 at 0.5)."""
    _known(request, f"slow drift {speed}", spec)
    model = _cached_model(spec)
    path = Trajectory.from_segments([Stand(duration=STAND_S), Straight(length=8.0 * speed, speed=speed), Stand(duration=END_STAND_S)])
    result = synthesize_trajectory(model, path, FPS)
    flagged = planted_drift(result, model.canon.legs)
    assert flagged <= 1e-3, f"{spec} at {speed} m/s: planted drift {flagged * 1000:.2f} mm"
    worst = _interior_drift(result)
    assert worst.drift_mm <= 1.0, f"{spec} at {speed} m/s: {worst.label} drifts {worst.drift_mm:.2f} mm over a contact's interior"


def test_standing_is_still_and_side_by_side(stop_walk, request: pytest.FixtureRequest) -> None:
    """Standing, before the start and after the stop: the feet move 0 mm and the pelvis at most
    1 cm over each second; the feet side by side (fore-aft <= 8 cm, lateral within the model's
    stance width +- 3 cm)."""
    name, model, result, pos = stop_walk
    _known(request, "standing", name)
    second = round(FPS)
    for label, frames in (("start", slice(0, second)), ("end", slice(len(pos) - second, len(pos)))):
        feet = _feet(model, pos[frames])
        pelvis = result.root[frames]
        assert np.abs(feet - feet[0]).max() <= 1e-9, f"{name}: feet move {np.abs(feet - feet[0]).max() * 1000:.3f} mm standing ({label})"
        assert np.linalg.norm(pelvis - pelvis[0], axis=1).max() <= 0.01, f"{name}: pelvis moves standing ({label})"
        left, right = feet[-1, 0], feet[-1, 2]
        fore_aft, lateral = abs(left[2] - right[2]), abs(left[0] - right[0])  # the path runs along +Z
        assert fore_aft <= 0.08, f"{name}: feet {fore_aft * 100:.1f} cm apart fore-aft standing ({label})"
        assert abs(lateral - model.stance_width) <= 0.03, f"{name}: feet {lateral * 100:.1f} cm apart sideways ({label})"


def test_standing_toe_tips_are_still_as_check_reads_them(stop_walk, request: pytest.FixtureRequest) -> None:
    """Nothing of a foot moves standing, its toe tips included: the walk written to BVH and read
    back as ``gaitwalk check`` reads it (its End Sites as the tips), every foot point moves at most
    0.01 mm over each whole stand check finds (quality.standing), which begins as the pelvis slows,
    before the settling ends. The toes settled on the standing weight's clock while the ankle and
    toe joints stood (CMU 131's right toe tip sank 5.5 mm standing, sad's 7.4 mm); the text round
    trip leaves up to 5 um on feet that do not move."""
    name, model, result, _ = stop_walk
    _known(request, "standing tips", name)
    _assert_stands_still_as_check_reads_them(name, name, model, result)


@pytest.mark.parametrize("speed", [0.5, 0.6])
@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_standing_toe_tips_are_still_after_a_slow_walk(spec: str, speed: float) -> None:
    """As test_standing_toe_tips_are_still_as_check_reads_them, for the slow walk of
    test_a_slow_start_walk_and_stop_keep_planted_feet_still. Flexed about its level lateral axis
    (not square to its toe line) by the elevation it had to lose, a closing foot landed up to 0.06
    degrees off flat and standing flattened it: bandai2 masculine's toe moved 0.020-0.021 mm after
    its stops at 0.5 and 0.6 m/s, active's 0.066 mm at 0.6, CMU 131's 0.027 mm at 0.5."""
    model = _cached_model(spec)
    path = Trajectory.from_segments([Stand(duration=STAND_S), Straight(length=8.0 * speed, speed=speed), Stand(duration=END_STAND_S)])
    _assert_stands_still_as_check_reads_them(spec, f"{spec} at {speed} m/s", model, synthesize_trajectory(model, path, FPS))


def _assert_stands_still_as_check_reads_them(spec: str, name: str, model: GaitModel, result) -> None:
    """The walk written to BVH and read back as ``gaitwalk check`` reads it: two stands, in which no
    foot point (toe tips included, where the rig has them) moves more than 0.01 mm."""
    from gaitwalk.cli.check import load_motion
    from gaitwalk.gaitlib.canonical import to_character
    from gaitwalk.io.export import write_clip

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "walk.bvh"
        write_clip(to_character(result.clip, model.canon.virtual), path)
        motion = load_motion(path, None, None, None, None)
    assert (motion.tips is None) == (spec in NO_TIPS), f"{name}: toe tips read back: {motion.tips is not None}"
    standing = Q.standing(motion)
    assert standing.stands == 2, f"{name}: check finds {standing.stands} stands, not the two the walk has"
    assert standing.feet_still_mm <= 0.01, f"{name}: a foot point moves {standing.feet_still_mm:.3f} mm standing"


def test_contact_flags_stay_on_while_standing(stop_walk) -> None:
    """Every foot joint is flagged planted in every frame of each stand: the runs of at least
    0.5 s of frames in which the pelvis moves slower than 2 cm/s over the ground and no foot
    joint moves more than 1 um into or out of the frame (FK). In the frame a closing step came to
    stand, its foot's flags were read at the clip's time and went off for that one frame, on every
    clip (within the stand so found on 7 of them): nor does any flag, anywhere in the walk, go off
    for a single frame between two it is on in."""
    name, model, result, pos = stop_walk
    pelvis = pos[:, model.canon.pelvis, [0, 2]]
    feet_moves = np.linalg.norm(np.diff(_feet(model, pos), axis=0), axis=-1).max(axis=1)
    slow = (np.linalg.norm(np.diff(pelvis, axis=0), axis=1) * FPS < 0.02) & (feet_moves <= 1e-6)
    still = np.r_[True, slow] & np.r_[slow, True]
    edges = np.flatnonzero(np.diff(np.r_[0, still.astype(int), 0]))
    stands = [(b, e) for b, e in zip(edges[::2], edges[1::2], strict=True) if e - b >= 0.5 * FPS]
    assert len(stands) == 2, f"{name}: {len(stands)} stands, not the two the walk has"
    flags = np.asarray(result.contacts).reshape(len(pos), -1)
    for b, e in stands:
        off = np.flatnonzero(~flags[b:e].all(axis=1)) + b
        assert off.size == 0, f"{name}: a foot joint is flagged off standing (frames {b}-{e}) in frames {off.tolist()}"
    blinks = np.flatnonzero((flags[:-2] & ~flags[1:-1] & flags[2:]).any(axis=1)) + 1
    assert blinks.size == 0, f"{name}: a foot joint's flag goes off for one frame in frames {blinks.tolist()}"


def test_the_start_keeps_the_support_foot_and_its_toe_tip_still(stop_walk) -> None:
    """Through a start's weight shift (from standing until the stepping foot's toe joint has come
    1 mm off where it stood), nothing of the support foot moves, its toe tip included, as
    ``gaitwalk check`` reads the written BVH (0.01 mm: the text round trip). The opening stand held
    the toes of the standing pose (the clip's double-support mean) and the start turned them to
    the walk's as the standing weight fell: the support toe tip moved up to 3.7 mm through the
    weight shift (the bundled walk's; every clip's failed here) and 4-17 mm before its foot lifted
    (CMU 131's 17.1), while its ankle and toe joints stood."""
    from gaitwalk.cli.check import load_motion
    from gaitwalk.gaitlib.canonical import to_character
    from gaitwalk.io.export import write_clip

    name, model, result, _ = stop_walk
    if name in NO_TIPS:
        pytest.skip(NO_TIPS[name])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "walk.bvh"
        write_clip(to_character(result.clip, model.canon.virtual), path)
        motion = load_motion(path, None, None, None, None)
    assert motion.tips is not None
    feet = motion.foot_positions  # (F, leg, (ankle, toe), 3)
    moved = np.linalg.norm(feet - feet[0], axis=-1).max(axis=2) > 1e-5  # (F, leg)
    stepping = int(np.argmin([np.argmax(moved[:, leg]) for leg in range(2)]))
    lift = int(np.argmax(np.linalg.norm(feet[:, stepping, 1] - feet[0, stepping, 1], axis=-1) >= 1e-3))
    support = 1 - stepping
    points = np.concatenate([feet[:lift, support], motion.tips[:lift, support, None]], axis=1)
    worst = float(np.linalg.norm(points - points[0], axis=-1).max())
    assert worst <= 1e-5, f"{name}: the support foot moves {worst * 1000:.3f} mm through the start's weight shift (to frame {lift})"


def test_stops_on_the_path_end_without_overshoot(stop_walk, request: pytest.FixtureRequest) -> None:
    """The pelvis comes to rest within 15 cm of where the path stops, and never went past it to
    step back."""
    name, _, result, _ = stop_walk
    _known(request, "stop", name)
    rest = result.root[-1, [0, 2]]
    assert np.hypot(rest[0], rest[1] - WALK_M) <= 0.15, f"{name}: stopped at {rest}, the path at (0, {WALK_M})"
    assert result.root[:, 2].max() <= rest[1] + 0.01, (
        f"{name}: went {(result.root[:, 2].max() - rest[1]) * 100:.1f} cm past where it stopped"
    )


def test_start_and_stop_do_not_pop(stop_walk, request: pytest.FixtureRequest) -> None:
    """Pop ratio <= 3 at the start and at the stop: the largest per-frame second difference of any
    joint there over the 99th percentile of the steady walk's between them."""
    name, _, _, pos = stop_walk
    _known(request, "pop", name)
    d2 = second_differences(pos)
    start, walk_end = _walk_frames()
    steady = np.percentile(d2[start + 60 : walk_end - 15], 99)
    begins = _begins(pos)
    for label, window in (("start", d2[begins - 5 : begins + 50]), ("stop", d2[walk_end - 15 :])):
        assert window.max() / steady <= 3.0, f"{name}: {label} pop ratio {window.max() / steady:.1f}"


def test_the_start_moves_the_pelvis_only_forward(stop_walk) -> None:
    """From standing, through the weight shift and the start's first two steps, the pelvis never
    goes back along the path by more than 5 mm from the furthest it has come. RobotExpressive's
    went 32 cm back first and sad's 1.0 cm: the start's pelvis offset was eased over the first
    step alone, and their clip pelvises stall and surge within it."""
    name, _, result, pos = stop_walk
    switches = np.nonzero(np.diff(result.step) != 0)[0] + 1  # the first is the start's first step
    forward = result.root[_begins(pos) : switches[2], 2]  # the path runs along +Z
    back = float((np.maximum.accumulate(forward) - forward).max())
    assert back <= 0.005, f"{name}: the pelvis goes {back * 100:.1f} cm back"


def test_the_start_and_the_stop_keep_the_pelvis_up(stop_walk, request: pytest.FixtureRequest) -> None:
    """Through the start from standing and through the stop, the pelvis comes no more than 3 cm
    lower than the lower of the clip's own lowest and the steady walk's between them (issue 12's
    pelvis criterion). A first step from standing once took the CMU walker 41 cm down into a squat
    and up again: its plan counted the swinging foot as one still to be reached (and not the
    support foot) at the step's first pelvis extreme."""
    name, model, _, pos = stop_walk
    _known(request, "pelvis", name)
    height = pos[:, model.canon.pelvis, 1]
    start, walk_end = _walk_frames()
    floor = min(float(model.canon.world[1][:, model.canon.pelvis, 1].min()), float(height[start + 60 : walk_end - 15].min())) - 0.03
    begins = _begins(pos)
    for label, window in (("start", height[begins : begins + 50]), ("stop", height[walk_end - 15 :])):
        assert window.min() >= floor, f"{name}: through the {label} the pelvis is {100 * (floor + 0.03 - window.min()):.1f} cm below"


def test_steps_to_stop_and_to_speed(stop_walk, request: pytest.FixtureRequest) -> None:
    """At most two steps from 1.3 m/s to standing (steps counted from where the input stops), and
    the walk reaches the asked-for speed within two steps of the start."""
    name, _, result, _ = stop_walk
    _known(request, "steps", name)
    walk_end = round((STAND_S + WALK_M / SPEED) * FPS)
    switches = np.nonzero(np.diff(result.step) != 0)[0] + 1
    assert np.count_nonzero(switches >= walk_end) <= 2, f"{name}: {np.count_nonzero(switches >= walk_end)} steps to stop"
    # The first switch is the start's first step; over the step after two, the pelvis's mean
    # ground speed (its sway averaged out) is the asked-for speed.
    after_two, third = switches[2], switches[3]
    speed = np.linalg.norm(result.root[third, [0, 2]] - result.root[after_two, [0, 2]]) * FPS / (third - after_two)
    assert speed >= 0.9 * SPEED, f"{name}: {speed:.2f} m/s after two steps"


def _written_pelvis(spec: str, trajectory: Path) -> tuple[GaitModel, np.ndarray]:
    """The walk along the trajectory file from standing to standing, as ``gaitwalk synth`` writes
    it, read back from the glTF by tests/independent.py's reader: its model and (F, 2) the pelvis
    on the ground."""
    rel, _, animation = spec.partition(":")
    clip = None if rel == "bundled" else DATA / rel
    with tempfile.TemporaryDirectory() as tmp:
        _, model, positions = terrain_walks._written(clip, animation or None, trajectory, None, Path(tmp), "walk", stands=True)
    return model, positions[:, model.canon.pelvis][:, [0, 2]]


def _path_errors(spec: str, trajectory: Path) -> tuple[np.ndarray, float]:
    """The walk along the trajectory file as written (:func:`_written_pelvis`): the pelvis's
    distance on the ground from where the path is at each frame from 1.5 s after the path sets
    off to where it stops, less the lag the walking range costs (where the path asks more than
    the character can walk, synthesis clamps the speed and warns, so the walker falls behind by
    the distance it was not let walk); and its distance from the path's end when it has come to rest."""
    from gaitwalk.api import load_trajectory

    model, pelvis = _written_pelvis(spec, trajectory)
    path = load_trajectory(trajectory)
    t = np.arange(len(pelvis)) / FPS
    off = np.linalg.norm(pelvis - path.positions_at(np.minimum(t, path.duration)), axis=1)
    asked = np.linalg.norm(path.frame_velocities(FPS), axis=1)
    unwalkable = np.cumsum(np.maximum(0.0, asked - model.profile.speed_range[1])) / FPS
    late = np.maximum(0.0, off[: len(unwalkable)] - unwalkable)
    moving = np.nonzero(asked >= model.stand_speed)[0]
    end = path.positions_at(np.array([path.duration]))[0]
    return late[moving[0] + round(1.5 * FPS) : moving[-1]], float(np.linalg.norm(pelvis[-1] - end))


@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_a_start_begun_early_walks_on_time_and_stops_on_the_path_end(spec: str, request: pytest.FixtureRequest) -> None:
    """The default path (stand 2 s, 5 m straight, an arc, faster, stand 2 s), known ahead: its start
    begins early, so the walker keeps to the path in time (RMS <= 10 cm on the ground from 1.5 s
    after the path sets off; a start that waited trailed it by 1.1-1.6 m, 0.37 m RMS on the
    bundled walk) and comes to rest within 15 cm of the path's end after the arc. CesiumMan's
    legs walk up to 1.60 m/s and the path's last 5 m ask 1.8: it falls behind by the 0.63 m it
    was not let walk (0.20 m RMS counted from the path itself), no further."""
    _known(request, "on time", spec)
    from gaitwalk.api import default_trajectory_path

    off, end = _path_errors(spec, default_trajectory_path())
    rms = float(np.sqrt(np.mean(off**2)))
    assert rms <= 0.10 and end <= 0.15, f"{spec}: {rms:.3f} m RMS off the path, {end:.3f} m from its end"


@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_a_stop_after_a_corner_lands_on_the_path_end(spec: str, request: pytest.FixtureRequest) -> None:
    """A path that sets off at once (no time to start early), 4 m and a sharp corner left, 4 m:
    the start trails it, the corner is met late, and the walker steers back onto the path (it
    walked a parallel one and stopped 0.53 m off the point): it comes to rest within 15 cm of
    the path's end."""
    _known(request, "corner", spec)
    _, end = _path_errors(spec, Path(__file__).resolve().parents[1] / "configs/trajectories/corner.yaml")
    assert end <= 0.15, f"{spec}: came to rest {end:.3f} m from the path's end"


@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_a_start_begun_early_into_a_turn_keeps_to_the_path_and_stops_on_its_end(spec: str, request: pytest.FixtureRequest) -> None:
    """Stand 2 s, a 90 degree arc of 3 m radius at 1.1 m/s from the start on, stand 2 s: the start
    begun early runs the input ahead of its path along the start's way, and the walker's ramp
    steers onto where the path is, the path turning under it. Counted along the heading of the
    moment instead, that lead left the walker beside the path by up to 1.2 m (0.70-0.80 m RMS),
    and it came to rest 0.85-0.89 m from the path's end. It keeps within 0.15 m RMS of the path
    from 1.5 s after the path sets off, and comes to rest within 15 cm of its end."""
    _known(request, "turning start", spec)
    with tempfile.TemporaryDirectory() as tmp:
        trajectory = Path(tmp) / "arc.yaml"
        trajectory.write_text(
            "start: [-4.5, 0]\nheading: 0\nsegments:\n  - stand: 2\n  - arc: {angle: 90, radius: 3, speed: 1.1}\n  - stand: 2\n"
        )
        off, end = _path_errors(spec, trajectory)
    rms = float(np.sqrt(np.mean(off**2)))
    assert rms <= 0.15 and end <= 0.15, f"{spec}: {rms:.3f} m RMS off the path, {end:.3f} m from its end"


@pytest.mark.parametrize("trajectory", ["circle.yaml", "positions.csv"])
@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_a_stop_at_the_end_of_a_curve_lands_on_the_path_end(spec: str, trajectory: str, request: pytest.FixtureRequest) -> None:
    """Paths that curve on to their end (configs/trajectories): one circle of 1.5 m radius at
    1 m/s, and the weave of positions.csv, whose last 1.6 m bend by 64 degrees. The walker plans
    its stop from the way left along the curve and turns its braking steps toward the point:
    planned from the point's distance ahead along its heading, the circle's stop began 3.7 m of
    path before its end and came to rest 2.4-2.8 m from it (but musical's, 0.12 m); braking
    straight on, the weave's came to rest 0.24-0.39 m off it. It comes to rest within 15 cm of the
    path's end, and its pelvis never went more than 1 cm past its rest point, along the way it
    came to it from 0.5 m off."""
    _known(request, f"curve {trajectory}", spec)
    from gaitwalk.api import load_trajectory

    file = Path(__file__).resolve().parents[1] / "configs/trajectories" / trajectory
    _, pelvis = _written_pelvis(spec, file)
    path = load_trajectory(file)
    rest = pelvis[-1]
    end = float(np.linalg.norm(rest - path.positions_at(np.array([path.duration]))[0]))
    approach = np.nonzero(np.linalg.norm(pelvis - rest, axis=1) > 0.5)[0][-1]
    direction = (rest - pelvis[approach]) / np.linalg.norm(rest - pelvis[approach])
    past = float(((pelvis[approach:] - rest) @ direction).max())
    assert end <= 0.15 and past <= 0.01, f"{spec}: came to rest {end:.3f} m from the path's end, {past * 100:.1f} cm past its rest point"


@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_the_idle_sways_the_standing_pelvis_and_keeps_the_feet(spec: str) -> None:
    """``stand_idle`` (off by default): standing 8 s, the feet do not move at all, the pelvis sways
    and breathes (over 1 mm, under 1 cm each second, easing in from rest: accelerating under 5 %
    of its height a second squared); without it the pelvis is still."""
    from dataclasses import replace

    canon = clip_model(spec).canon
    path = Trajectory.from_segments([Stand(duration=8.0)])
    for idle in (True, False):
        model = build_model(canon, replace(load_profile(), stand_idle=idle))
        result = synthesize_trajectory(model, path, FPS)
        pos = result.clip.world()[1]
        feet, pelvis = _feet(model, pos), result.root
        assert np.abs(feet - feet[0]).max() <= 1e-9, f"{spec}: feet move {np.abs(feet - feet[0]).max() * 1000:.3f} mm (idle {idle})"
        if not idle:
            assert np.abs(pelvis - pelvis[0]).max() == 0.0, f"{spec}: the pelvis moves without the idle"
            continue
        second = round(FPS)
        each_second = [np.linalg.norm(pelvis[a : a + second] - pelvis[a], axis=1).max() for a in range(0, len(pelvis) - second, second)]
        assert 1e-3 < np.ptp(pelvis, axis=0).max() and max(each_second) <= 0.01, (
            f"{spec}: idle pelvis {np.round(each_second, 4)} m a second"
        )
        acceleration = np.linalg.norm(np.diff(pelvis, 2, axis=0), axis=1).max() * FPS**2
        assert acceleration <= 0.05 * pelvis[0, 1], f"{spec}: the idle jerks the pelvis at {acceleration:.3f} m/s^2"


@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_a_position_csv_that_stops_short_does_not_turn_the_standing_walker(spec: str, request: pytest.FixtureRequest) -> None:
    """Positions walking 1.3 m/s that stop short and stay put (a sharp corner in time): the path's
    velocities never point back (its curve ran 0.14 m/s backwards past the point, and the standing
    walker pivoted round to face that, 120 degrees, and stood turned), and the walker stands there
    still, facing the way it walked, its feet unmoved over the last 3 s of the 9 s there."""
    _known(request, "standing", spec)
    from gaitwalk.io.trajectory_file import parse_trajectory

    rows = "t, x, z\n" + "".join(f"{t / 10:g}, 0, {min(1.3 * t / 10, 5.2):g}\n" for t in range(0, 130))
    path = parse_trajectory(rows, "csv")
    assert path.frame_velocities(FPS)[:, 1].min() >= -1e-9
    model = clip_model(spec)
    result = synthesize_trajectory(model, path, FPS)
    all_feet = _feet(model, result.clip.world()[1])
    feet = all_feet[-round(3 * FPS) :]
    assert np.abs(feet - feet[0]).max() <= 1e-9, f"{spec}: feet move {np.abs(feet - feet[0]).max() * 1000:.1f} mm standing"
    # Facing the way it walked: each foot (ankle to toe) as it stood at the start, within 10 degrees.
    facing = [np.arctan2(*(all_feet[:, 2 * leg + 1] - all_feet[:, 2 * leg])[:, [0, 2]].T) for leg in range(2)]
    turned = [np.degrees(abs(np.angle(np.exp(1j * (f[-1] - f[0]))))) for f in facing]
    assert max(turned) <= 10.0, f"{spec}: stands turned {np.round(turned, 1)} degrees from the way it walked"


def test_online_stop_and_restart_and_the_past_is_kept() -> None:
    """Walker.update(dt, (0, 0)) stops the walker to standing and a later velocity starts it; a
    stop added in the future does not change a frame before it."""
    from gaitwalk.api import load_model

    model = load_model()

    def drive(zero_from: int, frames: int) -> np.ndarray:
        walker = Walker(model, (0.0, 0.0), 0.0, SPEED)
        roots = []
        for f in range(frames):
            v = (0.0, 0.0) if zero_from <= f < zero_from + 150 else (0.0, SPEED)
            roots.append(walker.update(1.0 / FPS, v).root)
        return np.array(roots)

    walking = drive(10_000, 400)
    stopping = drive(120, 400)
    np.testing.assert_array_equal(walking[:121], stopping[:121])
    standing = stopping[200:270]
    assert np.abs(standing - standing[0]).max() == 0.0
    assert stopping[-1, 2] - stopping[270, 2] > 1.0  # walks on


@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_walking_on_during_a_stop_does_not_pop(spec: str, request: pytest.FixtureRequest) -> None:
    """Online, a stop at each of three points of a step, and a velocity again 1 to 40 frames later
    (in a braking step, in the closing step, or as it ends): the walker walks on with a pop ratio
    <= 3 from the stop on, against the walk before it. A swing foot already coming down lands
    first: walking on re-planned it with a frame or two left, and the bundled walk's toe jumped
    0.25 m/frame^2 out of a braking step (a pop ratio of 5.5) and 0.29 out of the closing step,
    whose closing terms dropped out at once (7.5)."""
    _known(request, "walk on", spec)
    model = clip_model(spec)
    parents = model.canon.clip.skeleton.parents
    for stop_at in (95, 105, 115):
        for delay in range(1, 41, 3):
            walker = Walker(model, (0.0, 0.0), 0.0, SPEED)
            rots, trans = [], []
            for f in range(stop_at + delay + 120):
                go = not stop_at <= f < stop_at + delay
                pose = walker.update(1.0 / FPS, (0.0, SPEED) if go else (0.0, 0.0))
                rots.append(pose.rotations)
                trans.append(pose.translations)
            pos = forward_kinematics(parents, np.array(rots), np.array(trans))[1]
            d2 = second_differences(pos[:, np.isfinite(pos[0, :, 0])])
            steady = np.percentile(d2[30 : stop_at - 2], 99)
            label = f"{spec}: stop at {stop_at}, on {delay} frames later"
            assert d2[stop_at - 2 :].max() / steady <= 3.0, f"{label}: pop ratio {d2[stop_at - 2 :].max() / steady:.1f}"
            pelvis = pos[:, model.canon.pelvis, 2]
            assert pelvis[-1] - pelvis[stop_at + delay] > 1.0, f"{label}: does not walk on"


@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_a_go_as_the_walker_settles_starts_within_half_a_step(spec: str) -> None:
    """Online, a stop, and a velocity again 0 to 9 frames after the closing step has ended (the
    walker settling into standing): the start begins within half of the clip's mean step of the
    go, and nothing pops from the stop on (pop ratio <= 3 against the walk before). Settled first
    as a stop does, over a whole mean step, the bundled walk started 0.57 s after the go, CesiumMan
    1.0 s (its mean step)."""
    model = clip_model(spec)
    parents = model.canon.clip.skeleton.parents
    mean_step = float(np.mean(model.canon.step_durations))
    stop_at = 90
    for delay in (0, 3, 6, 9):
        walker = Walker(model, (0.0, 0.0), 0.0, SPEED)
        rots, trans = [], []
        go_at = start_at = None
        for f in range(stop_at + 150):
            go = f < stop_at or (go_at is not None and f >= go_at)
            pose = walker.update(1.0 / FPS, (0.0, SPEED) if go else (0.0, 0.0))
            rots.append(pose.rotations)
            trans.append(pose.translations)
            mode = walker.state.mode[0]
            if go_at is None and f > stop_at and mode == MODE_STAND:
                go_at = f + 1 + delay
            elif go_at is not None and start_at is None and f >= go_at and mode == MODE_START:
                start_at = f
        label = f"{spec}: go {delay} frames after the closing step"
        assert go_at is not None and start_at is not None, f"{label}: no start"
        assert (start_at - go_at) / FPS <= 0.5 * mean_step, (
            f"{label}: starts {(start_at - go_at) / FPS:.2f} s after the go (mean step {mean_step:.2f} s)"
        )
        pos = forward_kinematics(parents, np.array(rots), np.array(trans))[1]
        d2 = second_differences(pos[:, np.isfinite(pos[0, :, 0])])
        steady = np.percentile(d2[30 : stop_at - 2], 99)
        assert d2[stop_at - 2 :].max() / steady <= 3.0, f"{label}: pop ratio {d2[stop_at - 2 :].max() / steady:.1f}"


SPEED_STEPS = ((1.3, 0.6), (0.6, 1.3), (2.0, 1.3), (1.3, 2.0), (2.0, 0.5), (0.5, 2.0))
_MODELS: dict[str, GaitModel] = {}


def _cached_model(spec: str) -> GaitModel:
    if spec not in _MODELS:
        _MODELS[spec] = clip_model(spec)
    return _MODELS[spec]


@pytest.mark.parametrize("before, after", SPEED_STEPS)
@pytest.mark.parametrize("spec", ["bundled", *CLIPS])
def test_an_online_speed_step_anywhere_in_a_stride_does_not_pop(
    spec: str, before: float, after: float, request: pytest.FixtureRequest
) -> None:
    """Online, the velocity stepping from one walking speed to another at each frame of a stride
    (one walker per frame, 2 s after the walk began): the pop ratio (the largest second difference
    of any joint over the 99th percentile of all of them, issue 12) stays <= 3 over the whole walk.
    Re-planned with the swing foot a few frames from landing, the landing moved by the two steps'
    difference in length: on the bundled walk, 1.3 to 0.6 m/s, a pop ratio of 4.5 at the toe."""
    _known(request, f"speed step {before} to {after}", spec)
    warm, stride, after_s = 60, 45, 75  # frames: 45 is a stride at 0.5 m/s on every clip
    step_at = warm + np.arange(stride)
    frames = np.arange(warm + stride + after_s)[:, None]
    velocities = np.stack([np.zeros((len(frames), stride)), np.where(frames >= step_at, after, before)], axis=-1)
    positions, _ = crowd_positions(_cached_model(spec), velocities, FPS)
    for at, pos in zip(step_at, positions, strict=True):
        ratio = Q.pop_ratio(pos)
        worst = np.argmax(Q.second_differences(pos).max(axis=1)) + 1
        assert ratio <= 3.0, f"{spec}: {before} to {after} m/s at frame {at}: pop ratio {ratio:.2f} at frame {worst}"


def _stands_at(result, point: np.ndarray, seconds: float) -> bool:
    """Whether the walker stood (its pelvis moving under 0.5 mm a frame) for ``seconds`` with its
    pelvis within 15 cm of ``point`` (x, z)."""
    near = np.linalg.norm(result.root[:, [0, 2]] - point, axis=1) <= 0.15
    still = np.r_[False, np.linalg.norm(np.diff(result.root, axis=0), axis=1) < 5e-4]
    run = 0
    for flag in near & still:
        run = run + 1 if flag else 0
        if run >= seconds * FPS:
            return True
    return False


def _csv_positions(t: float) -> float:
    """z of a path walking 1.3 m/s, braking at 1.3 m/s² to stay put at z = 8 m from 6.65 s to 8.5 s,
    then walking on the same way (eased, so that the file's differenced velocities do not swing
    backwards at the corners)."""
    brake = 7.35 / 1.3
    if t <= brake:
        return 1.3 * t
    if t <= brake + 1.0:
        return 7.35 + 1.3 * (t - brake) - 0.65 * (t - brake) ** 2
    if t <= 8.5:
        return 8.0
    if t <= 9.5:
        return 8.0 + 0.65 * (t - 8.5) ** 2
    return 8.65 + 1.3 * (t - 9.5)


@pytest.mark.parametrize(
    "text, kind",
    [
        ("segments:\n  - straight: {length: 8, speed: 1.3}\n  - stand: 2\n  - straight: {length: 3}\n", "yaml"),
        ("segments:\n  - straight: {length: 8, speed: 1.3}\n  - wait: 2\n  - straight: {length: 3}\n", "yaml"),
        ("segments:\n  - straight: {length: 8, speed: 1.3}\n  - stop: true\n  - stop: false\n  - straight: {length: 3}\n", "yaml"),
        (
            "t, x, z\n" + "".join(f"{t / 10:g}, 0, {_csv_positions(t / 10):g}\n" for t in range(0, 128)),
            "csv",
        ),
        ("t, vx, vz\n" + "".join(f"{t / 10:g}, 0, {1.3 if t < 62 or t > 81 else 0.0:g}\n" for t in range(0, 105)), "csv"),
    ],
    ids=["stand", "wait", "stop", "positions_stay_put", "velocity_zeros"],
)
def test_every_way_a_file_says_stand_stops_the_walker_there(text: str, kind: str) -> None:
    """A ``stand:``/``wait:``/``stop: true`` segment, position rows that stay put, and zero
    velocity rows each stop the walker to standing on the point where the path rests (about
    (0, 8): far enough on for the walker to have caught up with the path after its start), and it
    walks on afterwards."""
    from gaitwalk.api import load_model
    from gaitwalk.io.trajectory_file import parse_trajectory

    path = parse_trajectory(text, kind)  # type: ignore[arg-type]
    speeds = np.linalg.norm(path.frame_velocities(FPS), axis=1)
    rest = path.positions_at(path.frame_times(FPS)[np.nonzero(speeds < 0.01)[0][0]])
    result = synthesize_trajectory(load_model(), path, FPS)
    assert _stands_at(result, rest, 0.1 if "stop" in text else 0.5), f"no standing still near {rest}"
    assert result.root[-1, 2] > rest[1] + 2.5  # and on


@pytest.mark.parametrize("turn_deg, speed", [(90.0, 0.02), (180.0, 0.02), (-120.0, SPEED)])
def test_turns_on_the_spot_with_pivot_steps(turn_deg: float, speed: float) -> None:
    """A heading change while standing (a velocity too slow to walk, or a start that turns) is
    turned with pivot steps of 45-90 degrees, the planted foot still and the feet never crossing;
    the walker ends facing the new heading (and with a start, walks off along it)."""
    from gaitwalk.api import load_model

    model = load_model()
    legs = model.canon.legs
    left = int(model.left_leg)
    walker = Walker(model, (0.0, 0.0), 0.0, 0.0)
    heading = np.radians(turn_deg)
    feet, contacts, standing = [], [], []
    for _ in range(150):
        pose = walker.update(1.0 / FPS, (speed * np.sin(heading), speed * np.cos(heading)))
        world = forward_kinematics(model.canon.clip.skeleton.parents, pose.rotations[None], pose.translations[None])[1][0]
        feet.append(world[[legs[0, 2], legs[0, 3], legs[1, 2], legs[1, 3]]][:, [0, 2]])
        contacts.append(pose.contacts.copy())
        standing.append(walker.state.mode[0] == MODE_STAND)
    walked = feet[-1][0] - feet[0][0]
    pivoting = int(np.argmin(standing)) if not all(standing) else len(standing)  # the frames before any start
    feet, contacts = np.array(feet[:pivoting]), np.array(contacts[:pivoting])
    facing = [np.arctan2(*(feet[:, 2 * leg + 1] - feet[:, 2 * leg]).T) for leg in range(2)]  # toe from ankle
    planted = contacts.all(axis=2)  # (F, 2) both joints of a foot down
    # The planted foot stays put through each pivot step; the lifted one turns 45-90 degrees a step.
    turns = []
    for leg in range(2):
        for a, b in contact_runs(~planted[:, leg]):
            if b + 1 < len(feet) and planted[b + 1, leg]:
                turns.append(np.degrees(abs(np.angle(np.exp(1j * (facing[leg][b + 1] - facing[leg][max(a - 1, 0)]))))))
                support = planted[a:b, 1 - leg]
                other = feet[a:b, 2 * (1 - leg) : 2 * (1 - leg) + 2][support]
                assert support.all() and np.abs(other - other[0]).max() <= 1e-3, "the support foot moved during a pivot step"
    assert turns and all(40.0 <= t <= 90.5 for t in turns), f"pivot steps of {np.round(turns, 1)} degrees"
    # Never crossing: the left ankle stays to the left of the right one, seen along the stance's
    # heading (between the two feet's).
    right = 1 - left
    along = np.angle(np.exp(1j * facing[0]) + np.exp(1j * facing[1]))
    lateral = np.stack((np.cos(along), -np.sin(along)), axis=1)  # the walker's left at heading h
    assert np.all(np.sum((feet[:, 2 * left] - feet[:, 2 * right]) * lateral, axis=1) > 0.0)
    if speed < SPEED:
        for leg in range(2):
            assert np.degrees(abs(np.angle(np.exp(1j * (facing[leg][-1] - heading))))) < 3.0
    else:
        assert np.degrees(abs(np.angle(np.exp(1j * (np.arctan2(*walked) - heading))))) < 10.0


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.sampled_from([0.0, 0.0, 0.02, 0.7, 1.3, 1.9]), st.floats(-3.2, 3.2), st.floats(0.3, 3.0)),
        min_size=2,
        max_size=6,
    )
)
@example([(1.9, 0.0, 1.0), (0.7, 2.0, 1.0), (0.0, 0.0, 3.0)])  # a sharp turn slowing down leaves it behind at the stop
# A closing step begun all but still, after a reversal:
@example([(0.0, -2.49, 2.03), (1.3, -2.15, 2.74), (0.7, 1.1, 1.87), (0.7, -1.86, 1.61), (0.0, 0.0, 3.0)])
def test_random_stops_and_starts_keep_every_promise(schedule: list[tuple[float, float, float]]) -> None:
    """Random sequences of standing, slow turning and walking, online: nothing is non-finite, a
    planted foot never slides more than 1 mm, and 2.5 s into a stand the walker stands still."""
    model = _stress_model()
    velocity, stands = [], []
    for speed, heading, seconds in schedule:
        frames = round(seconds * FPS)
        if speed == 0.0 and seconds >= 2.5:
            stands.append((len(velocity) + round(2.5 * FPS) - 5, len(velocity) + frames))
        velocity += [(speed * np.sin(heading), speed * np.cos(heading))] * frames
    state = initial_state(model, np.zeros((1, 2)), np.zeros(1), np.zeros(1))
    result = run(model, state, 1.0 / FPS, np.array(velocity)[None], 0)
    pos = forward_kinematics(model.canon.clip.skeleton.parents, result.rotations[0], result.translations[0])[1]
    assert np.all(np.isfinite(pos))
    legs = model.canon.legs
    for leg in range(2):
        for column, joint in ((0, legs[leg, 2]), (1, legs[leg, 3])):
            for a, b in contact_runs(result.contacts[0, :, leg, column]):
                assert np.linalg.norm(pos[a : b + 1, joint] - pos[a, joint], axis=1).max() <= 1e-3
    for a, b in stands:
        assert np.abs(pos[a:b] - pos[a]).max() <= 1e-9, "not standing still 2.5 s into a stand"


_STRESS_MODEL: list[GaitModel] = []


def _stress_model() -> GaitModel:
    if not _STRESS_MODEL:
        from gaitwalk.api import load_model

        _STRESS_MODEL.append(load_model())
    return _STRESS_MODEL[0]


def test_check_reports_starts_stops_and_stillness(tmp_path: Path) -> None:
    """``gaitwalk check`` on the default synth (stand 2 s, walk, stand 2 s at the path's end):
    two stands, one start, one stop in at most 3 steps (from 1.8 m/s), 0 mm of foot movement
    standing, and the stop error against the trajectory under 15 cm; a walk that never stands
    (--no-start-standing --no-stop on a path without stands) reports none."""
    import json

    from typer.testing import CliRunner

    from gaitwalk.api import default_trajectory_path
    from gaitwalk.cli.app import app

    runner = CliRunner()
    out = tmp_path / "walk.glb"
    assert runner.invoke(app, ["synth", "-o", str(out)]).exit_code == 0
    checked = runner.invoke(app, ["check", str(out), "--json", "--trajectory", str(default_trajectory_path())])
    assert checked.exit_code == 0, checked.output
    report = json.loads(checked.stdout)[0]["standing"]
    assert (report["stands"], report["starts"], report["stops"]) == (2, 1, 1)
    assert report["steps_to_stop"][0] <= 3 and report["stop_error_m"][0] < 0.15
    assert report["feet_still_mm"] < 0.01 and report["pelvis_still_cm"] < 1.0
    circle = tmp_path / "circle.yaml"
    circle.write_text("segments:\n  - arc: {angle: 360, radius: 2, speed: 1.2}\n")
    walking = tmp_path / "circle.glb"
    assert runner.invoke(app, ["synth", "--trajectory", str(circle), "--no-start-standing", "--no-stop", "-o", str(walking)]).exit_code == 0
    report = json.loads(runner.invoke(app, ["check", str(walking), "--json"]).stdout)[0]["standing"]
    assert (report["stands"], report["starts"], report["stops"]) == (0, 0, 0)
