"""The source take over ``prepare``'s two-step window, read by the independent readers, set against
a motion on the same character: the canonical clip (issue 12 item 2) or a walk synthesised from it
at the clip's own speed on a straight line (item 3).

Everything is compared relative to the pelvis in the pelvis's heading frame (the hips' forward,
left x up), so the window's placement in the world does not enter. What ``prepare`` is documented
to change is allowed for, and nothing else:

- the loop closure cross-fades the take's two cycles over the frames beside the seam
  (:func:`gaitwalk.gaitlib.prep.canonicalize.seam_shares` says how much of each frame and joint is
  the other cycle): a joint may be off by that share of how far the take's two cycles differ there;
- the contact cleaning moves a planted foot by at most the slide prepare reports for it;
- an IK rig's keyed foot follows its shin's tail (prepare's ``foot_off_shin_mm``): a foot may be
  off by as far as the take's foot lies from a rigid shin of the canonical length, read here.

Used by ``tests/test_fidelity.py`` and ``benchmarks/fidelity.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import independent
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import ANKLE, KNEE, THIGH, to_character
from gaitwalk.gaitlib.prep import PrepareResult
from gaitwalk.gaitlib.prep.canonicalize import seam_blend, seam_margins, seam_shares
from gaitwalk.gaitlib.quality import knee_flexion_deg

Array = NDArray[np.float64]

# What the comparison tolerates (issue 12 item 2): metres and degrees.
BODY_RMS_M = 0.01
BODY_MAX_M = 0.025
FOOT_MARGIN_M = 0.005
KNEE_DEG = 3.0
ANKLE_PEAK_M = 0.005


@dataclass(frozen=True, eq=False)
class Window:
    """The take's window on the character's joints ``names`` (the canonical clip's, virtual joints
    folded into the feet they drive): ``pelvis``, ``legs`` (2, 4) in canonical leg order, the
    hips ``thighs`` (left, right) for the heading frame, the window ``start``/``end`` in the take
    (seconds), the canonical clip's ``duration`` and ``frames``, the cross-fade ``shares`` (frames
    + 1, J), and per canonical leg the slide prepare reports (m) and, for an IK-style leg, the
    length of the rigid shin its foot follows (m; None for a foot the shin carries)."""

    path: Path
    animation: str | None
    names: tuple[str, ...]
    parents: NDArray[np.int64]
    nodes: tuple[int, ...]
    pelvis: int
    legs: NDArray[np.int64]
    thighs: tuple[int, int]
    start: float
    end: float
    duration: float
    frames: int
    shares: Array
    slides: tuple[float, float]
    shins: tuple[float | None, float | None]
    period: float | None
    take_duration: float
    first_key: float
    placement: Any

    def source_at(self, take_times: Array) -> Array:
        """(T, J, 3) the take's positions at ``take_times`` (seconds, held at its ends), in canonical space."""
        if self.path.suffix.lower() == ".bvh":
            times = np.mod(take_times, self.period) if self.period is not None else np.clip(take_times, 0.0, self.take_duration)
            points = independent.bvh_world_positions(self.path, times).of(list(self.names))
        else:
            times = take_times if self.period is not None else np.clip(take_times, 0.0, self.take_duration)
            points = independent.gltf_world_positions(self.path, self.first_key + times, self.animation, period=self.period).of_nodes(
                self.nodes
            )
        return quat.rotate(self.placement.rotation, points * self.placement.scale) + self.placement.translation

    def take_times(self, phase: Array) -> Array:
        """Take times of canonical clip times ``phase`` (seconds, wrapping over the loop)."""
        return self.start + np.mod(phase, self.duration) / self.duration * (self.end - self.start)

    def seam_allowance(self, phase: Array) -> tuple[Array, Array]:
        """(T, J) metres and (T, 2) knee degrees the loop closure may move each joint at canonical
        clip times ``phase``: its cross-fade share there times how far the take's two cycles
        differ at that point (the take one period later, or earlier, against the window)."""
        t = np.mod(phase, self.duration)
        f = t / self.duration * self.frames
        share = np.stack([np.interp(f, np.arange(self.frames + 1), column) for column in self.shares.T], axis=1)
        ahead = f < 0.5 * self.frames
        span = self.end - self.start
        own = self.source_at(self.take_times(phase))
        other = self.source_at(self.take_times(phase) + np.where(ahead, span, -span))
        rel_own, rel_other = self.relative(own), self.relative(other)
        joints = share * np.linalg.norm(rel_other - rel_own, axis=-1)
        knees = share[:, self.legs[:, KNEE]] * np.abs(self.knees(other) - self.knees(own))
        return joints, knees

    def relative(self, positions: Array) -> Array:
        """(T, J, 3) positions relative to the pelvis, turned so the hips' forward is +Z."""
        left = (positions[:, self.thighs[0]] - positions[:, self.thighs[1]]) * np.array([1.0, 0.0, 1.0])
        forward = np.cross(left, [0.0, 1.0, 0.0])
        turn = quat.about_y(-np.arctan2(forward[:, 0], forward[:, 2]))
        return quat.rotate(turn[:, None], positions - positions[:, self.pelvis : self.pelvis + 1])

    def knees(self, positions: Array) -> Array:
        """(T, 2) knee flexion (degrees) of canonical legs 0 and 1."""
        return np.stack([knee_flexion_deg(*(positions[:, self.legs[k, c]] for c in (THIGH, KNEE, ANKLE))) for k in range(2)], axis=1)

    def off_shins(self, positions: Array) -> Array:
        """(T, 2) how far each canonical leg's foot in ``positions`` (T, J, 3) lies from the tail of
        a rigid shin of the leg's length hung from its knee and pointing at it (0 for a foot the
        shin carries)."""
        out = np.zeros((len(positions), 2))
        for k, shin in enumerate(self.shins):
            if shin is not None:
                out[:, k] = np.abs(np.linalg.norm(positions[:, self.legs[k, ANKLE]] - positions[:, self.legs[k, KNEE]], axis=-1) - shin)
        return out

    def classes(self) -> dict[str, list[int]]:
        """Joint indices by class: ``upper body``, ``legs`` (thighs and knees), ``foot 0``/``foot 1``
        (each foot's joints, the ankle and below); joints above the pelvis are none of them."""
        below: list[set[int]] = []
        for k in range(2):
            out, stack = {int(self.legs[k, ANKLE])}, [int(self.legs[k, ANKLE])]
            while stack:
                for c in np.flatnonzero(self.parents == stack.pop()):
                    out.add(int(c))
                    stack.append(int(c))
            below.append(out)
        above, j = set(), int(self.parents[self.pelvis])
        while j >= 0:
            above.add(j)
            j = int(self.parents[j])
        legs = {int(self.legs[k, c]) for k in range(2) for c in (THIGH, KNEE)}
        upper = set(range(len(self.names))) - above - {self.pelvis} - legs - below[0] - below[1]
        return {"upper body": sorted(upper), "legs": sorted(legs), "foot 0": sorted(below[0]), "foot 1": sorted(below[1])}


def window(path: Path, animation: str | None, loaded: Any, result: PrepareResult) -> Window:
    """The take ``path`` (as ``loaded`` by our reader, for its skeleton and glTF nodes) around the
    window ``result`` (its prepare) chose."""
    canon, report = result.canonical, result.report
    character = to_character(canon.clip, canon.virtual).skeleton
    driven = {int(v): int(d) for v, d in canon.virtual}
    legs = np.array([[driven.get(int(j), int(j)) for j in row] for row in canon.legs], dtype=np.int64)
    thighs = (int(legs[0, THIGH]), int(legs[1, THIGH]))
    start, end = (float(t) for t in report.window_seconds)
    frames = canon.clip.num_frames - 1
    period = None
    if report.tiled:
        # The take's own loop, read from its frames or keys (prepare reads it off its poses).
        period = independent.bvh_loop_period(path) if path.suffix.lower() == ".bvh" else independent.gltf_loop_period(path, animation)
    take_frames = loaded.clip.num_frames if period is None else loaded.clip.num_frames * (report.tiled + 1)
    before, after = seam_margins(take_frames, start * loaded.clip.fps, end * loaded.clip.fps, frames)
    slides = {s["leg"]: max(s["ankle_mm"], s["toe_mm"]) / 1000.0 for s in report.stance_slide_mm}
    other = "left" if report.leg0 == "right" else "right"
    suffix = path.suffix.lower()
    return Window(
        path=path,
        animation=animation,
        names=character.names,
        parents=character.parents,
        nodes=tuple(loaded.asset.joint_nodes) if suffix != ".bvh" else (),
        pelvis=int(canon.pelvis),
        legs=legs,
        thighs=thighs if report.leg0 == "left" else thighs[::-1],
        start=start,
        end=end,
        duration=canon.duration,
        frames=frames,
        shares=_character_shares(canon, report.seam_carried, before, after),
        slides=(slides.get(report.leg0, 0.0), slides.get(other, 0.0)),
        shins=_shins(canon),
        period=period,
        take_duration=loaded.clip.duration,
        first_key=0.0 if suffix == ".bvh" else float(independent.gltf_animation_times(path, animation, loaded.clip.fps)[0]),
        placement=result.placement,
    )


def _shins(canon: Any) -> tuple[float | None, float | None]:
    """Per canonical leg the length of its shin (knee to virtual ankle) where the ankle is a
    virtual one driving a keyed foot, else None."""
    drives = {int(v): int(d) for v, d in canon.virtual}
    offsets = canon.clip.local_translations()[0]
    out = [float(np.linalg.norm(offsets[int(leg[ANKLE])])) if drives.get(int(leg[ANKLE]), -1) >= 0 else None for leg in canon.legs]
    return out[0], out[1]


def _character_shares(canon: Any, carried: bool, before: int, after: int) -> Array:
    """``seam_shares`` of the canonical clip's cross-fade on the character's joints (``carried``:
    leg 1 kept its stance across the seam, see ``seam_blend``): a joint a virtual one drives takes
    its share, and the virtual joints go."""
    fps, events = canon.clip.fps, canon.events
    swing = (events[0, 1] * fps, events[1, 0] * fps) if carried else None
    blend = seam_blend(canon.clip.skeleton.parents, canon.legs, fps, before, after, swing)
    shares = seam_shares(canon.clip.num_frames - 1, before, after, blend)
    for joint, driven in canon.virtual:
        if driven >= 0:
            shares[:, driven] = shares[:, joint]
    return shares[:, np.setdiff1d(np.arange(shares.shape[1]), canon.virtual[:, 0])]


@dataclass(frozen=True)
class Against:
    """A motion against its source window: per joint class the RMS and the largest error beyond
    what the loop closure may move (m); per foot the largest error beyond its foot's distance off
    the shin (m) and its limit (slide + FOOT_MARGIN_M); per leg the largest knee difference beyond the closure's (degrees) and the
    swing ankle's peak height above where it stands, ours and the take's (m)."""

    body: dict[str, tuple[float, float]]
    feet: tuple[tuple[float, float], tuple[float, float]]
    knee_deg: tuple[float, float]
    ankle_peak: tuple[tuple[float, float], tuple[float, float]]

    def failures(self) -> list[str]:
        out = []
        for label, (rms, worst) in self.body.items():
            if rms > BODY_RMS_M or worst > BODY_MAX_M:
                out.append(f"{label}: RMS {rms * 100:.2f} cm, max {worst * 100:.2f} cm beyond the seam's")
        for k in range(2):
            worst, limit = self.feet[k]
            if worst > limit:
                out.append(f"foot {k}: {worst * 1000:.1f} mm off (past its shin's), more than its slide + 5 mm ({limit * 1000:.1f})")
            if self.knee_deg[k] > KNEE_DEG:
                out.append(f"knee {k}: {self.knee_deg[k]:.1f} deg off beyond the seam's")
            ours, take = self.ankle_peak[k]
            if abs(ours - take) > ANKLE_PEAK_M:
                out.append(f"ankle {k} peak {ours * 1000:.0f} mm above standing, the take's {take * 1000:.0f}")
        return out


def against(win: Window, positions: Array, phase: Array) -> Against:
    """``positions`` (T, J, 3) of the character's joints (canonical space) at canonical clip times
    ``phase`` against the take there."""
    source = win.source_at(win.take_times(phase))
    err = np.linalg.norm(win.relative(positions) - win.relative(source), axis=-1)
    allow, knee_allow = win.seam_allowance(phase)
    beyond = np.maximum(err - allow, 0.0)
    classes = win.classes()
    body = {
        label: (float(np.sqrt(np.mean(beyond[:, j] ** 2))), float(beyond[:, j].max()))
        for label, j in classes.items()
        if "foot" not in label and j
    }
    off = win.off_shins(source)
    feet = tuple((float((beyond[:, classes[f"foot {k}"]] - off[:, k : k + 1]).max()), win.slides[k] + FOOT_MARGIN_M) for k in range(2))
    knees = np.maximum(np.abs(win.knees(positions) - win.knees(source)) - knee_allow, 0.0).max(axis=0)
    peaks = tuple((_peak(positions[:, win.legs[k, ANKLE], 1]), _peak(source[:, win.legs[k, ANKLE], 1])) for k in range(2))
    return Against(body, feet, (float(knees[0]), float(knees[1])), peaks)  # type: ignore[arg-type]


def _peak(heights: Array) -> float:
    """How far a joint rises above where it stands (a low percentile of its heights), m."""
    return float(heights.max() - np.percentile(heights, 5.0))
