"""Issue 16's stairs at the issue's limits: on stairs made here, treads 28 to 40 cm deep and risers
up to 18 cm, walked up four steps, across a landing and down four, every landing puts its ankle
and toe on one tread. Measured on what is written (the glTF read back by tests/independent.py's
reader; an IK rig's undriven virtual toe, which the file does not have, from the synthesis), the
ground by rays against the mesh's own triangles (tests/terrain_oracle.py), never our grid."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np
import pytest

import terrain_walks
from gaitwalk.gaitlib.quality import pop_ratio
from make_terrain import profile_quads, quads_glb
from terrain_oracle import gltf_triangles, ray_heights
from walk_metrics import contact_runs

FLAT_M, LANDING_M, STEPS = 2.0, 1.5, 4
# (tread, rise) in m: the shortest tread with the highest riser, the strip's, and the deepest.
STAIRS = [(0.28, 0.18), (0.30, 0.15), (0.35, 0.15), (0.40, 0.18)]
ONE_TREAD_M = 0.001  # the ground between a landing's ankle and toe: flat to within this
PLANTED_M = 0.006  # issue 16: a planted ankle or toe within this of its flat-ground standing height above the ground
BELOW_M = 0.005  # issue 16: no foot joint more than this below its standing height above the ground, at any frame
POP_RATIO = 3.0  # issue 16: the walk's pop ratio (gaitwalk.gaitlib.quality.pop_ratio) at most this


def stairs_profile(tread: float, rise: float) -> list[tuple[float, float]]:
    """(z, y) of flat ground, STEPS risers up, a landing, STEPS risers down and flat ground again."""
    points = [(0.0, 0.0)]
    z, y = FLAT_M, 0.0
    for going, run in ((1.0, tread), (-1.0, tread)):
        for k in range(STEPS):
            points.append((z, y))
            y += going * rise
            points.append((z, y))
            z += LANDING_M if going > 0 and k == STEPS - 1 else run
    points.append((z + FLAT_M, y))
    return points


Landing = tuple[int, int, np.ndarray, np.ndarray, float, float]


@functools.cache
def _landings(spec: str | None, tread: float, rise: float) -> tuple[list[Landing], np.ndarray, float, float]:
    """Every stance of the walk over the stairs: (frame, leg, its ankle's and its toe's place where
    each is first planted, the most each of them stands off its flat-ground standing height above
    the ground while planted); the stairs' triangles as the file the walk was given has them; the
    deepest any ankle or toe goes below its standing height above the ground, at any frame; and the
    pop ratio of every joint the file has."""
    clip, anim = (None, None) if spec is None else (terrain_walks.DATA / spec.partition(":")[0], spec.partition(":")[2] or None)
    profile = stairs_profile(tread, rise)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        ground = folder / "stairs.glb"
        ground.write_bytes(quads_glb(profile_quads(profile), "stairs"))
        trajectory = folder / "path.yaml"
        trajectory.write_text(f"start: [0, 0.5]\nheading: 0\nsegments:\n  - straight: {{length: {profile[-1][0] - 1.0:.3f}, speed: 1.1}}\n")
        flat, model, flat_p = terrain_walks._written(clip, anim, trajectory, None, folder, "flat")
        walk, _, p = terrain_walks._written(clip, anim, trajectory, ground, folder, "walk")
        triangles = gltf_triangles(ground)
    synthesized, flat_synthesized = walk.clip.world()[1], flat.clip.world()[1]
    legs = model.canon.legs
    out, below = [], 0.0
    for leg in range(2):
        joints = [int(legs[leg, 2]), int(legs[leg, 3])]
        # An IK rig's undriven virtual toe is not in the file: where the synthesis puts it.
        read = [p[:, j] if np.isfinite(p[0, j, 0]) else synthesized[:, j] for j in joints]
        flat_read = [flat_p[:, j] if np.isfinite(flat_p[0, j, 0]) else flat_synthesized[:, j] for j in joints]
        standing = [float(np.median(flat_read[c][flat.contacts[:, leg, c], 1])) for c in range(2)]
        for c in range(2):
            below = max(below, float(np.nanmax(standing[c] - (read[c][:, 1] - ray_heights(triangles, read[c][:, 0], read[c][:, 2])))))
        for a, b in contact_runs(walk.contacts[:, leg, 0] | walk.contacts[:, leg, 1]):
            planted = [np.arange(a, b + 1)[walk.contacts[a : b + 1, leg, c]] for c in range(2)]
            if not all(len(f) for f in planted):
                continue
            places = [read[c][planted[c][0]] for c in range(2)]
            off = []
            for c in range(2):
                at = read[c][planted[c]]
                off.append(float(np.abs(at[:, 1] - ray_heights(triangles, at[:, 0], at[:, 2]) - standing[c]).max()))
            out.append((a, leg, places[0], places[1], off[0], off[1]))
    return sorted(out, key=lambda landing: landing[0]), triangles, below, pop_ratio(p[:, np.isfinite(p[0, :, 0])])


@pytest.mark.parametrize(("tread", "rise"), STAIRS)
@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_every_landing_puts_its_ankle_and_toe_on_one_tread(spec: str | None, tread: float, rise: float) -> None:
    """Each stance's ankle and toe, where each is first planted, stand on one surface: the ground
    under the line between them (200 rays) is flat to 1 mm, so no riser runs between them; and
    each stands at its flat-ground standing height above the ground (issue 16's 6 mm) throughout.
    Its landing looked for in 2.5 mm steps for where its ankle and toe bore with 1.5 grid cells of
    room (terrain.c before ground_landing placed it), RobotExpressive's left foot stood with its
    ankle on a tread and its toe over the next one down, 18 cm above it, on the 28 cm treads and
    at the top of the 35 cm stairs going down (15 cm), and on the 30 cm treads its toe 117 mm off
    its height: its toe, which the file does not have, unmeasured by the walks on the strip."""
    first_riser, last_riser = FLAT_M, stairs_profile(tread, rise)[-2][0]
    landings, triangles = _landings(spec, tread, rise)[:2]
    on_stairs = [landing for landing in landings if first_riser - 0.5 < landing[2][2] < last_riser + 0.5]
    assert len(on_stairs) >= 4, f"{spec}: {len(on_stairs)} landings on the stairs"
    for frame, leg, ankle, toe, ankle_off, toe_off in on_stairs:
        line = ankle[None, :] + np.linspace(0.0, 1.0, 200)[:, None] * (toe - ankle)[None, :]
        ground = ray_heights(triangles, line[:, 0], line[:, 2])
        where = f"{spec}, {tread * 100:.0f} cm treads, {rise * 100:.0f} cm risers: leg {leg} landing at frame {frame}"
        where += f", ankle z {ankle[2]:.3f}, toe z {toe[2]:.3f}"
        assert np.ptp(ground) <= ONE_TREAD_M, f"{where}: the ground between them spans {np.ptp(ground) * 1000:.0f} mm"
        assert max(ankle_off, toe_off) <= PLANTED_M, f"{where}: planted {ankle_off * 1000:.1f} / {toe_off * 1000:.1f} mm off their height"


@pytest.mark.parametrize(("tread", "rise"), STAIRS)
@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_no_foot_joint_goes_below_its_standing_height(spec: str | None, tread: float, rise: float) -> None:
    """Issue 16: over the whole walk up and down the stairs, no ankle or toe is more than 5 mm below
    its flat-ground standing height above the ground (rays against the mesh's triangles) at any
    frame: the swing foot clears each riser and nosing, and no planted foot sinks."""
    below = _landings(spec, tread, rise)[2]
    where = f"{spec}, {tread * 100:.0f} cm treads, {rise * 100:.0f} cm risers"
    assert below <= BELOW_M, f"{where}: a foot joint {below * 1000:.1f} mm below its standing height"


@pytest.mark.parametrize(("tread", "rise"), STAIRS)
@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_the_walk_over_the_stairs_does_not_pop(spec: str | None, tread: float, rise: float) -> None:
    """Issue 16's pop ratio within 3 over the walk up and down the stairs, as on the strip and the
    hill (tests/test_terrain.py): no joint's second difference more than 3 times the 99th percentile
    of all of them. A swing foot that holds a tread's height until it is over the next one down
    and then drops onto it in a frame, or a landing leg snapped straight, shows here."""
    pop = _landings(spec, tread, rise)[3]
    where = f"{spec}, {tread * 100:.0f} cm treads, {rise * 100:.0f} cm risers"
    assert pop <= POP_RATIO, f"{where}: pop ratio {pop:.2f}"
