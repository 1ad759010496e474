"""Issue 14's standing on terrain (issue 16's strip): a walk that starts from standing, stops to
standing halfway up the 8 degree ramp, starts again and stops on the landing keeps its standing
feet on the ground and still. Measured on what is written (the glTF read back by
tests/independent.py's reader), the ground by rays against the mesh's own triangles, each foot
joint's standing height from the same walk on flat ground."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

import terrain_walks
from terrain_oracle import gltf_triangles, ray_heights
from walk_metrics import contact_runs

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


# Open (issue 14), strict so each mark goes when its case is fixed.
OPEN = {
    **{
        spec: "standing on the ramp the closing foot stands 6.0-7.4 mm below its height (it lands that low)"
        for spec in (
            "bvh/bandai1_walk_normal_001.bvh",
            "bvh/bandai1_walk_sad_001.bvh",
            "bvh/bandai1_walk_tired_001.bvh",
            "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb",
        )
    },
    "gltf/CesiumMan.glb": "no still stand on the landing (in-place keyframed cycle, issue 12)",
    "gltf/RobotExpressive.glb:Walking": "no still stand on the ramp or the landing (clip speed 3.2 m/s, beyond the range; issue 12)",
}


@pytest.mark.parametrize(
    "spec",
    [
        pytest.param(s, marks=pytest.mark.xfail(strict=True, reason=OPEN[s])) if s in OPEN else s
        for s in (None, *terrain_walks.real_clips())
    ],
)
def test_stands_on_the_ramp_and_the_landing_keep_the_feet_on_the_ground_and_still(spec: str | None) -> None:
    """Three stands (feet and pelvis unmoved for 0.5 s), each within 15 cm of where the path rests, the
    feet unmoved through each, and every foot joint on the ground at the height it stands at on
    flat ground (within issue 16's 6 mm for a planted joint)."""
    clip, anim = (None, None) if spec is None else (terrain_walks.DATA / spec.partition(":")[0], spec.partition(":")[2] or None)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        trajectory = folder / "path.yaml"
        trajectory.write_text(PATH)
        _, model, flat_p = terrain_walks._written(clip, anim, trajectory, None, folder, "flat", stands=True)
        _, _, p = terrain_walks._written(clip, anim, trajectory, terrain_walks.STRIP, folder, "ground", stands=True)
    legs = model.canon.legs
    feet = [int(legs[leg, col]) for leg in range(2) for col in (2, 3)]
    shown = [n for n, j in enumerate(feet) if np.isfinite(p[0, j, 0])]  # an IK rig's undriven virtual toe is not in the file
    body = [*feet, model.canon.pelvis]
    standing = np.array([flat_p[_stands(flat_p[:, body])[0][0], j, 1] for j in feet])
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
