"""Issue 12 item 4, "natural at every speed, 0.5-2.0 m/s": walking steadily at the profile's
slowest speeds (0.5 and 0.6 m/s), at 1.3 and at its fastest (2.0), on the bundled walk and every
shared real clip, no joint pops (issue 12's pop ratio: the largest per-frame second difference of
any joint at most 3x the 99th percentile of all of them), on FK of the walker's pose (the
skeleton's forward kinematics of the local rotations and translations it writes).

The fidelity table's 0.6x, 1x and 1.5x runs do not reach 0.5 m/s on the faster takes (0.6x of
bandai1 musical is 0.85 m/s), where a slower step's foot flexion is largest."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwalk.api import bundled_clip_path
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.prep import prepare
from gaitwalk.gaitlib.quality import pop_ratio
from gaitwalk.gaitlib.skeleton import forward_kinematics
from gaitwalk.gaitlib.walker import Crowd
from gaitwalk.io.clips import read_clip
from gaitwalk.io.profile_file import load_profile
from prepare_clips import DATA, SHARED_CLIPS

FPS = 30.0
SECONDS = 6.0
SPEEDS = (0.5, 0.6, 1.3, 2.0)
MAX_POP = 3.0


@pytest.fixture(scope="module", params=["bundled", *SHARED_CLIPS])
def steady_walks(request: pytest.FixtureRequest) -> tuple[str, dict[float, float]]:
    """Each speed's pop ratio for one clip: four walkers, each straight on at one speed."""
    rel, _, animation = request.param.partition(":")
    path = bundled_clip_path() if rel == "bundled" else DATA / rel
    model = build_model(prepare(read_clip(path, animation=animation or None).clip).canonical, load_profile())
    speeds = np.array(SPEEDS)
    crowd = Crowd(model, np.zeros((len(speeds), 2)), 0.0, speeds)
    velocity = np.stack([np.zeros_like(speeds), speeds], axis=1)
    rotations, translations = [], []
    for _ in range(round(SECONDS * FPS)):
        pose = crowd.update(1.0 / FPS, velocity)
        rotations.append(pose.rotations.copy())
        translations.append(pose.translations.copy())
    r, t = np.array(rotations), np.array(translations)
    parents = model.canon.clip.skeleton.parents
    ratios = {}
    for w, speed in enumerate(SPEEDS):
        positions = forward_kinematics(parents, r[:, w], t[:, w])[1]
        ratios[speed] = pop_ratio(positions[:, np.isfinite(positions[0, :, 0])])
    return request.param, ratios


@pytest.mark.parametrize("speed", SPEEDS)
def test_a_steady_walk_does_not_pop_at_any_speed(steady_walks: tuple[str, dict[float, float]], speed: float) -> None:
    name, ratios = steady_walks
    assert ratios[speed] <= MAX_POP, f"{name} at {speed} m/s: pop ratio {ratios[speed]:.2f}"
