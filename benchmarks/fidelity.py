"""Fidelity to the user's clip (issue 12): every shared clip x case x criterion, ours beside the source's own.

    python benchmarks/fidelity.py [--data ../shared/data] [--clip NAME ...] [--json runs.json]

For every shared clip (7 BVH, 3 glTF): prepare it, walk it straight at 0.6x, 1x and 1.5x its own
speed (clamped to the profile's range) and around a 2.5 m radius turn at its speed, walking from
the first frame to the last (starts and stops are issue 14's, measured by tests/test_start_stop.py), write each walk
to a GLB (onto the glTF character where there is one), read the file back and measure it with
gaitwalk.gaitlib.quality against the reference walk (prepare's window of the source, read with our
readers: see quality.reference_walk). The source's own value stands beside ours: the source measured
against itself (for the knee curve: its own cycles against their mean, the take's cycle-to-cycle
variation). Pass/fail is issue 12's thresholds (item 4); toe clearance and swing height allow 1 mm,
as penetration does, for where 30 fps samples fall in the swing. The source's swing height is the
least it reads at the phases of a 30 fps frame the take can show (a glTF at 8 offsets between its
frames, a 120 fps take from each of its 4 frames in one: quality.reference_walk), as our walk's
frames fall anywhere in its swings.

The window row (item 3, 1x only) and the prepare block (item 2) compare the 1x walk and the
canonical clip with the source window read by tests/independent.py (bvhio; pygltflib + numpy), not
by our readers, as tests/test_fidelity.py does (tests/source_window.py): joint positions relative to
the pelvis in its heading frame beyond what the loop's seam cross-fade moves (RMS / max per joint
class), feet against their reported slide, knee flexion, and each leg's swing ankle peak above
where it stands.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import source_window
from gaitwalk.api import bundled_clip_path, synthesize_trajectory
from gaitwalk.cli.check import end_sites
from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib.canonical import to_character
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.prep import prepare
from gaitwalk.gaitlib.trajectory import Arc, Straight, Trajectory
from gaitwalk.io.clips import read_clip, reference_phases
from gaitwalk.io.export import Character, write_clip
from gaitwalk.io.gltf import GltfAsset
from gaitwalk.io.profile_file import load_profile
from machine import describe

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
CLIPS: tuple[tuple[str, str | None], ...] = (
    ("bvh/bandai1_walk_musical_001.bvh", None),
    ("bvh/bandai1_walk_normal_001.bvh", None),
    ("bvh/bandai1_walk_sad_001.bvh", None),
    ("bvh/bandai1_walk_tired_001.bvh", None),
    ("bvh/bandai2_walk_active_001.bvh", None),
    ("bvh/bandai2_walk_masculine_001.bvh", None),
    ("bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh", None),
    ("gltf/CesiumMan.glb", None),
    ("gltf/RobotExpressive.glb", "Walking"),
    ("gltf/bandai1_walk_normal_001_blender_skeleton_only.glb", None),
)
# Our own keyframed walk, a control: its source has no skate, pop or penetration to forgive.
BUNDLED = "bundled walk.bvh (control)"
FPS = 30.0
STRAIGHT_S = 8.0
TURN_RADIUS = 2.5
CASES = (("0.6x", 0.6, False), ("1x", 1.0, False), ("1.5x", 1.5, False), ("turn", 1.0, True))


@dataclass(frozen=True)
class Criterion:
    """One row: how to read ours and the source's value, and whether ours passes."""

    name: str
    unit: str
    ours: Callable[[Q.Fidelity, Q.Comparison], float | None]
    source: Callable[[Q.Fidelity, Q.Comparison], float | None]
    passes: Callable[[Q.Fidelity, Q.Comparison, str], bool | None]


def _worst(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return min(known) if known else None


CRITERIA = (
    Criterion(
        "planted drift",
        "mm",
        lambda f, c: f.planted_drift_mm,
        lambda f, c: c.reference.planted_drift_mm,
        lambda f, c, k: f.planted_drift_mm <= 1.0,
    ),
    Criterion(
        "penetration",
        "mm",
        lambda f, c: f.penetration_mm,
        lambda f, c: c.reference.penetration_mm,
        lambda f, c, k: c.penetration_excess_mm <= 1.0,
    ),
    Criterion(
        "toe clearance",
        "mm",
        lambda f, c: _worst(f.toe_clearance_mm),
        lambda f, c: _worst(c.reference.toe_clearance_mm),
        lambda f, c, k: None if c.toe_clearance_deficit_mm is None else c.toe_clearance_deficit_mm <= 1.0,
    ),
    Criterion(
        "swing height",
        "mm",
        lambda f, c: _worst(f.swing_height_mm),
        lambda f, c: _worst(c.reference.swing_height_mm),
        lambda f, c, k: None if c.swing_height_deficit_mm is None else c.swing_height_deficit_mm <= 1.0,
    ),
    Criterion(
        "knee min",
        "deg",
        lambda f, c: min((n.min_deg for n in f.knees), default=None),
        lambda f, c: min((n.min_deg for n in c.reference.knees), default=None),
        lambda f, c, k: c.knee_overextension_deg <= 3.0 if k in ("1x", "turn") else None,
    ),
    Criterion(
        "knee pinned",
        "share",
        lambda f, c: c.knee_pinned_share,
        lambda f, c: max((n.straight_share for n in c.reference.knees), default=0.0),
        lambda f, c, k: c.knee_pinned_share == 0.0,
    ),
    Criterion(
        "knee accel",
        "m/s2",
        lambda f, c: f.knee_accel,
        lambda f, c: c.reference.knee_accel,
        lambda f, c, k: c.knee_accel_ratio <= 1.5,
    ),
    Criterion("pop ratio", "", lambda f, c: f.pop_ratio, lambda f, c: c.reference.pop_ratio, lambda f, c, k: f.pop_ratio <= 3.0),
    Criterion(
        "pelvis lowest",
        "cm",
        lambda f, c: f.pelvis_lowest_m * 100,
        lambda f, c: c.reference.pelvis_lowest_m * 100,
        lambda f, c, k: c.pelvis_drop_cm <= 3.0,
    ),
    Criterion(
        "window (1x)",
        "fails",
        lambda f, c: None,
        lambda f, c: None,
        lambda f, c, k: None,
    ),
)


def trajectory(speed: float, turn: bool) -> Trajectory:
    if turn:
        return Trajectory.from_segments([Straight(length=2.0, speed=speed), Arc(angle_deg=180.0, radius=TURN_RADIUS), Straight(length=2.0)])
    return Trajectory.from_segments([Straight(duration=STRAIGHT_S, speed=speed)])


# --- prepare: the canonical clip against the source window (independent reader) ---------------


def window_block(against: source_window.Against) -> dict[str, Any]:
    """The figures of a motion against its source window (tests/source_window.py), JSON-ready."""
    return {
        "body_cm": {label: [rms * 100, worst * 100] for label, (rms, worst) in against.body.items()},
        "feet_mm": [[worst * 1000, limit * 1000] for worst, limit in against.feet],
        "knee_deg": list(against.knee_deg),
        "ankle_peak_mm": [[ours * 1000, take * 1000] for ours, take in against.ankle_peak],
        "failures": against.failures(),
    }


def prepare_rows(block: dict[str, Any]) -> list[str]:
    rows = []
    for label, (rms, worst) in block["body_cm"].items():
        ok = rms <= source_window.BODY_RMS_M * 100 and worst <= source_window.BODY_MAX_M * 100
        rows.append(f"  {label:16s} RMS {rms:6.2f} cm (<= 1)   max {worst:6.2f} cm (<= 2.5) beyond the seam's  {_mark(ok)}")
    for k in range(2):
        worst, limit = block["feet_mm"][k]
        ours, take = block["ankle_peak_mm"][k]
        knee = block["knee_deg"][k]
        rows.append(f"  {'leg ' + str(k) + ' foot':16s} max {worst:6.1f} mm (<= slide + 5 = {limit:.1f})  {_mark(worst <= limit)}")
        rows.append(
            f"  {'leg ' + str(k) + ' knee':16s} max diff {knee:5.1f} deg beyond the seam's (<= 3)  {_mark(knee <= source_window.KNEE_DEG)}"
        )
        near = abs(ours - take) <= source_window.ANKLE_PEAK_M * 1000
        rows.append(f"  {'leg ' + str(k) + ' ankle peak':16s} {take:5.0f} -> {ours:5.0f} mm above standing (within 5)  {_mark(near)}")
    return rows


def _mark(ok: bool | None) -> str:
    return "" if ok is None else ("pass" if ok else "FAIL")


def _num(v: float | None, unit: str) -> str:
    if v is None:
        return "-"
    return f"{v:.2f}" if unit in ("share", "") else f"{v:.1f}"


# --- one clip ------------------------------------------------------------------------------------


def run_clip(data: Path, rel: str, animation: str | None, folder: Path) -> dict[str, Any]:
    path = bundled_clip_path() if rel == BUNDLED else data / rel
    loaded = read_clip(path, animation=animation)
    result = prepare(loaded.clip)
    phases, keyed = reference_phases(loaded, animation)
    reference = Q.reference_walk(loaded.clip, end_sites=end_sites(path), prepared=result, phases=phases, keyed_phases=keyed)
    own = Q.compare(reference.motion, reference)
    source_fid = own.reference
    model = build_model(result.canonical, load_profile())
    lo, hi = model.profile.speed_range
    v_clip = float(result.canonical.speed)
    character = Character(loaded.asset, result.placement) if isinstance(loaded.asset, GltfAsset) else None
    out: dict[str, Any] = {"clip": rel, "speed": v_clip, "cases": {}, "source": asdict(own)}
    for label, factor, turn in CASES:
        speed = float(np.clip(factor * v_clip, lo, hi))
        synth = synthesize_trajectory(model, trajectory(speed, turn), fps=FPS, start_standing=False, stop=False)
        file = folder / f"{Path(rel).stem}_{label}.glb"
        write_clip(to_character(synth.clip, model.canon.virtual), file, character=character)
        back = Q.motion_from_clip(read_clip(file).clip, tips_m=reference.tips_m, feet_m=reference.feet_m)
        fid = Q.fidelity(back)
        comparison = Q.compare(back, reference)
        out["cases"][label] = {
            "speed": speed,
            "fidelity": asdict(fid),
            "comparison": asdict(comparison),
            "criteria": {
                c.name: {"ours": c.ours(fid, comparison), "source": c.source(source_fid, own), "pass": c.passes(fid, comparison, label)}
                for c in CRITERIA
            },
        }
    win = source_window.window(path, animation, loaded, result)
    canon = result.canonical
    phase = np.arange(canon.clip.num_frames) / canon.clip.fps
    out["prepare"] = window_block(source_window.against(win, to_character(canon.clip, canon.virtual).world()[1], phase))
    walk = to_character(
        synthesize_trajectory(model, trajectory(v_clip, False), fps=FPS, start_standing=False, stop=False).clip, model.canon.virtual
    )
    at_1x = window_block(source_window.against(win, walk.world()[1], np.arange(walk.num_frames) / FPS))
    row = out["cases"]["1x"]["criteria"]["window (1x)"]
    row["ours"] = len(at_1x["failures"])
    row["pass"] = not at_1x["failures"] if lo <= v_clip <= hi else None
    out["cases"]["1x"]["window"] = at_1x
    return out


def print_clip(run: dict[str, Any]) -> None:
    cases = run["cases"]
    speeds = "  ".join(f"{k} {v['speed']:.2f}" for k, v in cases.items())
    print(f"\n{run['clip']}  (clip {run['speed']:.2f} m/s; m/s per case: {speeds})")
    header = f"  {'criterion':16s}{'unit':>6s}{'source':>9s}" + "".join(f"{k:>15s}" for k in cases)
    print(header)
    for c in CRITERIA:
        cells = []
        source = None
        for case in cases.values():
            row = case["criteria"][c.name]
            source = row["source"]
            cells.append(f"{_num(row['ours'], c.unit):>9s} {_mark(row['pass']):>4s}")
        print(f"  {c.name:16s}{c.unit:>6s}{_num(source, c.unit):>9s}" + "".join(f"{cell:>15s}" for cell in cells))
    print("  prepare: canonical clip vs the source window (independent reader), pelvis heading frame")
    for row in prepare_rows(run["prepare"]):
        print(row)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA, help="the shared clips' folder")
    parser.add_argument("--clip", action="append", help="only clips whose path contains this (repeatable)")
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    args = parser.parse_args()
    print(describe())
    if not args.data.is_dir():
        sys.exit(f"no shared clips at {args.data}")
    chosen = [c for c in (*CLIPS, (BUNDLED, None)) if not args.clip or any(k in c[0] for k in args.clip)]
    runs = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        for rel, animation in chosen:
            run = run_clip(args.data, rel, animation, Path(folder))
            print_clip(run)
            runs.append(run)
    cases = [(r["clip"], k, v) for r in runs if r["clip"] != BUNDLED for k, v in r["cases"].items()]
    clean = sum(all(row["pass"] is not False for row in v["criteria"].values()) for _, _, v in cases)
    print(f"\n{clean} of {len(cases)} shared clip x case runs meet every criterion ({time.perf_counter() - start:.0f} s)")
    for name in (c.name for c in CRITERIA):
        failed = sum(v["criteria"][name]["pass"] is False for _, _, v in cases)
        print(f"  {name:16s} fails in {failed:2d} of {len(cases)}")
    if args.json is not None:
        args.json.write_text(json.dumps({"machine": describe(), "runs": runs}, indent=1, default=float))


if __name__ == "__main__":
    main()
