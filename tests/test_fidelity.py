"""Issue 12 items 2, 3 and (planted feet) 4 on every shared real clip and the bundled walk: the canonical clip is the
source window up to prepare's documented corrections, and a walk synthesised from it at the clip's
own speed on a straight line is that window again, cycle after cycle. The source is read by the
independent readers (tests/independent.py), never by our FK; tests/source_window.py says what is
compared and what is allowed for."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import source_window
from gaitwalk.api import bundled_clip_path, synthesize_trajectory
from gaitwalk.cli.check import end_sites
from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import ANKLE, KNEE, THIGH, TOE, CanonicalClip, to_character
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.prep import prepare
from gaitwalk.gaitlib.synthesize import Synthesis, synthesize
from gaitwalk.gaitlib.trajectory import Arc, Straight, Trajectory, Waypoints
from gaitwalk.io.clips import read_clip
from gaitwalk.io.export import write_clip
from gaitwalk.io.profile_file import load_profile
from gaitwalk.io.trajectory_file import load_trajectory
from independent import Array, WorldPositions, bvh_world_positions, gltf_loop_period, world_positions
from walk_metrics import contact_runs

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
# RobotExpressive, an in-place keyframed cycle, gets its travel rebuilt from feet that slide under
# the body; prepare moves its feet by the slides and the feet off the shins it reports (item 2).
# Item 3 cannot hold for it as it stands: its clip speed, 3.1 m/s (Froude 0.64, its take in the
# air between its steps), is beyond the profile's 2.69, so its walk "at the clip's speed" runs at
# 0.87 of it and falls out of phase with the take (the comparison reads joints metres off);
# nor do the slower and faster walks, which set it against the take at its own speed.
# (CesiumMan's keyframed feet sink 6-9 mm into the floor mid-stance; stood on the floor, its knees
# keep the take's bend, the pelvis rising and falling to fit: canonicalize.py's _knee_keeping_drop.)
ROBOT = "gltf/RobotExpressive.glb:Walking"
BEYOND_THE_PROFILE = pytest.mark.xfail(strict=True, reason="issue 12: its clip speed, 3.1 m/s, is beyond the profile's 2.69")
# Its walk, read at its keys and tiled every 23/24 s, is the take to 1 cm; its right ankle (a
# virtual one on the shin's tail, pointed at the keyed foot on every frame) tops out where the
# keyed foot does, to 0.1 mm, but stands 5.1 mm lower (2.8 mm the shin's tail below the keyed foot
# in stance, 2.3 mm the stance pinned at its lowest), so it peaks 734 mm above where it stands to
# the take's 729, past the 5 mm allowed.
ROBOT_ANKLE_STANDS_LOW = pytest.mark.xfail(
    strict=True, reason="issue 12: its right ankle peaks 734 mm above where it stands, the take's 729"
)
SHARED = (
    [
        *(f"bvh/{name}" for name in sorted(p.name for p in (DATA / "bvh").glob("*.bvh"))),
        "gltf/CesiumMan.glb",
        "gltf/RobotExpressive.glb:Walking",
        "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb",
    ]
    if DATA.exists()
    else []
)
FPS = 30.0


def _load(spec: str) -> tuple[Path, str | None]:
    rel, _, animation = spec.partition(":")
    return (bundled_clip_path() if rel == "bundled" else DATA / rel), animation or None


@pytest.fixture(scope="module", params=["bundled", *SHARED])
def prepared(request: pytest.FixtureRequest):
    path, animation = _load(request.param)
    loaded = read_clip(path, animation=animation)
    result = prepare(loaded.clip)
    return request.param, result, source_window.window(path, animation, loaded, result)


def test_canonical_clip_is_the_source_window(prepared, request: pytest.FixtureRequest) -> None:
    """Item 2: joints within 1 cm RMS and 2.5 cm of the take beyond what the seam's cross-fade
    moves them, feet within their reported slide + 5 mm, knees within 3 degrees, swing ankle
    peaks within 5 mm."""
    name, result, win = prepared
    if name == ROBOT:
        request.applymarker(ROBOT_ANKLE_STANDS_LOW)
    canon = result.canonical
    positions = to_character(canon.clip, canon.virtual).world()[1]
    phase = np.arange(canon.clip.num_frames) / canon.clip.fps
    failures = source_window.against(win, positions, phase).failures()
    assert not failures, f"{name}: " + "; ".join(failures)


@pytest.mark.skipif(not DATA.exists(), reason="needs the shared clips")
def test_a_two_step_loop_is_one_canonical_cycle() -> None:
    """RobotExpressive's walk is a loop of two steps: its canonical clip, from leg 0's initial
    contact to its next, lasts the take's loop period as its keys say (tests/independent.py: their
    span, the last key repeating the first), as every lap of the tiled take is one period."""
    path, animation = _load(ROBOT)
    canon = prepare(read_clip(path, animation=animation).clip).canonical
    assert canon.duration == pytest.approx(gltf_loop_period(path, animation), abs=1e-3)


def test_the_feet_off_the_shins_are_the_takes(prepared) -> None:
    """prepare's ``foot_off_shin_mm``, the correction the comparison above allows an IK rig's feet,
    is how far the take's keyed feet lie from a rigid shin over the window, read by the independent
    reader (within 1 mm); a leg whose shin carries its foot reports none."""
    name, result, win = prepared
    reported = {s["leg"]: s["mm"] for s in result.report.foot_off_shin_mm}
    canon = result.canonical
    take = win.source_at(win.take_times(np.arange(canon.clip.num_frames) / canon.clip.fps))
    off = win.off_shins(take).max(axis=0) * 1000.0
    sides = (result.report.leg0, "left" if result.report.leg0 == "right" else "right")
    for k, side in enumerate(sides):
        if win.shins[k] is None:
            assert side not in reported, f"{name}: the {side} foot, carried by its shin, reported {reported.get(side)} mm off it"
        else:
            assert reported[side] == pytest.approx(off[k], abs=1.0), f"{name}: the {side} foot off its shin"


# Every shared clip whose toes have a tip (a BVH End Site, or one child joint).
TIPPED = ["bundled", *SHARED]


@dataclass(frozen=True)
class _ToeTips:
    """Leg 0's toe joint and toe tip (its End Site, or its one child joint) on every canonical frame:
    ours (the canonical clip's FK) and the take's (the independent reader), with the clip and its
    source window."""

    canon: CanonicalClip
    window: source_window.Window
    ours_toe: Array
    ours_tip: Array
    take_toe: Array
    take_tip: Array


def _leg0_toe_tips(spec: str) -> _ToeTips | None:
    """Leg 0's toe and tip, ours and the take's (see :class:`_ToeTips`); None when its toe has no tip."""
    path, animation = _load(spec)
    loaded = read_clip(path, animation=animation)
    result = prepare(loaded.clip)
    win = source_window.window(path, animation, loaded, result)
    canon = result.canonical
    character = to_character(canon.clip, canon.virtual)
    rot, pos = character.world()
    times = win.take_times(np.arange(canon.clip.num_frames) / canon.clip.fps)
    take = win.source_at(times)
    sites = end_sites(path) if path.suffix.lower() == ".bvh" else {}
    toe = int(win.legs[0, TOE])
    name = character.skeleton.names[toe]
    children = np.flatnonzero(character.skeleton.parents == toe)
    if name in sites:
        tip = bvh_world_positions(path, times).of([f"{name} End Site"])[:, 0]
        take_tip = quat.rotate(win.placement.rotation, tip * win.placement.scale) + win.placement.translation
        ours_tip = pos[:, toe] + quat.rotate(rot[:, toe], np.asarray(sites[name]) * result.report.scale)
    elif len(children) == 1:
        take_tip, ours_tip = take[:, children[0]], pos[:, children[0]]
    else:
        return None
    return _ToeTips(canon, win, pos[:, toe], ours_tip, take[:, toe], take_tip)


@pytest.mark.parametrize("spec", TIPPED)
def test_a_pinned_toe_lies_as_the_takes_does(spec: str) -> None:
    """The cleaning turns a foot about its pinned toe through heel-off; the toe segment stays where
    the take has it on the floor. On every canonical frame on which leg 0's toe is pinned and the
    seam's cross-fade does not reach, its toe segment (the toe joint to its End Site, or to its one
    child joint, where that has a length) points where the take's does, read by the independent
    reader, within 0.5 degree. Turning with the foot, CMU 131's was up to 3 degrees off and its
    tip dipped 8 mm lower than the take's at toe-off. (Leg 1 stands across the seam, where the
    loop closure places its foot from the take's two cycles: the bundled walk's right toe is 3
    degrees off the take's there, as it was before.)"""
    tips = _leg0_toe_tips(spec)
    if tips is None:
        pytest.skip(f"{spec}: no toe with a tip")
    toe = int(tips.window.legs[0, TOE])
    take_segment, ours_segment = tips.take_tip - tips.take_toe, tips.ours_tip - tips.ours_toe
    frames = tips.canon.contacts[:, 0, 1] & (tips.window.shares[:, toe] == 0.0) & (np.linalg.norm(take_segment, axis=1) > 1e-3)
    if not frames.any():
        pytest.skip(f"{spec}: no pinned toe frame beyond the seam")
    a, b = take_segment[frames], ours_segment[frames]
    cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    turned = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    assert turned.max() <= 0.5, f"{spec}: leg 0's pinned toe segment {turned.max():.2f} deg off the take's"


@pytest.mark.parametrize("spec", TIPPED)
def test_a_flat_foot_rests_its_toe_tip_where_the_take_does(spec: str) -> None:
    """While leg 0's whole foot is pinned flat, beyond the seam's cross-fade, its toe tip comes down
    at least as low as the take's does over the same frames, read by the independent reader, to
    within 0.1 mm: the toe stands where the take's is when its foot lies on the floor. A take that
    rocks its foot up mid-stance has its tip down only for a moment; pinned at the bottom of its
    contact (a low quantile of its heights), CMU 131's toe stood 0.8 mm above that and its tip never
    came down to where the take's rests, so a swing's dips and clearance, measured from where the
    tip stands, read 0.8 mm worse than the take's."""
    tips = _leg0_toe_tips(spec)
    if tips is None:
        pytest.skip(f"{spec}: no toe with a tip")
    toe = int(tips.window.legs[0, TOE])
    flat = tips.canon.contacts[:, 0, 0] & tips.canon.contacts[:, 0, 1] & (tips.window.shares[:, toe] == 0.0)
    if not flat.any():
        pytest.skip(f"{spec}: no flat foot frame beyond the seam")
    ours, take = float(tips.ours_tip[flat, 1].min()), float(tips.take_tip[flat, 1].min())
    assert ours <= take + 1e-4, f"{spec}: leg 0's toe tip rests {1000 * ours:.2f} mm up, the take's {1000 * take:.2f}"


def test_synthesis_at_the_clip_speed_is_the_source_window(prepared, request: pytest.FixtureRequest) -> None:
    """Item 3: three cycles walked at the clip's own speed on a straight line, at 30 fps, against
    the take at the same phase (the walker starts at the window's first initial contact and, at
    the clip's speed, plays the clip at its own rate)."""
    name, result, win = prepared
    if name == ROBOT:
        request.applymarker(BEYOND_THE_PROFILE)
    model = build_model(result.canonical, load_profile())
    cycles = 3
    frames = round(cycles * result.canonical.duration * FPS)
    velocity = np.zeros((1, frames, 2))
    velocity[0, :, 1] = result.canonical.speed
    walk = synthesize(model, velocity, FPS, np.zeros((1, 2)), np.zeros(1))[0]
    motion = to_character(walk.clip, model.canon.virtual)
    shown = min(motion.num_frames, frames)
    phase = np.arange(shown) / FPS
    failures = source_window.against(win, motion.world()[1][:shown], phase).failures()
    assert not failures, f"{name}: " + "; ".join(failures)


OFF_SPEED_WALKS = [(spec, factor) for spec in ["bundled", *SHARED] if spec != ROBOT for factor in (0.6, 1.5)]


def _standing_height(heights: np.ndarray) -> float:
    """The height a joint stands at: the one most of its lower half shares (to 0.5 mm; a planted
    joint holds one height for a whole contact, a swing passes through), refined by the median."""
    low = heights[heights <= np.median(heights)]
    bins = np.round(low / 0.0005)
    values, counts = np.unique(bins, return_counts=True)
    mode = values[np.argmax(counts)] * 0.0005
    return float(np.median(low[np.abs(low - mode) <= 0.0005]))


def _straight_walk(canon: CanonicalClip, factor: float, tmp_path: Path) -> tuple[float, Synthesis, WorldPositions]:
    """A walk from ``canon`` 8 s straight at ``factor`` times its speed (clamped to the profile's
    range), written to BVH and read back by the independent reader: the speed, the walk and the
    reading."""
    model = build_model(canon, load_profile())
    speed = float(np.clip(factor * model.canon.speed, *model.profile.speed_range))
    walk = synthesize_trajectory(
        model, Trajectory.from_segments([Straight(duration=8.0, speed=speed)]), FPS, start_standing=False, stop=False
    )
    file = tmp_path / "walk.bvh"
    write_clip(to_character(walk.clip, model.canon.virtual), file)
    return speed, walk, bvh_world_positions(file)


def _interior_drift(track: np.ndarray) -> float:
    """The most a joint's track (F, 3) slides over a contact's interior (mm), its standing height
    found from the track alone (_standing_height)."""
    return max(Q.interior_drifts_mm(track, _standing_height(track[:, 1])), default=0.0)


@pytest.mark.parametrize(("spec", "factor"), OFF_SPEED_WALKS)
def test_planted_feet_hold_still_slower_and_faster_than_the_clip(spec: str, factor: float, tmp_path: Path) -> None:
    """Item 4's planted drift: walked straight at 0.6x and 1.5x the clip's speed (clamped to the
    profile's range), written to BVH and read back by the independent reader, each ankle and toe
    moves at most 1 mm along the floor over the interior frames of each contact (frames in which
    it, and the frames before and after it, are within 3 mm of the height at which it stands,
    found from the file alone: _standing_height). Slower walks sample the clip's
    landings and heel-offs more densely, which is where a foot skimming the floor shows.
    (RobotExpressive's feet are IK-rig virtual joints that a BVH of its skeleton does not carry;
    benchmarks/fidelity.py measures them.)"""
    path, animation = _load(spec)
    canon = prepare(read_clip(path, animation=animation).clip).canonical
    speed, _, read = _straight_walk(canon, factor, tmp_path)
    names = canon.clip.skeleton.names
    worst, where = 0.0, ""
    for leg in canon.legs:
        for joint in leg[2:]:
            drift = _interior_drift(read.of([names[joint]])[:, 0])
            if drift > worst:
                worst, where = drift, names[joint]
    assert worst <= 1.0, f"{spec} at {speed:.2f} m/s: {where} drifts {worst:.2f} mm over a contact's interior"


@pytest.mark.parametrize(("spec", "factor"), OFF_SPEED_WALKS)
def test_a_planted_toe_holds_still_between_the_clips_frames(spec: str, factor: float, tmp_path: Path) -> None:
    """Walked straight at 0.6x and 1.5x the clip's speed, so the walker samples the clip between its
    frames, written to BVH and read back by the independent reader, a toe moves at most 0.12 mm
    over each run of frames in which the walk reports it planted, the edges included (the kernel
    puts a toe-only foot's ankle a foot's length from the planted toe: interpolated between two
    frames of a heel turning up, the ankle cut inside its arc about the toe, and the toe joint went
    past its pin, 0.13-1.0 mm, into the floor). (RobotExpressive's toes are IK-rig virtual joints
    that a BVH of its skeleton does not carry.)"""
    path, animation = _load(spec)
    canon = prepare(read_clip(path, animation=animation).clip).canonical
    speed, walk, read = _straight_walk(canon, factor, tmp_path)
    names = canon.clip.skeleton.names
    for leg in range(2):
        toe = read.of([names[canon.legs[leg, 3]]])[:, 0]
        for a, b in contact_runs(walk.contacts[:, leg, 1]):
            moved = float(np.linalg.norm(toe[a : b + 1] - toe[a], axis=-1).max()) * 1000.0
            assert moved <= 0.12, (
                f"{spec} at {speed:.2f} m/s: {names[canon.legs[leg, 3]]} moves {moved:.3f} mm over frames {a}-{b}, planted"
            )


@pytest.mark.parametrize("spec", ["bundled", *SHARED])
def test_the_loop_closure_leaves_planted_feet_as_still_as_the_take(spec: str, tmp_path: Path) -> None:
    """Item 1: prepare moves a planted foot no further than the take itself moves it. Walked
    straight at the clip's own speed, written to BVH and read back by the independent reader, no
    ankle or toe slides over a contact's interior (as item 4 measures it) more than 1 mm beyond the
    most the take's same joint slides over the window (the independent reader of the source). CMU
    131_01's two cycles place its right foot 68 mm and 31 degrees apart, and the loop's seam falls
    in that foot's stance: cross-faded there, its toe swept 40 mm sideways on the floor, where the
    take's slides 17 mm forward."""
    path, animation = _load(spec)
    loaded = read_clip(path, animation=animation)
    result = prepare(loaded.clip)
    canon = result.canonical
    win = source_window.window(path, animation, loaded, result)
    take = win.source_at(win.take_times(np.arange(canon.clip.num_frames) / canon.clip.fps))
    _, _, read = _straight_walk(canon, 1.0, tmp_path)
    for leg in win.legs:
        for joint in leg[2:]:
            name = win.names[joint]
            slid, mine = _interior_drift(take[:, joint]), _interior_drift(read.of([name])[:, 0])
            assert mine <= slid + 1.0, f"{spec}: {name} slides {mine:.1f} mm over a contact's interior, the take's {slid:.1f} mm"


@dataclass(frozen=True)
class _AgainstTheTake:
    """A walk synthesised from a clip, written to BVH and read back by the independent reader
    (``ours``), beside the take over the window prepare chose and 0.6 of it on each side, as
    gaitwalk check's reference walk (``take``: (F, J, 3) in canonical space, at ``take_fps``);
    ``ratio``: the walk's speed over the clip's."""

    ours: WorldPositions
    take: np.ndarray
    take_fps: float
    window: source_window.Window
    ratio: float

    def joints(self, columns: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """The window's joints ``columns`` (canonical skeleton indices): ours (F, K, 3) and the take's."""
        return self.ours.of([self.window.names[c] for c in columns]), self.take[:, columns]


def _against_the_take(spec: str, factor: float, turn: bool, tmp_path: Path) -> _AgainstTheTake:
    """A walk at ``factor`` times the clip's speed (clamped to the profile's range), 8 s straight or
    (``turn``) 2 m straight, half a circle of 2.5 m radius and 2 m straight, beside the take."""
    path, animation = _load(spec)
    loaded = read_clip(path, animation=animation)
    result = prepare(loaded.clip)
    canon = result.canonical
    model = build_model(canon, load_profile())
    speed = float(np.clip(factor * canon.speed, *model.profile.speed_range))
    if turn:
        trajectory = Trajectory.from_segments([Straight(length=2.0, speed=speed), Arc(angle_deg=180.0, radius=2.5), Straight(length=2.0)])
    else:
        trajectory = Trajectory.from_segments([Straight(duration=8.0, speed=speed)])
    walk = synthesize_trajectory(model, trajectory, FPS, start_standing=False, stop=False)
    file = tmp_path / "walk.bvh"
    write_clip(to_character(walk.clip, canon.virtual), file)
    win = source_window.window(path, animation, loaded, result)
    margin = Q.REFERENCE_MARGIN * (win.end - win.start)
    frames = world_positions(path, animation=animation).times - (win.first_key if path.suffix.lower() != ".bvh" else 0.0)
    frames = frames[(frames >= win.start - margin) & (frames <= win.end + margin)]
    take_fps = 1.0 / float(np.median(np.diff(frames)))
    return _AgainstTheTake(bvh_world_positions(file), win.source_at(frames), take_fps, win, speed / float(canon.speed))


def _knees_against_the_take(spec: str, factor: float, turn: bool, tmp_path: Path) -> tuple[float, float, float, float]:
    """The knees' peak acceleration of a walk (see :func:`_against_the_take`) and its pop ratio,
    the take's knees' peak acceleration, and the walk's speed over the clip's."""
    walk = _against_the_take(spec, factor, turn, tmp_path)
    mine, theirs = walk.joints([int(leg[KNEE]) for leg in walk.window.legs])
    return Q.peak_acceleration(mine, FPS), Q.pop_ratio(walk.ours.positions), Q.peak_acceleration(theirs, walk.take_fps), walk.ratio


@pytest.mark.parametrize("spec", ["bundled", *SHARED])
def test_knees_turn_as_smoothly_as_they_walk(spec: str, tmp_path: Path) -> None:
    """Item 4 on a turn at the clip's speed: the knees' peak acceleration is at most 1.5 times the
    take's own. A support leg the turn asks a few mm longer than its clip's (the lean and the
    pelvis turning over the support foot carry the hip aside) where the clip's knee is nearly
    straight took it in the knee: CesiumMan's went 12.6 to 0.8 degrees in a frame (29.3 m/s²
    against the take's 14.7), bandai1 musical's stayed straight through late stance (61.9 against
    36.4)."""
    mine, _, theirs, _ = _knees_against_the_take(spec, 1.0, True, tmp_path)
    assert mine <= 1.5 * theirs, f"{spec}: the knees peak at {mine:.1f} m/s² on the turn, the take's at {theirs:.1f}"


def _knee_flexions(walk: _AgainstTheTake) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per leg, the knee flexion (degrees, 0 straight) of our walk and of the take."""
    flexions = []
    for leg in walk.window.legs:
        mine, theirs = walk.joints([int(leg[THIGH]), int(leg[KNEE]), int(leg[ANKLE])])
        flexions.append(tuple(Q.knee_flexion_deg(p[:, 0], p[:, 1], p[:, 2]) for p in (mine, theirs)))
    return flexions


@pytest.mark.parametrize(("factor", "turn"), [(0.6, False), (1.0, False), (1.5, False), (1.0, True)], ids=["0.6x", "1x", "1.5x", "turn"])
@pytest.mark.parametrize("spec", ["bundled", *SHARED])
def test_no_knee_locks_straight(spec: str, factor: float, turn: bool, tmp_path: Path) -> None:
    """Item 4's locked knee, straight at 0.6x, 1x and 1.5x the clip's speed (clamped to the
    profile's range) and on the 2.5 m turn, read back by the independent reader: a knee the take
    bends (its least flexion more than quality.PINNED_DEG) never comes within PINNED_DEG of
    straight; at the clip's speed and on the turn no knee straightens more than 3 degrees past the
    take's least. The legs' reach was a centimetre past the clip's own, and a leg bearing part of
    its weight was asked for more than it has: CesiumMan's knees sat straight at 0.6x, 1.5x and on
    the turn, RobotExpressive's on the turn, and bandai2 active's went more than 3 degrees past its
    take's on the turn."""
    walk = _against_the_take(spec, factor, turn, tmp_path)
    for k, (mine, theirs) in enumerate(_knee_flexions(walk)):
        if theirs.min() > Q.PINNED_DEG:
            straight = float(np.mean(mine <= Q.PINNED_DEG))
            assert straight == 0.0, f"{spec}: leg {k}'s knee straight in {straight:.0%} of the frames, the take's {theirs.min():.1f} deg"
        if factor == 1.0:
            assert mine.min() >= theirs.min() - 3.0, f"{spec}: leg {k}'s knee down to {mine.min():.1f} deg, the take's {theirs.min():.1f}"


# Not yet met (issue 12, open). RobotExpressive's lowest pelvis on the turn is at its outer leg's
# initial contact: the 16 degree lean has it 5.0 cm under the straight walk's at that phase, and the
# reach limit 6.5 cm more for the landing leg (asked 1.585 m, it reaches 1.527; the plan's landing
# drop leaves the lean out, so the reach limit takes it in the last frames: the pelvis comes down
# 8.6 cm in one). The turn cannot quicken its steps: at 2.69 m/s it already steps at the profile's
# quickest. (Its outer support foot lifting in the flight phase, still counted as bearing, has the
# pelvis up to 24 cm lowered and then rising 15 cm in a frame, but at the flight's top, 5 cm and
# more above this lowest.)
ROBOT_TURN_PELVIS = "issue 12: 8.4 cm below the take's lowest, at the outer leg's landing: 6.5 cm of it its reach, 5.0 its 16° lean"


@pytest.mark.parametrize(
    "spec",
    [
        pytest.param(s, marks=pytest.mark.xfail(strict=True, reason=ROBOT_TURN_PELVIS)) if s.startswith("gltf/RobotExpressive") else s
        for s in ["bundled", *SHARED]
    ],
)
def test_the_pelvis_keeps_its_height_round_a_turn(spec: str, tmp_path: Path) -> None:
    """Item 4's pelvis on the 2.5 m turn at the clip's speed: never more than 3 cm below the take's
    own lowest, each above where its ankles stand. The outer leg reaches further on a turn (its
    foot on a wider circle, its hip carried on by the pelvis turning over it), and CesiumMan,
    walked near its legs' reach, came down 6.7 cm below its take for it; the turn now quickens
    the steps instead (2.8 cm below)."""
    walk = _against_the_take(spec, 1.0, True, tmp_path)
    ankles = [int(leg[ANKLE]) for leg in walk.window.legs]
    mine, theirs = walk.joints([walk.window.pelvis])
    mine_ankles, their_ankles = walk.joints(ankles)
    ours = float(mine[:, 0, 1].min() - np.percentile(mine_ankles[..., 1], 5.0))
    take = float(theirs[:, 0, 1].min() - np.percentile(their_ankles[..., 1], 5.0))
    assert ours >= take - 0.03, f"{spec}: the pelvis comes down to {ours * 100:.1f} cm on the turn, the take's to {take * 100:.1f}"


def _pelvis_over_the_ankles(walk: _AgainstTheTake) -> float:
    """Our walk's lowest pelvis above where its ankles stand (their 5th percentile), m."""
    pelvis = walk.ours.of([walk.window.names[walk.window.pelvis]])[:, 0, 1]
    ankles = walk.ours.of([walk.window.names[int(leg[ANKLE])] for leg in walk.window.legs])[..., 1]
    return float(pelvis.min() - np.percentile(ankles, 5.0))


@pytest.mark.parametrize("spec", ["bundled", *SHARED])
def test_a_turn_lowers_the_pelvis_no_more_than_its_lean(spec: str, tmp_path: Path) -> None:
    """On the 2.5 m turn at the clip's speed (clamped to the profile's range) the pelvis comes down
    at most 3 cm more than leaning into the turn tilts it (the walker's steady lean, the inverted
    pendulum's atan(v² / (g r)), about the ground: h (1 - cos)) below the same walk's lowest on a
    straight line, both read back by the independent reader. RobotExpressive's take is in the air
    between its steps, each step's support foot lifted up to 38 cm before the other lands: held as
    bearing weight, on the turn the pelvis came down 90 cm to let that leg reach it (25.7 cm above
    the ankles, 115.5 walking straight; 108.9 now, its 16 degree lean taking 4.7 cm of it)."""
    straight = _pelvis_over_the_ankles(_against_the_take(spec, 1.0, False, tmp_path))
    turn = _against_the_take(spec, 1.0, True, tmp_path)
    path, animation = _load(spec)
    speed = turn.ratio * float(prepare(read_clip(path, animation=animation).clip).canonical.speed)
    lean = np.arctan(speed**2 / (9.81 * 2.5))
    lowest = _pelvis_over_the_ankles(turn)
    allowed = straight * np.cos(lean) - 0.03
    assert lowest >= allowed, (
        f"{spec}: the pelvis {lowest * 100:.1f} cm up on the turn, {straight * 100:.1f} straight, {allowed * 100:.1f} allowed"
    )


@pytest.mark.parametrize("spec", ["bundled", *SHARED])
def test_a_longer_step_reaches_without_snapping_the_knee(spec: str, tmp_path: Path) -> None:
    """Item 4 at 1.5x the clip's speed: the legs reach the longer step through the pelvis, never by
    straightening the knee into a snap. The knees' peak acceleration is at most 1.5 times the
    take's times (v / v_clip)², and no joint pops (pop ratio at most 3). Most takes straighten the
    knee at heel strike; the walker's knee went from 30 to 0 degrees in a frame at the end of a
    longer swing (musical 106.7 against 101.9 m/s², sad's pop ratio 3.32) before the pelvis was
    planned down for it and the swinging foot's reach eased from the clip's own."""
    mine, pops, theirs, ratio = _knees_against_the_take(spec, 1.5, False, tmp_path)
    allowed = 1.5 * theirs * max(1.0, ratio) ** 2
    assert mine <= allowed, f"{spec} at {ratio:.2f}x the clip's speed: the knees peak at {mine:.1f} m/s², allowed {allowed:.1f}"
    assert pops <= 3.0, f"{spec} at {ratio:.2f}x the clip's speed: pop ratio {pops:.2f}"


@pytest.mark.parametrize("spec", ["bundled", *SHARED])
def test_a_slower_walk_keeps_the_knees_as_smooth_as_the_take(spec: str, tmp_path: Path) -> None:
    """Item 4 at 0.6x the clip's speed (clamped to the profile's range), straight, read back by the
    independent reader: the knees' peak acceleration is at most 1.5 times the take's own."""
    mine, _, theirs, ratio = _knees_against_the_take(spec, 0.6, False, tmp_path)
    assert mine <= 1.5 * theirs, f"{spec} at {ratio:.2f}x the clip's speed: the knees peak at {mine:.1f} m/s², the take's at {theirs:.1f}"


CONFIG_PATHS = sorted(
    p for p in (Path(__file__).resolve().parents[1] / "configs" / "trajectories").iterdir() if p.suffix in (".yaml", ".csv")
)


@pytest.mark.parametrize(
    ("path", "stands"),
    [(p, stands) for p in CONFIG_PATHS for stands in (True, False)],
    ids=lambda v: v.name if isinstance(v, Path) else ("standing at the ends" if v else "walking throughout"),
)
def test_the_bundled_walk_does_not_pop_on_any_bundled_path(path: Path, stands: bool, tmp_path: Path) -> None:
    """The issue's last word on the bundled walk: its pop ratio under 3 on every path (configs'
    trajectories, starting and stopping standing or walking throughout), the GLB read back by the
    independent reader."""
    model = build_model(prepare(read_clip(bundled_clip_path()).clip).canonical, load_profile())
    walk = synthesize_trajectory(model, load_trajectory(path), FPS, start_standing=stands, stop=stands)
    file = tmp_path / "walk.glb"
    write_clip(to_character(walk.clip, model.canon.virtual), file)
    pops = Q.pop_ratio(world_positions(file).positions)
    assert pops <= 3.0, f"{path.name}: pop ratio {pops:.2f}"


def _knee_plane_turns(positions: Array, legs: NDArray[np.int64], leg: int) -> Array:
    """Degrees the plane of hip, knee and ankle turns frame to frame; zero where the knee is within
    5 cm of the hip-ankle line in either frame (a straight leg has no plane)."""
    hip, knee, ankle = (positions[:, legs[leg, c]] for c in range(3))
    normal = np.cross(knee - hip, ankle - hip)
    bent = np.linalg.norm(normal, axis=1) / np.linalg.norm(ankle - hip, axis=1) >= 0.05
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    turns = np.degrees(np.arccos(np.clip(np.sum(normal[1:] * normal[:-1], axis=1), -1.0, 1.0)))
    return np.where(bent[1:] & bent[:-1], turns, 0.0)


@pytest.mark.parametrize("spec", ["bundled", *SHARED])
def test_the_knee_turns_with_the_foot_at_lift_off(spec: str) -> None:
    """On corner.yaml, walking throughout: over the frames around each lift-off the plane of the
    lifting leg's hip, knee and ankle turns no faster than the walk's own 99th percentile of both
    knees' turns frame to frame. The swing foot goes on from the trailing foot's yaw; the knee took
    the step's heading at once, and its plane swung 85-94 degrees in the lift-off frame (the bundled
    walk, bandai1 normal and its glTF; sad 6.8), against 99th percentiles of 3.4-4.7."""
    path, animation = _load(spec)
    model = build_model(prepare(read_clip(path, animation=animation).clip).canonical, load_profile())
    corner = Path(__file__).resolve().parents[1] / "configs" / "trajectories" / "corner.yaml"
    walk = synthesize_trajectory(model, load_trajectory(corner), FPS, start_standing=False, stop=False)
    positions = walk.clip.world()[1]
    turns = [_knee_plane_turns(positions, model.canon.legs, leg) for leg in range(2)]
    usual = float(np.percentile(np.concatenate(turns), 99))
    for leg in range(2):
        toe = walk.contacts[:, leg, 1]
        lifts = [f for f in np.nonzero(toe[:-1] & ~toe[1:])[0] + 1 if 2 <= f < len(turns[leg]) - 2]
        worst = max(float(turns[leg][f - 2 : f + 2].max()) for f in lifts)
        assert worst <= usual, (
            f"{spec} leg {leg}: its knee's plane turns {worst:.1f} degrees a frame at lift-off, 99th percentile {usual:.1f}"
        )


def _corner_frame(path: Trajectory) -> int:
    velocities = path.frame_velocities(FPS)
    return int(np.argmax(np.abs(np.diff(np.arctan2(velocities[:, 0], velocities[:, 1]))))) + 1


@pytest.mark.parametrize(
    ("stands", "left"),
    [pytest.param(stands, left) for stands in (True, False) for left in range(1, 6)],
    ids=lambda v: ("standing at the ends" if v else "walking throughout") if isinstance(v, bool) else f"{v} frames before landing",
)
def test_a_corner_met_late_in_a_swing_does_not_pop(stands: bool, left: int, tmp_path: Path) -> None:
    """A 90-degree waypoint corner met ``left`` frames before the swing would land (the landing of
    the same walk without the corner; the corner moved along the first leg 4 cm, a frame, at a
    time over a stride): the swing cannot take the whole turn in the frames left, so its
    landing waits for the turn and the next step takes what it cannot. The pop ratio stays under
    3, the GLB read back by the independent reader. Turned in the frames left, the swing foot and
    the upper body swung round up to 50 cm in a frame (pop ratio up to 16.4 walking throughout,
    4.9 from standing)."""
    model = build_model(prepare(read_clip(bundled_clip_path()).clip).canonical, load_profile())
    straight = synthesize_trajectory(
        model, Trajectory.from_segments([Straight(length=10.0, speed=1.2)]), FPS, start_standing=stands, stop=stands
    )
    landings = np.nonzero(np.diff(straight.step))[0] + 1
    lowest_straight = float(straight.root[: straight.driven_frames, 1].min())
    pops: dict[float, float] = {}
    drops: dict[float, float] = {}
    for lead in np.arange(0.0, 1.24, 0.04):
        path = Trajectory.from_segments([Waypoints(points=[[0.0, 4.0 + lead], [3.0, 4.0 + lead]], speed=1.2)])
        corner = _corner_frame(path)
        if landings[landings >= corner][0] - corner != left:
            continue
        file = tmp_path / f"{lead:.2f}.glb"
        walk = synthesize_trajectory(model, path, FPS, start_standing=stands, stop=stands)
        write_clip(to_character(walk.clip, model.canon.virtual), file)
        pops[round(float(lead), 2)] = round(Q.pop_ratio(world_positions(file).positions), 2)
        drops[round(float(lead), 2)] = round(100.0 * (lowest_straight - float(walk.root[: walk.driven_frames, 1].min())), 1)
    assert pops, "no corner that late"
    assert max(pops.values()) <= 3.0, f"pop ratio with the corner moved on (m): {pops}"
    # The step that takes the rest of the turn lands within the legs' reach: the planned pelvis
    # (Synthesis.root, before the pose's reach limit) stays within 7 cm of the straight walk's
    # lowest (taking its whole correction, it came down 22 cm).
    assert max(drops.values()) <= 7.0, f"pelvis below the straight walk's lowest (cm) with the corner moved on (m): {drops}"
