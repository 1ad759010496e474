"""Issue 16's figures for a walk on a ground mesh, measured on what is written: the output file read
back by tests/independent.py's glTF reader, the ground by tests/terrain_oracle.py's rays against the
mesh's own triangles (never our grid), each joint's standing height from the same clip walked on
flat ground. ``python tests/terrain_walks.py`` prints them for the bundled walk and every shared
real clip on examples/terrain/strip.glb."""

from __future__ import annotations

import itertools
import math
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from gaitwalk.api import load_source, load_trajectory, synthesize_trajectory
from gaitwalk.cli.synth import run_job
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.quality import pop_ratio
from gaitwalk.gaitlib.synthesize import Synthesis
from gaitwalk.io.batch_file import SynthJob
from gaitwalk.io.gltf import GltfAsset
from gaitwalk.io.profile_file import load_profile
from gaitwalk.io.terrain_file import load_terrain
from independent import gltf_document, gltf_world_positions
from make_terrain import hill_height  # the hill's own formula, not the map's pixels
from terrain_oracle import gltf_triangles, ray_heights
from walk_metrics import contact_runs

Array = NDArray[np.float64]
REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
STRIP = REPO / "examples" / "terrain" / "strip.glb"
FPS = 30.0
PATH_FPS = 300.0  # the walk the pelvis's distance from the path is read from (WalkFigures)
# The strip (examples/make_terrain.py): the ramp's ground from z = 3 to 6.96 m; straight along it at 1.1 m/s.
RAMP = (3.0, 3.0 + 4.0 * np.cos(np.radians(8.0)))
STAIRS = RAMP[1] + 1.5  # the first riser down, after the 1.5 m landing
HILL = REPO / "examples" / "terrain" / "hill.yaml"
# A circle of 3 m radius centred 1.5 m off the hill's top: up, down and across slopes to 15 degrees.
HILL_PATH = "start: [-4.5, 0]\nheading: 0\nsegments:\n  - arc: {angle: 360, radius: 3, speed: 1.1}\n"

STRIP_PATH = "start: [0, 0.5]\nheading: 0\nsegments:\n  - straight: {length: 11.5, speed: 1.1}\n"
# The strip walked back from its far end: up the four steps, across the landing, down the ramp.
STRIP_BACK_PATH = "start: [0, 13.5]\nheading: 180\nsegments:\n  - straight: {length: 11.5, speed: 1.1}\n"


def real_clips() -> list[str]:
    """Every shared real clip (``path[:animation]`` under ../shared/data), none when it is absent."""
    if not DATA.is_dir():
        return []
    return [
        *(f"bvh/{p.name}" for p in sorted((DATA / "bvh").glob("*.bvh"))),
        "gltf/CesiumMan.glb",
        "gltf/RobotExpressive.glb:Walking",
        "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb",
    ]


@dataclass(frozen=True)
class WalkFigures:
    """planted_mm: the worst planted ankle or toe off its flat-ground standing height above the
    surface; drift_mm: the worst planted drift; below_mm: the deepest any foot joint goes below its
    standing height above the surface (positive: below), and flat_below_mm the same on flat ground
    (some clips' own feet dip below their standing height: RobotExpressive's ankle by 8.6 mm); pelvis_cm: the worst difference on the ramp
    between the pelvis's height above the ground and the flat walk's at the same place in the same
    step (_flat_at_phase); pop_ratio and
    flat_pop_ratio; path_worst_m, path_end_m: the pelvis's largest distance from the path, and at the
    last loop end, read from the walk synthesized at PATH_FPS (at the file's 30 fps a loop end
    shows on the first frame after it, and the pelvis's own surge and sway over up to that frame
    read as distance from the path: bandai2 masculine's 17 mm at every loop end on flat ground,
    1 mm at the loop end itself); quarter_stride_m: the flat-ground limit of the first
    (tests/test_walker.py)."""

    planted_mm: float
    drift_mm: float
    below_mm: float
    flat_below_mm: float
    pelvis_cm: float
    pop_ratio: float
    flat_pop_ratio: float
    path_worst_m: float
    path_end_m: float
    quarter_stride_m: float


def _written(
    clip: Path | None,
    anim: str | None,
    trajectory: Path,
    terrain: Path | None,
    folder: Path,
    name: str,
    stands: bool = False,
    profile: Path | None = None,
) -> tuple[Synthesis, object, Array]:
    """The walk as ``gaitwalk synth`` writes it (run_job), its synthesis, and every joint's world
    positions read back from the file, ordered as the canonical skeleton. stands: from standing
    to standing (synth's default); else walking all the way (--no-start-standing --no-stop).
    profile: the gait profile file (None: the bundled default)."""
    out = folder / f"{name}.glb"
    run_job(
        SynthJob(
            output=out, clip=clip, anim=anim, profile=profile, trajectory=trajectory, terrain=terrain, start_standing=stands, stop=stands
        )
    )
    source = load_source(clip, anim)
    model = build_model(source.canonical, load_profile(profile), None if terrain is None else load_terrain(terrain))
    result = synthesize_trajectory(model, load_trajectory(trajectory), FPS, start_standing=stands, stop=stands)
    frames = result.clip.num_frames
    read = gltf_world_positions(out, np.arange(frames) / FPS)
    doc = gltf_document(out)
    skin = {doc.nodes[j].name: j for j in doc.skins[0].joints}  # the skeleton's nodes (a mesh node may share a name)
    names = list(model.canon.clip.skeleton.names)
    for v, driven in model.canon.virtual:  # an IK rig's virtual joint is where the joint it drives is
        names[v] = names[driven] if driven >= 0 else ""
    positions = np.full((frames, len(names), 3), np.nan)
    shown = [j for j, name in enumerate(names) if name]
    # A character is written in its own units (the bandai glTF's centimetres): metres here.
    unit = source.placement.scale if isinstance(source.asset, GltfAsset) and source.placement is not None else 1.0
    positions[:, shown] = read.of_nodes([skin[names[j]] for j in shown]) * unit
    return result, model, positions


def figures(
    spec: str | None,
    ground: Path = STRIP,
    path_text: str = STRIP_PATH,
    until_z: float = np.inf,
    height: Callable[[Array, Array], Array] | None = None,
    pelvis_over: tuple[float, float] | None = RAMP,
) -> WalkFigures:
    """Issue 16's figures for clip ``spec`` (None: the bundled walk) walked on ``ground``, over the
    frames before the pelvis first passes ``until_z``; the ground's heights by ``height`` (x, z)
    (None: rays against a glTF's triangles); the pelvis compared over z in ``pelvis_over`` (None:
    not compared, pelvis_cm NaN)."""
    clip, anim = (None, None) if spec is None else (DATA / spec.partition(":")[0], spec.partition(":")[2] or None)
    if height is None:
        triangles = gltf_triangles(ground)

        def height(x: Array, z: Array) -> Array:
            return ray_heights(triangles, x, z)

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        trajectory = folder / "path.yaml"
        trajectory.write_text(path_text)
        flat, model, flat_p = _written(clip, anim, trajectory, None, folder, "flat")
        walk, ground_model, p = _written(clip, anim, trajectory, ground, folder, "ground")
        fine = synthesize_trajectory(ground_model, load_trajectory(trajectory), PATH_FPS, start_standing=False, stop=False)
    past = np.nonzero(p[:, model.canon.pelvis, 2] > until_z)[0]
    fine_frames = len(fine.step)
    if past.size:
        end = int(past[0])
        fine_frames = int(np.ceil(end / FPS * PATH_FPS))
        p, walk = p[:end], replace(walk, contacts=walk.contacts[:end], step=walk.step[:end])
    legs = model.canon.legs
    read = np.isfinite(p[0, :, 0])  # every joint but an IK rig's undriven virtual ones
    feet = [int(legs[leg, col]) for leg in range(2) for col in (2, 3)]
    standing = np.array([np.median(flat_p[flat.contacts[:, leg, col - 2], legs[leg, col], 1]) for leg in range(2) for col in (2, 3)])
    foot_p = p[:, feet]
    above = foot_p[..., 1] - height(foot_p[..., 0], foot_p[..., 2])
    planted_off, drift = 0.0, 0.0
    for n, (leg, col) in enumerate((leg, col) for leg in range(2) for col in (0, 1)):
        planted = walk.contacts[:, leg, col]
        if not np.isfinite(standing[n]):  # an IK rig's undriven virtual toe: not in the file
            continue
        if planted.any():
            planted_off = max(planted_off, float(np.abs(above[planted, n] - standing[n]).max()))
        for a, b in contact_runs(planted):
            seg = foot_p[a : b + 1, n]
            drift = max(drift, float(np.linalg.norm(seg - seg[0], axis=1).max()))
    below = float(np.nanmax(standing[None, :] - above))
    flat_below = float(np.nanmax(standing[None, :] - flat_p[:, feet, 1]))
    pelvis = model.canon.pelvis
    frames = min(len(p), len(flat_p))
    pelvis_cm = math.nan
    if pelvis_over is not None:
        pz = p[:frames, pelvis, 2]
        over = (pz > pelvis_over[0]) & (pz < pelvis_over[1])
        pelvis_above = p[:frames, pelvis, 1] - height(p[:frames, pelvis, 0], pz)
        flat_there = _flat_at_phase(flat, flat_p[:, pelvis], pelvis_over, walk.step[:frames])
        pelvis_cm = float(np.nanmax(np.abs(pelvis_above - flat_there)[over])) * 100.0
    err = np.linalg.norm(fine.root[:fine_frames, [0, 2]] - fine.ideal[:fine_frames], axis=1)
    step = fine.step[:fine_frames]
    loop_ends = np.nonzero((step[1:] == 0) & (step[:-1] == 1))[0] + 1
    loop_ends = loop_ends[loop_ends < min(fine.driven_frames + 1, fine_frames)]
    return WalkFigures(
        planted_mm=planted_off * 1000.0,
        drift_mm=drift * 1000.0,
        below_mm=below * 1000.0,
        flat_below_mm=flat_below * 1000.0,
        pelvis_cm=pelvis_cm,
        pop_ratio=pop_ratio(p[:, read]),
        flat_pop_ratio=pop_ratio(flat_p[:, read]),
        path_worst_m=float(err.max()),
        path_end_m=float(err[loop_ends[-1]]),
        quarter_stride_m=0.25 * 2.0 * float(model.profile.step_length(np.array(1.1))),
    )


def _phases(step: NDArray[np.int64]) -> Array:
    """Each frame's place in its step: the canonical step (0 or 1) plus how far the frame is from
    that step's first frame to the next step's (NaN after the last step's start)."""
    starts = np.concatenate(([0], np.nonzero(step[1:] != step[:-1])[0] + 1))
    phase = np.full(len(step), np.nan)
    for a, b in itertools.pairwise(starts):
        phase[a:b] = step[a] + (np.arange(a, b) - a) / (b - a)
    return phase


def _flat_at_phase(flat: Synthesis, flat_pelvis: Array, over: tuple[float, float], step: NDArray[np.int64]) -> Array:
    """The flat walk's pelvis height at the same place in the same canonical step as each frame of
    a walk whose steps are ``step``: the mean over the flat walk's steps whose frames all lie over
    z in ``over``, each interpolated at that place. A walk whose steps quicken on a slope (the
    profile's cadence, or a step shortened to what its legs reach) is compared at the same point
    of its gait, not at the same frame, where the flat walk is elsewhere in its bob."""
    flat_phase = _phases(flat.step)
    inside = (flat_pelvis[:, 2] > over[0]) & (flat_pelvis[:, 2] < over[1])
    curves: list[list[tuple[Array, Array]]] = [[], []]
    for whole in np.unique(np.floor(flat_phase[np.isfinite(flat_phase)])):
        starts = np.nonzero(np.floor(flat_phase) == whole)[0]
        for run in np.split(starts, np.nonzero(np.diff(starts) > 1)[0] + 1):
            if inside[run].all():
                # The step's curve from its first frame to the next step's first (phase 1).
                ends = np.append(flat_phase[run] - whole, 1.0)
                heights = flat_pelvis[np.append(run, run[-1] + 1), 1]
                curves[int(whole)].append((ends, heights))
    phase = _phases(step)
    there = np.full(len(step), np.nan)
    for k in range(2):
        at = np.floor(phase) == k
        if curves[k]:
            there[at] = np.mean([np.interp(phase[at] - k, u, y) for u, y in curves[k]], axis=0)
    return there


@dataclass(frozen=True)
class RampSteps:
    """Steps planted on the ramp's middle (0.5 m in from either end) against the same path's steps
    there on flat ground, from the ankles' world positions read back from the written files: the
    mean step length along the path and the mean time from one landing to the next, each as a
    ratio of the ramp's to the flat walk's; steps: how many steps on the ramp were measured."""

    length_ratio: float
    time_ratio: float
    steps: int


def _ramp_plants(model: object, p: Array) -> tuple[Array, Array]:
    """Times from one landing to the next and step lengths along the path (z) of every step whose
    planted ankles, this one and the previous one, lie on the ramp's middle. A footprint is where
    an ankle moves under 0.1 m/s horizontally for 4 frames or more, its runs of such frames within
    8 cm of each other one footprint (a foot rolling from heel to toe moves its ankle a little:
    RobotExpressive's 5 cm); it lands at its first."""
    onsets: list[float] = []
    places: list[float] = []
    leg_of: list[int] = []
    for leg in range(2):
        ankle = p[:, int(model.canon.legs[leg, 2])]  # type: ignore[attr-defined]
        still = np.linalg.norm(np.diff(ankle[:, [0, 2]], axis=0), axis=1) * FPS < 0.1
        for a, b in contact_runs(still):
            z = float(np.median(ankle[a : b + 1, 2]))
            if b - a < 3 or (places and leg_of[-1] == leg and abs(z - places[-1]) < 0.08):
                continue
            onsets.append(a / FPS)
            places.append(z)
            leg_of.append(leg)
    order = np.argsort(onsets)
    t, z = np.array(onsets)[order], np.array(places)[order]
    on_ramp = (np.minimum(z[1:], z[:-1]) > RAMP[0] + 0.5) & (np.maximum(z[1:], z[:-1]) < RAMP[1] - 0.5)
    return np.diff(t)[on_ramp], np.abs(np.diff(z))[on_ramp]


def ramp_steps(spec: str | None, path_text: str = STRIP_PATH, profile: Path | None = None) -> RampSteps:
    """How clip ``spec`` (None: the bundled walk) steps on the ramp of the strip walked along
    ``path_text`` (up it along STRIP_PATH, down it along STRIP_BACK_PATH) with gait profile file
    ``profile`` (None: the bundled default), against the same walk on flat ground."""
    clip, anim = (None, None) if spec is None else (DATA / spec.partition(":")[0], spec.partition(":")[2] or None)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        trajectory = folder / "path.yaml"
        trajectory.write_text(path_text)
        _, model, flat_p = _written(clip, anim, trajectory, None, folder, "flat", profile=profile)
        _, _, p = _written(clip, anim, trajectory, STRIP, folder, "ground", profile=profile)
    flat_times, flat_lengths = _ramp_plants(model, flat_p)
    times, lengths = _ramp_plants(model, p)
    return RampSteps(float(lengths.mean() / flat_lengths.mean()), float(times.mean() / flat_times.mean()), len(lengths))


def main() -> None:
    head = f"{'clip':56} planted mm  drift mm  below (flat) mm  pelvis cm  pop (flat)   path worst/end m (limit)"
    print(f"the 15 degree hill (examples/terrain/hill.yaml) on a circle\n{head}")
    for spec in [None, *real_clips()]:
        _print(spec, figures(spec, HILL, HILL_PATH, height=hill_height, pelvis_over=None))
    for title, until in (
        ("up to the stairs (the first riser less 0.5 m)", STAIRS - 0.5),
        ("the whole strip, stairs down included", np.inf),
    ):
        print(f"{title}\n{head}")
        for spec in [None, *real_clips()]:
            _print(spec, figures(spec, until_z=until))
    print(f"the strip walked back, stairs up and the ramp down\n{head}")
    for spec in [None, *real_clips()]:
        _print(spec, figures(spec, path_text=STRIP_BACK_PATH, pelvis_over=None))
    print("steps on the ramp's middle against flat ground: length and landing-to-landing time ratios (steps)")
    for spec in [None, *real_clips()]:
        up, down = ramp_steps(spec), ramp_steps(spec, STRIP_BACK_PATH)
        print(
            f"{(spec or 'bundled')[:56]:56} up {up.length_ratio:.3f} {up.time_ratio:.3f} ({up.steps})  "
            f"down {down.length_ratio:.3f} {down.time_ratio:.3f} ({down.steps})",
            flush=True,
        )


def _print(spec: str | None, f: WalkFigures) -> None:
    print(
        f"{(spec or 'bundled')[:56]:56} {f.planted_mm:10.2f} {f.drift_mm:9.2f} "
        f"{f.below_mm:6.2f} ({f.flat_below_mm:5.2f}) {f.pelvis_cm:10.2f} "
        f"{f.pop_ratio:5.2f} ({f.flat_pop_ratio:4.2f})  {f.path_worst_m:.3f} / {f.path_end_m:.3f} ({f.quarter_stride_m:.3f})",
        flush=True,
    )


if __name__ == "__main__":
    main()
