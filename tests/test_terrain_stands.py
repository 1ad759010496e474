"""Issue 14's standing on terrain (issue 16's strip): a walk that starts from standing, stops to
standing halfway up the 8 degree ramp, starts again and stops on the landing keeps its standing
feet on the ground and still. Measured on what is written (the glTF read back by
tests/independent.py's reader), the ground by rays against the mesh's own triangles, each foot
joint's standing height from the same walk on flat ground."""

from __future__ import annotations

import functools
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import terrain_walks
from gaitwalk.gaitlib.model import GaitModel
from gaitwalk.gaitlib.synthesize import Synthesis
from make_terrain import hill_height  # the hill's own formula, not the map's pixels
from terrain_oracle import gltf_triangles, ray_heights
from walk_metrics import contact_runs, planted_drift

FPS = terrain_walks.FPS
# Stand 2 s at the strip's near end, walk to z = 4.5 m (the ramp runs from 3 to 6.96 m), stand 4 s
# on the ramp (the walker settles over a second and starts again a second early), walk on to
# z = 7.7 m on the landing, stand 3 s.
STOPS = ((0.0, 0.5), (0.0, 4.5), (0.0, 7.7))
PATH = (
    "start: [0, 0.5]\nheading: 0\nsegments:\n  - stand: 2\n  - straight: {length: 4.0, speed: 1.1}\n  - stand: 4\n"
    "  - straight: {length: 3.2, speed: 1.1}\n  - stand: 3\n"
)
STILL_S = 0.5  # a stand: the feet and the pelvis unmoved this long at least
FILE_EPS = 1e-5  # m: a still joint read back from the file's float32 keys


def _stands(positions: np.ndarray) -> list[tuple[int, int]]:
    """[a, b] frame runs of at least STILL_S in which none of the joints (positions (F, J, 3)) moves."""
    still = np.r_[False, np.nanmax(np.abs(np.diff(positions, axis=0)), axis=(1, 2)) <= FILE_EPS]
    return [(a - 1, b) for a, b in contact_runs(still) if b - a + 2 >= STILL_S * FPS]


@functools.cache
def _written_walks(spec: str | None, path: str, ground: Path) -> tuple[GaitModel, Synthesis, np.ndarray, Synthesis, np.ndarray]:
    """The model, and for path on flat ground and on ground: the synthesis and every joint's world
    positions read back from what gaitwalk synth writes."""
    clip, anim = (None, None) if spec is None else (terrain_walks.DATA / spec.partition(":")[0], spec.partition(":")[2] or None)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        trajectory = folder / "path.yaml"
        trajectory.write_text(path)
        flat, model, flat_p = terrain_walks._written(clip, anim, trajectory, None, folder, "flat", stands=True)
        walk, _, p = terrain_walks._written(clip, anim, trajectory, ground, folder, "ground", stands=True)
    return model, flat, flat_p, walk, p


def _walks(spec: str | None, path: str = PATH, ground: Path = terrain_walks.STRIP) -> tuple[GaitModel, np.ndarray, np.ndarray]:
    """The model, and every joint's world positions read back from what gaitwalk synth writes for
    path on flat ground and on ground."""
    model, _, flat_p, _, p = _written_walks(spec, path, ground)
    return model, flat_p, p


def _feet(model: GaitModel, flat_p: np.ndarray, p: np.ndarray) -> tuple[list[int], list[int], np.ndarray]:
    """The foot joints (ankle and toe of each leg), which of them the file has (an IK rig's undriven
    virtual toe is not in it), and each one's standing height on flat ground (its first stand)."""
    legs = model.canon.legs
    feet = [int(legs[leg, col]) for leg in range(2) for col in (2, 3)]
    shown = [n for n, j in enumerate(feet) if np.isfinite(p[0, j, 0])]
    body = [*feet, model.canon.pelvis]
    standing = np.array([flat_p[_stands(flat_p[:, body])[0][0], j, 1] for j in feet])
    return feet, shown, standing


@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_stands_on_the_ramp_and_the_landing_keep_the_feet_on_the_ground_and_still(spec: str | None) -> None:
    """Three stands (feet and pelvis unmoved for 0.5 s), each within 15 cm of where the path rests, the
    feet unmoved through each, and every foot joint on the ground at the height it stands at on
    flat ground (within issue 16's 6 mm for a planted joint). A closing foot lifted as the clip's
    heel strike is, not where it stands flat, stood 6.0-7.4 mm low on the ramp (Bandai normal, sad,
    tired)."""
    model, flat_p, p = _walks(spec)
    feet, shown, standing = _feet(model, flat_p, p)
    triangles = gltf_triangles(terrain_walks.STRIP)
    foot_p = p[:, feet][:, shown]
    stands = _stands(p[:, [*(feet[n] for n in shown), model.canon.pelvis]])
    pelvis = p[:, model.canon.pelvis]
    at = [pelvis[a, [0, 2]] for a, _ in stands]
    assert len(stands) == len(STOPS), f"{spec}: stands at {np.round(at, 2).tolist()}"
    for (a, b), point, stop in zip(stands, at, STOPS, strict=True):
        assert np.linalg.norm(point - stop) <= 0.15, f"{spec}: stands at {np.round(point, 3)}, the path rests at {stop}"
        moved = np.abs(foot_p[a : b + 1] - foot_p[a]).max()
        assert moved <= FILE_EPS, f"{spec}: feet move {moved * 1000:.3f} mm standing at {stop}"
        ground = ray_heights(triangles, foot_p[a, :, 0], foot_p[a, :, 2])
        off = (foot_p[a, :, 1] - ground) - standing[shown]
        assert np.abs(off).max() <= 0.006, f"{spec}: standing at {stop} the feet stand {np.round(off * 1000, 1)} mm off their height"


@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_no_foot_goes_below_the_ground_through_the_starts_and_stops_on_the_ramp(spec: str | None) -> None:
    """Issue 16's limit through the whole walk, its starts, braking and closing steps included: no
    foot joint more than 5 mm below its standing height above the ground, beyond what the clip's
    own feet dip below it in the same walk on flat ground."""
    model, flat_p, p = _walks(spec)
    feet, shown, standing = _feet(model, flat_p, p)
    foot_p = p[:, feet][:, shown]
    triangles = gltf_triangles(terrain_walks.STRIP)
    below = standing[shown][None, :] - (foot_p[..., 1] - ray_heights(triangles, foot_p[..., 0], foot_p[..., 2]))
    flat_below = max(float(np.nanmax(standing[shown][None, :] - flat_p[:, feet][:, shown][..., 1])), 0.0)
    frame = int(np.nanargmax(np.nanmax(below, axis=1)))
    assert np.nanmax(below) <= 0.005 + flat_below, (
        f"{spec}: a foot joint goes {np.nanmax(below) * 1000:.1f} mm below its standing height at frame {frame} "
        f"(flat ground: {flat_below * 1000:.1f} mm)"
    )


# Walks that start standing on raised ground: on the hill's flank 0.43 m up, where it slopes 12
# degrees (its circle's start, a quarter of it walked), and halfway up the strip's ramp.
RAISED = {
    "hill": (
        "start: [-4.5, 0]\nheading: 0\nsegments:\n  - stand: 2\n  - arc: {angle: 90, radius: 3, speed: 1.1}\n  - stand: 2\n",
        terrain_walks.HILL,
    ),
    "ramp": (
        "start: [0, 4.5]\nheading: 0\nsegments:\n  - stand: 2\n  - straight: {length: 3.2, speed: 1.1}\n  - stand: 2\n",
        terrain_walks.STRIP,
    ),
}


def _heights(ground: Path) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    if ground == terrain_walks.HILL:
        return hill_height
    triangles = gltf_triangles(ground)
    return lambda x, z: ray_heights(triangles, x, z)


@pytest.mark.parametrize("where", sorted(RAISED))
@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_a_walk_that_starts_standing_on_raised_ground_stands_on_it(spec: str | None, where: str) -> None:
    """A walk that starts from standing on raised, sloping ground stands on it from its first frame:
    feet and pelvis still, each foot joint at its flat-ground standing height above the ground
    (within 6 mm), and through its start and the walk on, no foot joint more than 5 mm below that
    beyond what the clip's own feet dip on flat ground. Without the ground it stood as on flat
    ground at y = 0 (0.43 m inside the hill, 0.56 m inside the ramp)."""
    path, ground = RAISED[where]
    model, flat_p, p = _walks(spec, path, ground)
    feet, shown, standing = _feet(model, flat_p, p)
    height = _heights(ground)
    stands = _stands(p[:, [*(feet[n] for n in shown), model.canon.pelvis]])
    assert stands and stands[0][0] == 0, f"{spec}: no still stand from the first frame (stands {stands})"
    foot_p = p[:, feet][:, shown]
    above = foot_p[..., 1] - height(foot_p[..., 0], foot_p[..., 2])
    off = above[0] - standing[shown]
    assert np.abs(off).max() <= 0.006, f"{spec}: standing at the start the feet stand {np.round(off * 1000, 1)} mm off their height"
    below = standing[shown][None, :] - above
    flat_below = max(float(np.nanmax(standing[shown][None, :] - flat_p[:, feet][:, shown][..., 1])), 0.0)
    frame = int(np.nanargmax(np.nanmax(below, axis=1)))
    assert np.nanmax(below) <= 0.005 + flat_below, (
        f"{spec}: a foot joint goes {np.nanmax(below) * 1000:.1f} mm below its standing height at frame {frame} "
        f"(flat ground: {flat_below * 1000:.1f} mm)"
    )


def _settlings(model: GaitModel, flat_p: np.ndarray, p: np.ndarray, from_rest: bool = False) -> list[tuple[int, np.ndarray]]:
    """Each settling into standing after a stop: the frame after its closing foot has come down
    (a frame in which a foot joint moves more than 1 mm, then at least STILL_S with none that
    does, and the one that ends it; from_rest: the first frame after that move in which none
    moves beyond the file's float32 keys), and (F,) the most any foot joint the file has moves
    each frame from there to the end of the stand that follows (_stands, feet and pelvis still)
    or, where none does, to the next move over 1 mm."""
    feet, shown, _ = _feet(model, flat_p, p)
    step = np.nanmax(np.abs(np.diff(p[:, feet][:, shown], axis=0)), axis=(1, 2))
    big = np.nonzero(step > 1e-3)[0]
    ends = [b for _, b in _stands(p[:, [*(feet[n] for n in shown), model.canon.pelvis]])]
    settlings = []
    for moved, next_moved in zip(big, [*big[1:], len(step)], strict=True):
        if next_moved - moved < STILL_S * FPS:
            continue
        down = int(moved) + 2
        if from_rest:
            down = int(moved) + 1 + int(np.argmax(step[moved + 1 : next_moved] <= FILE_EPS))
        end = min((b for b in ends if down <= b <= next_moved), default=int(next_moved))
        settlings.append((down, step[down:end]))
    return settlings


@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_a_stop_on_the_hill_settles_into_standing_without_moving_the_feet(spec: str | None) -> None:
    """The hill walk (a quarter of its circle across the flank, from standing to standing): once
    the closing foot is down, no foot joint moves (beyond the file's float32 keys) while the pose
    settles into standing. The feet stand flat on the ground as the walk stood them; measured flat
    by the ground's slope between ankle and toe instead, both feet rolled 0.8 degrees about their
    toes as they settled, the ankles moving 0.08-0.26 mm a frame over 15-23 frames. Timed to land as
    the walker comes to rest, CesiumMan's closing foot came down its last mm at up to 0.82 mm a frame
    over 3 frames of the settling (on the ramp's landing, 0.75 mm over 4)."""
    path, ground = RAISED["hill"]
    down, moves = _settlings(*_walks(spec, path, ground))[-1]
    frames = np.count_nonzero(moves > FILE_EPS)
    assert moves.max() <= FILE_EPS, f"{spec}: the feet move {moves.max() * 1000:.3f} mm a frame settling from {down} ({frames} frames)"


@pytest.mark.parametrize("spec", [None, *terrain_walks.real_clips()])
def test_the_stops_on_the_ramp_and_the_landing_settle_into_standing_without_moving_the_feet(spec: str | None) -> None:
    """The ramp walk's two stops (halfway up the ramp, and on the landing): once each closing
    foot is down, no foot joint moves (beyond the file's float32 keys) while the pose settles into
    standing. Pitched by canonical.py's foot pitch, which interpolates linearly between frames, a
    closing foot landed up to 0.4 degrees off the flat foot the kernel samples and rolled flat
    about its ankle as it settled: sad's toe moved up to 0.08 mm a frame for 23 frames."""
    settlings = _settlings(*_walks(spec))
    assert len(settlings) == len(STOPS) - 1, f"{spec}: {len(settlings)} settlings into standing after a stop"
    for (down, moves), stop in zip(settlings, STOPS[1:], strict=True):
        frames = np.count_nonzero(moves > FILE_EPS)
        moved = moves.max() * 1000
        assert moves.max() <= FILE_EPS, f"{spec}: settling at {stop} from {down} the feet move {moved:.3f} mm a frame ({frames} frames)"


# Walks with stops that settle into standing, and how many: the ramp walk's two, the hill walk's one.
SETTLING_WALKS = {"ramp": (PATH, terrain_walks.STRIP, len(STOPS) - 1), "hill": (*RAISED["hill"], 1)}


@pytest.mark.parametrize(("spec", "where"), [(s, w) for s in (None, *terrain_walks.real_clips()) for w in sorted(SETTLING_WALKS)])
def test_a_stop_settles_into_standing_without_moving_the_feet_once_they_have_come_to_rest(spec: str | None, where: str) -> None:
    """Each stop's settling into standing, from the first frame after its closing step in which
    no foot joint moves (the standing weight rises from rest, so a settling that moves the feet
    shows from there): no foot joint moves until the stand ends. The measures above count from
    the frame after the last move over 1 mm instead, where a closing foot may still be coming
    down (CesiumMan's its last 2 mm, at up to 0.8 mm a frame over 4 frames). Read from a
    steep toe line on the slope (CesiumMan's, 56-63 degrees down) and corrected three times, the
    heading stand.c stood each foot flat by was off by up to 0.8 degrees of elevation: on the
    hill both CesiumMan's feet rolled about their toes as it settled, the ankles moving up to
    0.04 mm a frame for 25 frames. With the standing pelvis as high over the ground under it on
    the hill's flank as on flat ground, the downhill leg of CesiumMan and of RobotExpressive
    reached the most the IK gives it as the pose settled, and that foot moved 0.10 and 0.52 mm in
    a frame."""
    path, ground, count = SETTLING_WALKS[where]
    settlings = _settlings(*_walks(spec, path, ground), from_rest=True)
    assert len(settlings) == count, f"{spec}: {len(settlings)} settlings into standing after a stop"
    for down, moves in settlings:
        frames = np.count_nonzero(moves > FILE_EPS)
        assert moves.max() <= FILE_EPS, f"{spec}: settling from {down} the feet move {moves.max() * 1000:.3f} mm a frame ({frames} frames)"


@pytest.mark.parametrize(("spec", "where"), [(s, w) for s in (None, *terrain_walks.real_clips()) for w in sorted(SETTLING_WALKS)])
def test_a_planted_foot_joint_stays_where_it_was_planted_through_the_starts_and_stops(spec: str | None, where: str) -> None:
    """Each contact the walk marks (a foot joint's run of planted frames, by the walk's own
    contacts), read back from the file: the joint stays within 1 mm, in any direction, of where it
    was planted, through the starts from standing, the braking and closing steps and the stands, on
    the ground and on flat ground. Planted drift (the fidelity issue's) is horizontal and counts a
    contact's interior frames only, those within 3 mm of the joint's standing height, so it did not
    see a planted foot that slid as it rose: every clip's start on the hill's flank slid its
    support toe 3-18 mm sideways (its frame set as on flat ground), and CesiumMan's closing step on
    the strip's landing lifted its support foot 3.6 mm (weighed as the clip's foot in heel-off, not
    as the flat foot held, and marked as not planted)."""
    path, ground, _ = SETTLING_WALKS[where]
    model, flat, flat_p, walk, p = _written_walks(spec, path, ground)
    for name, synthesis, positions in (("ground", walk, p), ("flat ground", flat, flat_p)):
        worst = planted_drift(synthesis, model.canon.legs, positions)
        assert worst <= 1e-3, f"{spec} on {name}: a planted foot joint moves {worst * 1000:.2f} mm (python tests/test_terrain_stands.py)"


def main() -> None:
    """Print, for the bundled walk and every shared real clip, each stand's foot joints off their
    flat-ground standing height above the ground, and the deepest any foot joint goes below it
    (and on flat ground), for the ramp walk and the raised starts; how much the feet move as
    the ramp walk's and the hill walk's stops settle into standing; and the most a planted foot
    joint moves over its contact in those walks."""
    walks = {"ramp stops": (PATH, terrain_walks.STRIP), **{f"{name} start": walk for name, walk in RAISED.items()}}
    for title, (path, ground) in walks.items():
        print(f"{title}: {'clip':56} stands' feet off their height (mm)   below (flat) mm")
        height = _heights(ground)
        for spec in [None, *terrain_walks.real_clips()]:
            model, flat_p, p = _walks(spec, path, ground)
            feet, shown, standing = _feet(model, flat_p, p)
            foot_p = p[:, feet][:, shown]
            above = foot_p[..., 1] - height(foot_p[..., 0], foot_p[..., 2])
            stands = _stands(p[:, [*(feet[n] for n in shown), model.canon.pelvis]])
            off = [float(np.abs(above[a] - standing[shown]).max()) * 1000.0 for a, _ in stands]
            below = float(np.nanmax(standing[shown][None, :] - above)) * 1000.0
            flat_below = float(np.nanmax(standing[shown][None, :] - flat_p[:, feet][:, shown][..., 1])) * 1000.0
            print(f"  {spec or 'bundled':66} {' '.join(f'{o:4.1f}' for o in off):28} {below:5.1f} ({flat_below:4.1f})", flush=True)
    print(f"the ramp walk's stops settling into standing: {'clip':34} feet's largest move a frame (mm), frames over {FILE_EPS * 1000:g} mm")
    for spec in [None, *terrain_walks.real_clips()]:
        figures = [f"{moves.max() * 1000:6.3f} {np.count_nonzero(moves > FILE_EPS):4d}" for _, moves in _settlings(*_walks(spec))]
        print(f"  {spec or 'bundled':78} {'   '.join(figures)}", flush=True)
    names = "   ".join(sorted(SETTLING_WALKS))
    print(f"the most a planted foot joint moves over its contact (mm), on the ground / flat: {'clip':24} {names}")
    for spec in [None, *terrain_walks.real_clips()]:
        moves = []
        for path, ground, _ in (SETTLING_WALKS[w] for w in sorted(SETTLING_WALKS)):
            model, flat, flat_p, walk, p = _written_walks(spec, path, ground)
            on_ground, on_flat = planted_drift(walk, model.canon.legs, p), planted_drift(flat, model.canon.legs, flat_p)
            moves.append(f"{on_ground * 1000:5.2f} / {on_flat * 1000:4.2f}")
        print(f"  {spec or 'bundled':78} {'   '.join(moves)}", flush=True)
    path, ground = RAISED["hill"]
    print(f"the hill's stop settling into standing: {'clip':40} feet's largest move a frame (mm), frames over {FILE_EPS * 1000:g} mm")
    for spec in [None, *terrain_walks.real_clips()]:
        _, moves = _settlings(*_walks(spec, path, ground))[-1]
        print(f"  {spec or 'bundled':78} {moves.max() * 1000:6.3f} {np.count_nonzero(moves > FILE_EPS):4d}", flush=True)


if __name__ == "__main__":
    main()
