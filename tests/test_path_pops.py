"""Issue 12 item 4 on turns and speed changes, from every shared real clip: test_walker's paths
(a 1.5 m circle at 1 m/s, a 90 degree corner at 1.3 m/s, an S-curve at 1.2 m/s, 0.5 to 2.0 and
2.0 to 0.5 m/s mid-stride), their speeds clamped to each character's walking range, walked
online as a crowd of five: no joint pops (the pop ratio, the largest per-frame second difference
of any joint over the 99th percentile of all of them, at most 3) at 30 fps, the issue's rate, on
FK of the pose the walker writes. test_walker walks them on the bundled walk only, for drift and
path error."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwalk.gaitlib.quality import pop_ratio
from prepare_clips import SHARED_CLIPS, clip_model
from test_walker import CASES, heading_velocities
from walk_metrics import crowd_positions

FPS = 30.0
SECONDS = 10.0
MAX_POP = 3.0


@pytest.fixture(scope="module", params=SHARED_CLIPS)
def path_pops(request: pytest.FixtureRequest) -> tuple[str, dict[str, float]]:
    """Each path's pop ratio for one clip: five walkers, one on each of test_walker's CASES."""
    model = clip_model(request.param)
    t = np.arange(round(SECONDS * FPS)) / FPS
    lo, hi = model.profile.speed_range
    paths = [CASES[case](t) for case in CASES]
    velocities = np.stack([heading_velocities(np.clip(speeds, lo, hi), headings) for speeds, headings in paths], axis=1)
    positions, _ = crowd_positions(model, velocities, FPS)
    return request.param, {case: pop_ratio(positions[w]) for w, case in enumerate(CASES)}


@pytest.mark.parametrize("case", list(CASES))
def test_a_path_does_not_pop_from_any_clip(path_pops: tuple[str, dict[str, float]], case: str) -> None:
    name, ratios = path_pops
    assert ratios[case] <= MAX_POP, f"{name}, {case}: pop ratio {ratios[case]:.2f}"
