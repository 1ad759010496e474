"""``prepare``: any walking clip → the canonical clip of the paper (section 4.1), with a report.

The steps, each in its own module:

1. :mod:`.legs` finds pelvis, thighs, knees, ankles and toes (rig mapping, names, or shape);
2. :mod:`.axes` infers up and the unit from the body and moves the clip into Y-up metres;
3. :mod:`.inplace` tiles short loops and gives in-place walks their travel back;
4. :mod:`.contacts` finds planted joints and stances, :mod:`.window` the best two steps;
5. :mod:`.canonicalize` aligns them to +Z from leg 0's IC, closes the loop, pins the contacts and
   builds the :class:`~gaitwalk.gaitlib.canonical.CanonicalClip`.

Clips that cannot make a canonical clip raise :class:`PrepareError` with a ``reason`` (one of
:data:`REASONS`) and a message saying what was found.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import ANKLE, FORWARD, KNEE, THIGH, TOE, CanonicalClip, drive_originals
from gaitwalk.gaitlib.ik import two_bone_ik
from gaitwalk.gaitlib.prep import axes, canonicalize, contacts, inplace, legs, virtual, window
from gaitwalk.gaitlib.prep.axes import Placement
from gaitwalk.gaitlib.prep.legs import LegError, RigMapping
from gaitwalk.gaitlib.skeleton import Clip

Array = NDArray[np.float64]

REASONS = ("too-short", "no-walking", "running", "non-humanoid")
# A window slower than this (leg lengths per second) is stepping on the spot, not walking.
MIN_WALK_SPEED = 0.12
# Hip-to-ankle lengths (m) of people, from a small child to a very tall adult: a clip whose legs
# come out otherwise in its unit is probably in another.
PLAUSIBLE_LEG_M = (0.4, 1.3)
# Where a foot joint stands: this percentile of its heights over the take (a flat floor).
FLOOR_PERCENTILE = 5.0
# Loops shorter than this are tiled before looking for two steps.
SHORT_LOOP_S = 3.0
# A span shorter than this cannot hold two steps even of a brisk walk.
SHORT_SPAN_S = 1.5
# The canonical cycle has at least this many frames a second: a loop read at its 24 fps keys
# (RobotExpressive's walk, 23 keys a 23/24 s cycle) is resampled from them to 29 frames (30.26
# fps), as dense as a 30 fps take's; at its keys' 24 its walks' knees peak up to 7 % harder.
CANONICAL_MIN_FPS = 30.0

__all__ = ["REASONS", "PrepareError", "PrepareOptions", "PrepareReport", "PrepareResult", "RigMapping", "odd_leg_warning", "prepare"]


class PrepareError(ValueError):
    """A clip that cannot make a canonical clip; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, message: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {message}")


@dataclass(frozen=True)
class PrepareOptions:
    """rig: explicit leg joints (always wins). up: the file's up axis (``y``, ``z``, ``-z``...).
    scale: metres per file unit, or a unit name (``m``, ``cm``, ``mm``, ``in``, ``cmu``).
    window: ``(start, end)`` seconds of the take to look for the two steps in (either may be None);
    ignored for a loop shorter than SHORT_LOOP_S, which is tiled (any two steps of a loop are the same)."""

    rig: RigMapping | None = None
    up: str | None = None
    scale: float | str | None = None
    window: tuple[float | None, float | None] | None = None


@dataclass(frozen=True)
class PrepareReport:
    """Everything ``prepare`` found, as plain data (JSON-ready through :meth:`to_dict`).

    Lengths in metres unless named ``_mm``, times in seconds, angles in degrees. Per-step arrays
    are ``[step 0, step 1]``; step 0 is supported by ``leg0`` (``"left"``/``"right"``).
    """

    frames: int
    fps: float
    duration: float
    joints: dict[str, Any]
    method: str
    up_axis: str
    up_inferred: bool
    scale: float
    unit: str
    scale_inferred: bool
    leg_length: float
    direction: list[float]
    heading_deg: float
    in_place: bool
    tiled: int
    window_frames: list[int]
    window_seconds: list[float]
    candidates: int
    leg0: str
    events: list[list[float]]
    pelvis_extremes: list[list[float]]
    speed: float
    step_lengths: list[float]
    step_durations: list[float]
    stride_length: float
    step_frequency: float
    cadence: float
    double_support: list[float]
    forward_bias_swing: list[float]
    forward_bias_support: list[float]
    flexion_deg: list[float]
    flexion_ratios: dict[str, list[float]]
    stance_slide_mm: list[dict[str, Any]]
    foot_off_shin_mm: list[dict[str, Any]]
    seam_residual_mm: float
    seam_residual_deg: float
    seam_carried: bool
    seam_floor_drift_mm: list[float]
    ik_position_error_mm: float
    ik_rotation_error_deg: float
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class PrepareResult:
    """canonical: the clip. report: what was found. placement: file space → canonical space (the
    up/scale/heading map; for in-place clips the reconstructed travel comes on top)."""

    canonical: CanonicalClip
    report: PrepareReport
    placement: Placement


def prepare(clip: Clip, options: PrepareOptions | None = None) -> PrepareResult:
    """Turn ``clip`` (the file's own axes and units) into a canonical clip. Raises :class:`PrepareError`."""
    options = options or PrepareOptions()
    warnings: list[str] = []
    if clip.num_frames < 3:
        raise PrepareError("too-short", f"the clip has {clip.num_frames} frame(s); two steps need far more")
    try:
        found = legs.find_legs(clip.skeleton, options.rig)
    except LegError as e:
        raise PrepareError("non-humanoid", str(e).removeprefix("non-humanoid rig: ")) from None
    skel = clip.skeleton
    world = clip.world()[1]

    up_inferred = options.up is None
    up = axes.infer_up(world[:, found.pelvis], world[:, found.legs[:, ANKLE]])[0] if options.up is None else axes.parse_axis(options.up)
    length = axes.leg_length(skel, found.legs)
    if options.scale is None:
        scale, unit = axes.infer_scale(length)
    elif isinstance(options.scale, str):
        scale, unit = axes.parse_scale(options.scale)
    else:
        scale, unit = float(options.scale), f"{float(options.scale):g} m/unit"
    leg_m = length * scale
    if (odd := odd_leg_warning(leg_m, unit, options.scale is None)) is not None:
        warnings.append(odd)
    drives = np.zeros((0, 2), dtype=np.int64)
    if found.needs_virtual:
        # Feet off the root (an IK rig) get virtual ankles, feet without a toe joint virtual toes.
        attached = virtual.attach_feet(clip, found.legs, up)
        clip, drives = attached.clip, attached.virtual
        found = replace(found, legs=attached.legs)
        skel = clip.skeleton
        length = axes.leg_length(skel, found.legs)
        leg_m = length * scale
        names = skel.names
        what = "IK-style legs (the feet are not children of the shins)" if found.detached else "feet without toe joints"
        warnings.append(
            f"{what}: virtual joints "
            + ", ".join(f"{names[v]} (drives {names[d]})" if d >= 0 else names[v] for v, d in drives)
            + " were added; exports must drive the feet from them (gaitwalk.gaitlib.canonical.to_character)"
        )
    placement = Placement(axes.up_rotation(up), scale, np.zeros(3))
    work = axes.place(clip, placement)

    tiled = 0
    period = inplace.loop_period(work)
    if period is not None and work.duration < SHORT_LOOP_S:
        tiled = int(np.ceil(SHORT_LOOP_S / (period / work.fps))) + 1
        work = inplace.tile(work, period, tiled)
    world = work.world()[1]
    in_place = inplace.is_in_place(world[:, found.pelvis], work.fps, leg_m)
    if in_place:
        work = inplace.reconstruct_travel(work, found.legs, leg_m)
        world = work.world()[1]

    pelvis_path = world[:, found.pelvis]
    travel = (pelvis_path[-1] - pelvis_path[0]) * np.array([1.0, 0.0, 1.0])
    leg_rows = found.legs
    if not found.sided:
        forward = travel / max(float(np.linalg.norm(travel)), 1e-12)
        leg_rows = legs.order_by_side(found.legs, world[:, found.legs[:, THIGH]], np.cross([0.0, 1.0, 0.0], forward))

    stances = contacts.foot_stances(world, leg_rows, work.fps, leg_m)
    limit = _window_limit(options.window, work, tiled)
    hip_line = world[:, leg_rows[0, THIGH]] - world[:, leg_rows[1, THIGH]]
    foot_y = world[:, leg_rows[:, [ANKLE, TOE]], 1]
    feet = np.min(foot_y - np.percentile(foot_y, FLOOR_PERCENTILE, axis=0), axis=-1)
    pose = window.Pose(world, found.pelvis, _descendants(skel.parents, found.pelvis), hip_line, feet, leg_m)
    cands = window.candidates(pose, stances, work.fps, limit)
    if in_place and not cands.windows and cands.flights:
        # A stylised cycle in place may lift both feet off any floor: a foot is down while it
        # moves back relative to the body.
        stances = contacts.relative_stances(world, leg_rows, found.pelvis, work.fps, leg_m)
        cands = window.candidates(pose, stances, work.fps, limit)
        warnings.append(
            "both feet leave the floor together in this in-place cycle; a foot is taken as down while it moves back relative to the body"
        )
    walking = [w for w in cands.windows if w.speed >= MIN_WALK_SPEED * leg_m]
    if not walking:
        raise _why_not(cands, stances, work, leg_m, limit)
    chosen = window.best(walking)
    leg0 = chosen.leg0

    # Heading: the window's travel onto +Z; origin: the pelvis at the window's first frame, the
    # walking line through the pelvis's mean sideways position.
    direction = (pelvis_path[chosen.end] - pelvis_path[chosen.start]) * np.array([1.0, 0.0, 1.0])
    direction /= max(float(np.linalg.norm(direction)), 1e-12)
    heading = axes.heading_rotation(direction)
    aligned = quat.rotate(heading, pelvis_path[chosen.start : chosen.end + 1])
    shift = np.array([-aligned[:, 0].mean(), 0.0, -aligned[0, 2]])
    work = axes.place(work, Placement(heading, 1.0, shift))
    placement = placement.then(heading, shift)

    order = np.array([leg0, 1 - leg0])
    canon_legs = leg_rows[order]
    # The two steps resampled so frame 0 and the last frame are leg 0's sub-frame ICs exactly.
    s0, s1, s2 = chosen.stances
    frames = max(4, round((s2.ic - s0.ic) * max(1.0, CANONICAL_MIN_FPS / work.fps)))
    per_frame = frames / (s2.ic - s0.ic)
    # With the take's frames around them: the loop closure cross-fades with those.
    before, after = canonicalize.seam_margins(work.num_frames, s0.ic, s2.ic, frames)
    # An IK rig's shins point at keyed feet that stray off their tails on every canonical frame, as
    # on every frame of the take (between its frames a keyed foot is lerped, a shin slerped).
    resampled = canonicalize.resample(work, s0.ic, s2.ic, frames, before, after)
    strays = {int(canon_legs[k, ANKLE]) for k, mm in virtual.feet_off_shins(resampled, canon_legs, drives) if mm > virtual.ON_SHIN_MM}
    around = canonicalize.rigid_legs(virtual.repoint_shins(resampled, drives, strays), canon_legs)
    sub = canonicalize.window_of(around, before, after)
    mid = (s1.ic - s0.ic) * per_frame
    closing = canonicalize.close_window(
        around, found.pelvis, canon_legs, (s0, s1), (s0.ic, s2.ic), (before, after), mid, (chosen.previous_toe_off - s0.ic) * per_frame
    )
    window_planted, closure, cleaned = closing.planted, closing.closure, closing.cleaning
    raw_slides = canonicalize.stance_slides(sub, canon_legs, window_planted)
    # Step 0's OT is leg 1's toe-off after the seam, step 1's leg 0's own.
    toe_offs = (closing.lift, (s0.toe_off - s0.ic) * per_frame)
    events = canonicalize.gait_events(cleaned.clip, found.pelvis, canon_legs, mid, toe_offs)
    canon = canonicalize.build(drive_originals(cleaned.clip, drives), found.pelvis, canon_legs, cleaned.contacts, events, drives)

    ik_mm, ik_deg = ik_reproduction_error(canon)
    slides = [{"leg": _side(int(order[k])), "ankle_mm": a, "toe_mm": t} for k, a, t in raw_slides]
    off_shins = [{"leg": _side(int(order[k])), "mm": mm} for k, mm in virtual.feet_off_shins(sub, canon_legs, drives)]
    source_dir = quat.rotate(quat.inv(axes.up_rotation(up)), direction)
    names = skel.names
    joints = {
        "pelvis": names[found.pelvis],
        "left": {role: names[int(j)] for role, j in zip(legs.ROLES, leg_rows[0], strict=True)},
        "right": {role: names[int(j)] for role, j in zip(legs.ROLES, leg_rows[1], strict=True)},
    }
    if not found.sided:
        warnings.append("joint names did not say which leg is which; sides taken from the body's left")
    report = PrepareReport(
        frames=clip.num_frames,
        fps=clip.fps,
        duration=clip.duration,
        joints=joints,
        method=found.method,
        up_axis=axes.axis_label(up),
        up_inferred=up_inferred,
        scale=scale,
        unit=unit,
        scale_inferred=options.scale is None,
        leg_length=leg_m,
        direction=[float(c) for c in source_dir],
        heading_deg=float(np.degrees(np.arctan2(direction[0], direction[2]))),
        in_place=in_place,
        tiled=tiled,
        window_frames=[chosen.start, chosen.end],
        window_seconds=[s0.ic / work.fps, s2.ic / work.fps],
        candidates=len(walking),
        leg0=_side(leg0),
        events=canon.events.tolist(),
        pelvis_extremes=canon.pelvis_extremes.tolist(),
        speed=canon.speed,
        step_lengths=canon.step_lengths.tolist(),
        step_durations=canon.step_durations.tolist(),
        stride_length=float(canon.cycle_travel),
        step_frequency=float(2.0 / canon.duration),
        cadence=float(120.0 / canon.duration),
        double_support=canon.double_support.tolist(),
        forward_bias_swing=canon.forward_bias[0].tolist(),
        forward_bias_support=canon.forward_bias[1].tolist(),
        **_flexion(canon),
        stance_slide_mm=slides,
        foot_off_shin_mm=off_shins,
        seam_residual_mm=closure.position_mm,
        seam_residual_deg=closure.rotation_deg,
        seam_carried=closing.blend.stance is not None,
        seam_floor_drift_mm=list(closing.floor_drift_mm),
        ik_position_error_mm=ik_mm,
        ik_rotation_error_deg=ik_deg,
        warnings=warnings,
    )
    return PrepareResult(canon, report, placement)


def odd_leg_warning(leg_m: float, unit: str, inferred: bool, option: str = "--scale") -> str | None:
    """The warning for legs (hip to ankle, ``leg_m`` metres in ``unit``) no person has, or None."""
    if PLAUSIBLE_LEG_M[0] <= leg_m <= PLAUSIBLE_LEG_M[1]:
        return None
    taken = "inferred" if inferred else "given"
    return (
        f"the legs (hip to ankle) are {leg_m:.2f} m long in the {taken} unit ({unit}), outside {PLAUSIBLE_LEG_M[0]:g}-"
        f"{PLAUSIBLE_LEG_M[1]:g} m for a person; if the file is in another unit, give {option} (m, cm, mm, in, cmu or metres per unit)"
    )


def _descendants(parents: NDArray[np.int64], joint: int) -> NDArray[np.int64]:
    """Every joint below ``joint`` (parents come before their children)."""
    inside = np.zeros(len(parents), dtype=bool)
    for j, p in enumerate(parents):
        inside[j] = p >= 0 and (p == joint or inside[p])
    return np.flatnonzero(inside)


def _side(leg: int) -> str:
    return "left" if leg == 0 else "right"


def _window_limit(window_s: tuple[float | None, float | None] | None, clip: Clip, tiled: int) -> tuple[int, int] | None:
    if window_s is None or tiled:
        return None
    lo = 0 if window_s[0] is None else int(np.floor(window_s[0] * clip.fps))
    hi = clip.num_frames - 1 if window_s[1] is None else int(np.ceil(window_s[1] * clip.fps))
    if not 0 <= lo < hi <= clip.num_frames - 1:
        raise PrepareError("too-short", f"window {window_s} is not inside the clip (0 to {clip.duration:.3f} s)")
    return lo, hi


def _why_not(
    cands: window.Candidates, stances: list[contacts.Stance], clip: Clip, leg: float, limit: tuple[int, int] | None
) -> PrepareError:
    """The clearest reason a clip has no usable two-step window, naming what each candidate lacked."""
    where = "" if limit is None else f" between {limit[0] / clip.fps:.3f} s and {limit[1] / clip.fps:.3f} s"
    if cands.windows:
        slow = "; ".join(
            f"{w.stances[0].ic / clip.fps:.2f}-{w.stances[2].ic / clip.fps:.2f} s at {w.speed:.2f} m/s" for w in cands.windows[:4]
        )
        more = f" and {len(cands.windows) - 4} more" if len(cands.windows) > 4 else ""
        return PrepareError(
            "no-walking",
            f"the feet step but the body does not travel{where}: every two steps are slower than {MIN_WALK_SPEED * leg:.2f} m/s"
            f" ({MIN_WALK_SPEED:g} leg lengths/s): {slow}{more}",
        )
    if cands.flights:
        times = ", ".join(f"{t / clip.fps:.2f} s" for t in cands.flights[:4])
        return PrepareError(
            "running",
            f"a flight phase{where}: both feet more than {window.FLIGHT_HEIGHT * leg * 100:.0f} cm off the ground for"
            f" {window.FLIGHT_FRAMES} frames or more at once, at {times}; only walks can be used",
        )
    # Initial contacts: stances that begin inside the span (not already under way at its start).
    lo = limit[0] if limit is not None else 0
    legs_down = [s.leg for s in stances if lo < s.start and (limit is None or s.start <= limit[1])]
    alternations = sum(1 for a, b in itertools.pairwise(legs_down) if a != b)
    span = (limit[1] - limit[0] if limit is not None else clip.num_frames - 1) / clip.fps
    if span < SHORT_SPAN_S or alternations >= 1:
        steps = f"{alternations} step" + ("" if alternations == 1 else "s")
        return PrepareError(
            "too-short",
            f"{span:.2f} s{where} holds {steps} ({len(legs_down)} initial contact(s)); two full steps are needed: three"
            " alternating initial contacts, with the other foot down at each",
        )
    return PrepareError("no-walking", f"no alternating steps{where}: the feet do not take turns on the ground")


def _flexion(canon: CanonicalClip) -> dict[str, Any]:
    """Foot-flexion values of Table 3: FF (pitch at toe-off) and the ratios of the pitch at the
    step's events to it, per step (see docs/canonical-format.md for the reading of the symbols)."""
    d = canon.duration
    pitch = canon.foot_pitch

    def at(leg: int, t: float) -> float:
        return float(canon.sample_positions(pitch[:, leg], t % d if t > d else t))

    ff: list[float] = []
    ratios: dict[str, list[float]] = {"theta_IC": [], "theta_OT": [], "psi_OC": [], "psi_IC": []}
    for k in range(2):
        ic, ot, _, oc = canon.events[k]
        support_to = canon.events[1 - k, 1] + (d if k == 1 else 0.0)  # the support foot's own toe-off
        ff_support = at(k, support_to)
        ff_swing = at(1 - k, ot)
        ff.append(float(np.degrees(ff_support)))
        ratios["theta_IC"].append(at(k, ic) / ff_support if ff_support else 0.0)
        ratios["theta_OT"].append(at(k, oc) / ff_support if ff_support else 0.0)
        ratios["psi_OC"].append(at(1 - k, ic) / ff_swing if ff_swing else 0.0)
        ratios["psi_IC"].append(at(1 - k, oc) / ff_swing if ff_swing else 0.0)
    return {"flexion_deg": ff, "flexion_ratios": ratios}


def ik_reproduction_error(canon: CanonicalClip) -> tuple[float, float]:
    """Largest leg joint position (mm) and rotation (degrees) error of the analytic two-bone IK
    driven by the clip's own ankle targets and swivels, against the clip itself."""
    rot, pos = canon.world
    trans = canon.clip.local_translations()
    worst_p = worst_r = 0.0
    for k in range(2):
        thigh, knee, ankle = (int(j) for j in canon.legs[k, [THIGH, KNEE, ANKLE]])
        thigh_w, knee_w = two_bone_ik(
            pos[:, thigh], pos[:, ankle], canon.swivel[:, k], FORWARD, rot[:, thigh], rot[:, knee], trans[0, knee], trans[0, ankle]
        )
        knee_p = pos[:, thigh] + quat.rotate(thigh_w, trans[0, knee])
        ankle_p = knee_p + quat.rotate(knee_w, trans[0, ankle])
        worst_p = max(
            worst_p,
            float(np.max(np.linalg.norm(knee_p - pos[:, knee], axis=-1))),
            float(np.max(np.linalg.norm(ankle_p - pos[:, ankle], axis=-1))),
        )
        worst_r = max(
            worst_r,
            float(np.max(quat.angle(quat.mul(quat.inv(thigh_w), rot[:, thigh])))),
            float(np.max(quat.angle(quat.mul(quat.inv(knee_w), rot[:, knee])))),
        )
    return worst_p * 1000.0, float(np.degrees(worst_r))
