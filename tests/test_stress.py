"""Synthesis under stress (issue 8): adversarial and random velocity inputs and ten hours of walking
never produce NaN, never skate a planted foot beyond 1 mm, and keep the pelvis's distance to the
ideal position bounded, recovering once the input is sane again.

Positions are measured by FK of the returned poses (an independent composition of the local
transforms, not the walker's own world positions).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gaitwalk.api import load_model
from gaitwalk.gaitlib.model import GaitModel
from gaitwalk.gaitlib.skeleton import forward_kinematics
from gaitwalk.gaitlib.synthesize import synthesize
from gaitwalk.gaitlib.walker import initial_state, run
from walk_metrics import contact_runs, planted_drift

FPS = 30.0
MM = 1e-3


@pytest.fixture(scope="module")
def model() -> GaitModel:
    return load_model()


def velocity(speed: np.ndarray, heading: np.ndarray) -> np.ndarray:
    return np.stack((speed * np.sin(heading), speed * np.cos(heading)), axis=-1)


def frames(seconds: float) -> int:
    return round(seconds * FPS)


_BAD = frames(15.0)
_T = np.arange(_BAD) / FPS
_RNG = np.random.default_rng(5)
ADVERSARIAL = {
    "reversal every frame": velocity(np.full(_BAD, 1.3), np.pi * (np.arange(_BAD) % 2)),
    "reversal every half second": velocity(np.full(_BAD, 1.3), np.pi * ((_T // 0.5) % 2)),
    "180 degrees in one frame": velocity(np.full(_BAD, 1.3), np.where(_T < 5.0, 0.0, np.pi)),
    "90 degrees every frame": velocity(np.full(_BAD, 1.6), 0.5 * np.pi * np.arange(_BAD)),
    "zero speed": velocity(np.where(_T > 3.0, 0.0, 1.3), np.zeros(_BAD)),
    "far above the range": velocity(np.where(_T > 3.0, 1e6, 1.3), np.zeros(_BAD)),
    "far below, then above, every frame": velocity(np.where(np.arange(_BAD) % 2, 1e-4, 50.0), np.zeros(_BAD)),
    "white noise": _RNG.normal(0.0, 3.0, (_BAD, 2)),
    "random speed and heading every frame": velocity(_RNG.uniform(0.0, 5.0, _BAD), _RNG.uniform(-np.pi, np.pi, _BAD)),
    # Two more draws of the noise, after which the walker is left 1.6-2.5 m behind its ideal
    # position: caught up by its landings alone (0.1 m a step), it was still up to 7 and 21 cm
    # behind 8 s later.
    **{f"white noise, draw {seed}": np.random.default_rng(seed).normal(0.0, 3.0, (_BAD, 2)) for seed in (9, 10)},
}
_SANE = frames(12.0)  # then straight and steady, to see the walker catch up with its ideal position


@pytest.fixture(scope="module")
def adversarial(model: GaitModel) -> dict[str, tuple[SimpleNamespace, np.ndarray]]:
    """Every adversarial case as one walker of one crowd, each followed by sane input."""
    tail = velocity(np.full(_SANE, 1.3), np.zeros(_SANE))
    v = np.stack([np.concatenate((case, tail)) for case in ADVERSARIAL.values()])
    results = synthesize(model, v, FPS, np.zeros((len(ADVERSARIAL), 2)), np.zeros(len(ADVERSARIAL)))
    return {name: (r, r.clip.world()[1]) for name, r in zip(ADVERSARIAL, results, strict=True)}


@pytest.mark.parametrize("case", list(ADVERSARIAL))
def test_adversarial_input_keeps_every_promise(model: GaitModel, adversarial: dict, case: str) -> None:
    result, pos = adversarial[case]
    assert np.all(np.isfinite(pos)) and np.all(np.isfinite(result.clip.rotations))
    assert planted_drift(result, model.canon.legs, pos) < 1.0 * MM
    # It keeps making steps: both feet are planted again and again.
    assert min(len(contact_runs(result.contacts[:, leg, 1])) for leg in range(2)) >= 10
    err = np.linalg.norm(result.root[:, [0, 2]] - result.ideal, axis=1)
    # The walker cannot stop, nor turn more than max_turn_per_step a step, so it may lag the
    # ideal position by a few steps, never more...
    assert err.max() < 4.0 * 2.0 * float(model.profile.step_length(np.array(model.profile.speed_range[1])))
    # ...and, once the input is sane again, it meets it again every second step.
    loop_ends = np.nonzero((result.step[1:] == 0) & (result.step[:-1] == 1))[0] + 1
    late = loop_ends[(loop_ends > _BAD + frames(8.0)) & (loop_ends <= result.driven_frames)]
    assert late.size >= 2 and err[late].max() < 0.01, err[late]


segments = st.lists(
    st.tuples(st.floats(0.0, 12.0), st.floats(-np.pi, np.pi), st.floats(-3.0, 3.0), st.integers(1, 45)),
    min_size=3,
    max_size=12,
)


# Found by searching, shrunk: a stop cut a start short just after its lift-off, and its standing
# weight stayed at 2 % through every later step (a planted toe slid 1.0 and 12.4 mm).
CUT_SHORT_STARTS = (
    [(0.03125, 1.0, 1.0, 39), (0.0, 0.0, 0.0, 41), (2.0, 0.0, 1.0, 35), (0.0, 0.0, 0.0, 16), (2.0, 0.0, 0.0, 1)],
    [
        (3.0, 0.375, 1.0, 9),
        (0.0, 0.0, 0.0, 32),
        (10.3125, 0.0, -1.75, 14),
        (3.0, 0.5, 0.0, 10),
        (0.0, 0.0, 0.0, 104),
        (2.0, 0.0, 0.0, 10),
        (0.0, 0.0, 0.0, 17),
    ],
)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(segments)
@example(CUT_SHORT_STARTS[0])
@example(CUT_SHORT_STARTS[1])
def test_random_abrupt_inputs_never_skate(model: GaitModel, pieces: list[tuple[float, float, float, int]]) -> None:
    """Piecewise inputs with any speed (clamped), jumps of heading and fast turn rates."""
    v = np.concatenate([velocity(np.full(n, s), h + rate * np.arange(n) / FPS) for s, h, rate, n in pieces])
    result = synthesize(model, v[None], FPS, np.zeros((1, 2)), np.zeros(1))[0]
    pos = result.clip.world()[1]
    assert np.all(np.isfinite(pos))
    assert planted_drift(result, model.canon.legs, pos) < 1.0 * MM


def test_ten_hours_of_walking_stay_well_conditioned(model: GaitModel) -> None:
    """1.08 M frames at 30 fps of one walker wandering at changing speeds, run in 20-minute
    chunks that carry the state on: kilometres from the start, the planted feet still do not move,
    and the pelvis keeps meeting the ideal position as in the first minutes."""
    rng = np.random.default_rng(8)
    lo, hi = model.profile.speed_range
    state = initial_state(model, np.zeros((1, 2)), np.zeros(1), np.array([1.3]))
    chunk = frames(20 * 60.0)
    heading, speed = 0.0, 1.3
    parents = model.canon.clip.skeleton.parents
    quarter_stride = 0.25 * 2.0 * float(model.profile.step_length(np.array(hi)))
    loop_errors = []
    for _ in range(30):
        headings = heading + np.cumsum(rng.normal(0.0, 0.01, chunk))
        speeds = np.clip(speed + np.cumsum(rng.normal(0.0, 0.003, chunk)), lo + 0.1, hi - 0.1)
        heading, speed = float(headings[-1]), float(speeds[-1])
        out = run(model, state, 1.0 / FPS, velocity(speeds, headings)[None], 0)
        pos = forward_kinematics(parents, out.rotations[0], out.translations[0])[1]
        assert np.all(np.isfinite(pos))
        assert planted_drift(SimpleNamespace(contacts=out.contacts[0]), model.canon.legs, pos) < 1.0 * MM
        err = np.linalg.norm(out.root[0][:, [0, 2]] - out.ideal[0], axis=1)
        assert err.max() < quarter_stride
        step = out.step[0]
        loop_errors.append(err[np.nonzero((step[1:] == 0) & (step[:-1] == 1))[0] + 1])
    assert np.linalg.norm(state.ideal[0]) > 1000.0  # it really went far
    first, last = np.concatenate(loop_errors[:3]), np.concatenate(loop_errors[-3:])
    # No drift: the last hour meets the ideal position as well as the first.
    assert np.median(last) < 0.01 and np.median(last) < 2.0 * np.median(first) + 1e-4
