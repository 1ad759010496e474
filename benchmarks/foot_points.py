"""Where the fidelity table's foot figures come from, frame by frame (issue 12).

    python benchmarks/foot_points.py [--data ../shared/data] [--clip NAME ...] [--case 1x ...]

For each chosen shared clip, first the reference walk (prepare's window of the source, as
benchmarks/fidelity.py measures it) and then our walk in each chosen case of that benchmark, at
its analysis rate (30 fps): per leg and foot point (ankle, toe, toe tip) the height it stands at,
its planted frames and the spread of their heights, its lowest frame and how far that is below
where it stands (penetration), its worst interior drift and on which frames, and each swing's minimum
toe clearance and apex per toe point. Then the canonical clip (at its own rate) against the source window read by
tests/independent.py (bvhio; pygltflib + numpy), not by our readers: per leg and point the
lowest frame of each and the largest height difference, and where the canonical clip pins
each joint. Heights are absolute (mm, Y up, in prepare's placement).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import fidelity
import independent
import source_window
from gaitwalk.api import synthesize_trajectory
from gaitwalk.cli.check import end_sites
from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import ANKLE, TOE, to_character
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.prep import contacts, prepare
from gaitwalk.io.clips import read_clip
from gaitwalk.io.export import Character, write_clip
from gaitwalk.io.gltf import GltfAsset
from gaitwalk.io.profile_file import load_profile


def describe(label: str, motion: Q.Motion) -> None:
    """Each foot point's standing height, planted frames, deepest dip and worst interior drift, and each swing's clearance."""
    a = Q._analyse(motion)
    print(f"  {label}: {len(a.positions)} frames at {Q.ANALYSIS_FPS:g} fps")
    for leg, side in enumerate(Q.SIDES):
        for k in range(a.feet.shape[2]):
            h = a.feet[:, leg, k, 1]
            standing = float(a.standing[leg, k])
            planted = a.planted[:, leg, k]
            spread = f"{np.percentile(h[planted], 5) * 1000:6.1f}..{np.percentile(h[planted], 95) * 1000:6.1f}" if planted.any() else "   -"
            runs = [(b, e, Q.ground_extent(a.feet[b:e, leg, k]) * 1000.0) for b, e in Q.interior_runs(h, standing)]
            b, e, drift = max(runs, key=lambda r: r[2], default=(0, 0, 0.0))
            low = int(np.argmin(h))
            print(
                f"    {side:5s} {Q.POINTS[k]:7s} stands {standing * 1000:6.1f}  planted {int(planted.sum()):3d} frames, p5..p95 {spread}"
                f"  lowest {h[low] * 1000:6.1f} at {low:3d} ({max(0.0, standing - h[low]) * 1000:4.1f} below)"
                f"  interior drift {drift:5.1f} on {b}..{e}"
            )
        speed = Q.ground_speeds(a.feet[:, leg, Q.TOE_POINT], Q.ANALYSIS_FPS)
        troughs = {
            Q.POINTS[k]: [round(c, 1) for c in Q.swing_clearances_mm(a.feet[:, leg, k, 1] - a.standing[leg, k], a.foot_down[:, leg], speed)]
            for k in range(Q.TOE_POINT, a.feet.shape[2])
        }
        apexes = {
            Q.POINTS[k]: [round(c, 1) for c in Q.swing_apexes_mm(a.feet[:, leg, k, 1] - a.standing[leg, k], a.foot_down[:, leg])]
            for k in range(Q.TOE_POINT, a.feet.shape[2])
        }
        print(f"    {side:5s} swings {Q.swings(a.foot_down[:, leg])}  minimum toe clearance per swing {troughs}  apex {apexes}")


def canonical_against_source(path: Path, animation: str | None, loaded: object, result: object, tips: dict[str, np.ndarray]) -> None:
    """The canonical clip's ankles, toes and (BVH) toe End Sites against the source window read independently."""
    win = source_window.window(path, animation, loaded, result)
    canon = result.canonical  # type: ignore[attr-defined]
    character = to_character(canon.clip, canon.virtual)
    rot, pos = character.world()
    n = canon.clip.num_frames
    phase = np.arange(n) / canon.clip.fps
    source = win.source_at(win.take_times(phase))
    names = character.skeleton.names
    print(f"  canonical clip ({n} frames at {canon.clip.fps:.1f} fps) against the source window (independent reader)")
    for leg in range(2):
        ankle, toe = int(win.legs[leg, ANKLE]), int(win.legs[leg, TOE])
        points = [("ankle", pos[:, ankle], source[:, ankle]), ("toe", pos[:, toe], source[:, toe])]
        if path.suffix.lower() == ".bvh" and names[toe] in tips:
            take = independent.bvh_world_positions(path, win.take_times(phase)).of([f"{names[toe]} End Site"])[:, 0]
            take = quat.rotate(win.placement.rotation, take * win.placement.scale) + win.placement.translation
            points.append(("toe tip", pos[:, toe] + quat.rotate(rot[:, toe], tips[names[toe]]), take))
        pinned = [contacts.intervals(canon.contacts[:, leg, c]) for c in range(2)]
        print(f"    leg {leg} pinned: ankle on {pinned[0]}, toe on {pinned[1]}")
        for label, ours, take in points:
            dy = (ours[:, 1] - take[:, 1]) * 1000.0
            worst = int(np.argmax(np.abs(dy)))
            print(
                f"    leg {leg} {label:7s} lowest ours {ours[:, 1].min() * 1000:6.1f} at {int(np.argmin(ours[:, 1])):3d},"
                f" take {take[:, 1].min() * 1000:6.1f} at {int(np.argmin(take[:, 1])):3d};"
                f" height ours - take {dy[worst]:+5.1f} at {worst:3d} (mean {dy.mean():+4.1f})"
            )


def run(data: Path, rel: str, animation: str | None, cases: list[str], folder: Path) -> None:
    path = data / rel
    loaded = read_clip(path, animation=animation)
    result = prepare(loaded.clip)
    reference = Q.reference_walk(loaded.clip, end_sites=end_sites(path), prepared=result)
    model = build_model(result.canonical, load_profile())
    lo, hi = model.profile.speed_range
    character = Character(loaded.asset, result.placement) if isinstance(loaded.asset, GltfAsset) else None
    print(f"\n{rel}")
    describe("source (reference walk)", reference.motion)
    for label, factor, turn in fidelity.CASES:
        if label not in cases:
            continue
        speed = float(np.clip(factor * float(result.canonical.speed), lo, hi))
        synth = synthesize_trajectory(model, fidelity.trajectory(speed, turn), fps=fidelity.FPS, start_standing=False, stop=False)
        file = folder / f"{Path(rel).stem}_{label}.glb"
        write_clip(to_character(synth.clip, model.canon.virtual), file, character=character)
        describe(f"ours {label} ({speed:.2f} m/s)", Q.motion_from_clip(read_clip(file).clip, tips_m=reference.tips_m))
    canonical_against_source(path, animation, loaded, result, reference.tips_m)


def main() -> None:
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=fidelity.DATA, help="the shared clips' folder")
    parser.add_argument("--clip", action="append", help="only clips whose path contains this (repeatable)")
    parser.add_argument("--case", action="append", help="only these cases of benchmarks/fidelity.py (default: 1x)")
    args = parser.parse_args()
    if not args.data.is_dir():
        sys.exit(f"no shared clips at {args.data}")
    chosen = [c for c in fidelity.CLIPS if not args.clip or any(k in c[0] for k in args.clip)]
    with tempfile.TemporaryDirectory() as folder:
        for rel, animation in chosen:
            run(args.data, rel, animation, args.case or ["1x"], Path(folder))


if __name__ == "__main__":
    main()
