"""Measurements on synthesised motion that the synthesizer tests share (not the product's metrics:
those are gaitwalk.gaitlib.quality; these stay tiny and independent so they can check it)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib.model import GaitModel
from gaitwalk.gaitlib.skeleton import forward_kinematics
from gaitwalk.gaitlib.synthesize import Synthesis
from gaitwalk.gaitlib.walker import Crowd


def contact_runs(flags: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, end) inclusive frame ranges where ``flags`` is true."""
    runs = []
    f = 0
    n = len(flags)
    while f < n:
        if flags[f]:
            e = f
            while e + 1 < n and flags[e + 1]:
                e += 1
            runs.append((f, e))
            f = e + 1
        else:
            f += 1
    return runs


def planted_drift(result: Synthesis, legs: NDArray[np.int64], positions: NDArray[np.float64] | None = None) -> float:
    """Largest distance (m) a planted ankle or toe (``legs`` columns 2, 3) moves in its stance, in
    any direction. A joint that ``positions`` lacks (NaN: an IK rig's undriven virtual toe, not in a
    file read back) is left out."""
    canon_legs = legs
    pos = result.clip.world()[1] if positions is None else positions
    worst = 0.0
    for leg in range(2):
        for column, joint in ((0, canon_legs[leg, 2]), (1, canon_legs[leg, 3])):
            if not np.isfinite(pos[0, joint, 0]):
                continue
            for a, b in contact_runs(result.contacts[:, leg, column]):
                seg = pos[a : b + 1, joint]
                worst = max(worst, float(np.linalg.norm(seg - seg[0], axis=1).max()))
    return worst


def second_differences(positions: NDArray[np.float64]) -> NDArray[np.float64]:
    """(F - 2,) largest per-frame second difference over joints, in metres."""
    d2 = positions[2:] - 2.0 * positions[1:-1] + positions[:-2]
    return np.linalg.norm(d2, axis=-1).max(axis=-1)


def crowd_positions(model: GaitModel, velocities: NDArray[np.float64], fps: float) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """A crowd walked online, one frame per row of ``velocities`` (F, W, 2), each walker from its
    first velocity's speed: FK of its poses, (W, F, J', 3) world positions of the joints it drives,
    and which of the skeleton's joints those are (J,): an IK rig's undriven virtual joints are NaN."""
    crowd = Crowd(model, np.zeros((velocities.shape[1], 2)), 0.0, np.linalg.norm(velocities[0], axis=-1))
    rotations, translations = [], []
    for velocity in velocities:
        pose = crowd.update(1.0 / fps, velocity)
        rotations.append(pose.rotations.copy())
        translations.append(pose.translations.copy())
    r, t = np.array(rotations), np.array(translations)
    parents = model.canon.clip.skeleton.parents
    positions = np.stack([forward_kinematics(parents, r[:, w], t[:, w])[1] for w in range(r.shape[1])])
    driven = np.isfinite(positions[0, 0, :, 0])
    return positions[:, :, driven], driven
