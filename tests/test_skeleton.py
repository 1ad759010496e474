"""The skeleton/clip data model and FK, against scipy's rotation composition as the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitwalk.gaitlib.skeleton import Clip, Skeleton, forward_kinematics, local_from_world

PARENTS = np.array([-1, 0, 1, 2, 0, 4, 0])


def skeleton() -> Skeleton:
    rng = np.random.default_rng(5)
    return Skeleton(
        names=("root", "a", "b", "c", "d", "e", "f"),
        parents=PARENTS,
        rest_offsets=rng.normal(size=(7, 3)),
        rest_rotations=Rotation.random(7, random_state=2).as_quat(),
    )


def clip(frames: int = 12) -> Clip:
    rng = np.random.default_rng(6)
    return Clip(
        skeleton=skeleton(),
        fps=30.0,
        rotations=Rotation.random(frames * 7, random_state=3).as_quat().reshape(frames, 7, 4),
        root_translation=rng.normal(size=(frames, 3)),
    )


def scipy_fk(c: Clip) -> tuple[np.ndarray, np.ndarray]:
    """World transforms by scipy Rotation objects, joint by joint, frame by frame."""
    local = c.local_translations()
    rot = np.empty((c.num_frames, 7, 4))
    pos = np.empty((c.num_frames, 7, 3))
    for f in range(c.num_frames):
        world: list[Rotation] = []
        for j, p in enumerate(c.skeleton.parents):
            r = Rotation.from_quat(c.rotations[f, j])
            if p < 0:
                world.append(r)
                pos[f, j] = local[f, j]
            else:
                world.append(world[p] * r)
                pos[f, j] = pos[f, p] + world[p].apply(local[f, j])
            rot[f, j] = world[j].as_quat()
    return rot, pos


def test_fk_matches_scipy() -> None:
    c = clip()
    rot, pos = c.world()
    ref_rot, ref_pos = scipy_fk(c)
    np.testing.assert_allclose(pos, ref_pos, atol=1e-12)
    assert np.all(np.abs(np.abs(np.sum(rot * ref_rot, axis=-1)) - 1.0) < 1e-12)


def test_fk_batched_equals_single_frames() -> None:
    c = clip()
    rot, pos = c.world()
    local = c.local_translations()
    for f in (0, 5, 11):
        r1, p1 = forward_kinematics(c.skeleton.parents, c.rotations[f], local[f])
        np.testing.assert_allclose(p1, pos[f], atol=1e-14)
        np.testing.assert_allclose(r1, rot[f], atol=1e-14)


def test_local_from_world_inverts_fk() -> None:
    c = clip()
    rot, pos = c.world()
    local_rot, local_pos = local_from_world(c.skeleton.parents, rot, pos)
    np.testing.assert_allclose(local_pos, c.local_translations(), atol=1e-12)
    assert np.all(np.abs(np.abs(np.sum(local_rot * c.rotations, axis=-1)) - 1.0) < 1e-12)


def test_clip_unrolls_rotations_over_time() -> None:
    c = clip()
    flipped = np.array(c.rotations)
    flipped[::2] *= -1.0
    d = Clip(c.skeleton, c.fps, flipped, c.root_translation)
    # Neighbouring frames now lie in the same hemisphere wherever the input flipped sign.
    np.testing.assert_allclose(np.abs(d.rotations), np.abs(c.rotations))
    assert np.sum(np.sum(d.rotations[1:] * d.rotations[:-1], axis=-1) < 0.0) <= np.sum(
        np.sum(c.rotations[1:] * c.rotations[:-1], axis=-1) < 0.0
    )
    np.testing.assert_allclose(d.world()[1], c.world()[1], atol=1e-12)


def test_arrays_are_frozen() -> None:
    c = clip()
    with pytest.raises(ValueError):
        c.rotations[0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        c.skeleton.rest_offsets[0, 0] = 1.0


def test_without_travel_holds_the_ground_position() -> None:
    c = clip()
    still = c.without_travel()
    np.testing.assert_allclose(still.root_translation[:, [0, 2]], np.broadcast_to(c.root_translation[0, [0, 2]], (12, 2)))
    np.testing.assert_allclose(still.root_translation[:, 1], c.root_translation[:, 1])


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda s: Skeleton(("a", "a"), np.array([-1, 0]), np.zeros((2, 3)), np.tile([0, 0, 0, 1.0], (2, 1))), "duplicate"),
        (lambda s: Skeleton(("a", "b"), np.array([1, -1]), np.zeros((2, 3)), np.tile([0, 0, 0, 1.0], (2, 1))), "parents"),
        (lambda s: Skeleton(("a",), np.array([-1]), np.zeros((1, 2)), np.array([[0, 0, 0, 1.0]])), "rest_offsets"),
        (lambda s: Skeleton(("a",), np.array([-1]), np.zeros((1, 3)), np.array([[0, 0, 0, 2.0]])), "unit length"),
        (lambda s: Clip(s, 0.0, np.tile([0, 0, 0, 1.0], (1, 7, 1)), np.zeros((1, 3))), "fps"),
        (lambda s: Clip(s, 30.0, np.tile([0, 0, 0, 1.0], (2, 7, 1)), np.zeros((3, 3))), "root_translation"),
        (lambda s: Clip(s, 30.0, np.full((1, 7, 4), np.nan), np.zeros((1, 3))), "NaN"),
        (lambda s: Clip(s, 30.0, np.zeros((0, 7, 4)), np.zeros((0, 3))), "at least one frame"),
    ],
)
def test_bad_data_is_refused_naming_the_field(build, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        build(skeleton())
