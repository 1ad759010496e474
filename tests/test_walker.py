"""The synthesizer against what the paper promises (issue 4), measured on joint positions.

The model is the bundled walk prepared by ``prepare`` with the default profile. Each test feeds the
online walker per-frame velocities and measures FK of the poses it returns.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gaitwalk.api import bundled_clip_path
from gaitwalk.gaitlib.hermite import evaluate
from gaitwalk.gaitlib.kernel import ROOT_RY, ROOT_Z, SWING_X, SWING_Z, TAU
from gaitwalk.gaitlib.model import GaitModel, build_model
from gaitwalk.gaitlib.prep import prepare
from gaitwalk.gaitlib.synthesize import Synthesis, synthesize
from gaitwalk.gaitlib.walker import Crowd, Walker, advance_in_place, initial_state
from gaitwalk.io.bvh import read_bvh
from gaitwalk.io.profile_file import load_profile
from prepare_clips import SHARED_CLIPS, clip_model
from walk_metrics import contact_runs, planted_drift, second_differences

FPS = 60.0
MM = 1e-3


@pytest.fixture(scope="module")
def model() -> GaitModel:
    canon = prepare(read_bvh(bundled_clip_path()).clip).canonical
    return build_model(canon, load_profile())


def heading_velocities(speeds: np.ndarray, headings: np.ndarray) -> np.ndarray:
    return np.stack((speeds * np.sin(headings), speeds * np.cos(headings)), axis=-1)


def walk(model: GaitModel, speeds, headings=None) -> Synthesis:
    speeds = np.asarray(speeds, dtype=np.float64)
    headings = np.zeros_like(speeds) if headings is None else np.asarray(headings, dtype=np.float64)
    vel = heading_velocities(speeds, headings)
    return synthesize(model, vel[None], FPS, np.zeros((1, 2)), headings[:1])[0]


def seconds(t: float) -> int:
    return round(t * FPS)


def test_clip_speed_reproduces_the_clip(model: GaitModel) -> None:
    """At the clip's own speed every warp is the identity: the clip comes back, frame for frame."""
    canon = model.canon
    result = walk(model, np.full(seconds(3.0), canon.speed))
    # The window's ends are interpolated event times, so the loop's rate is the take's to rounding.
    assert canon.clip.fps == pytest.approx(FPS, rel=1e-12)
    pos = result.clip.world()[1]
    ref = canon.world[1]
    period = canon.clip.num_frames - 1
    offset = pos[0, canon.pelvis] - ref[0, canon.pelvis]
    for f in range(0, result.driven_frames, 7):
        lap, i = divmod(f, period)
        expected = ref[i] + np.array([0.0, 0.0, lap * canon.cycle_travel]) + offset
        assert np.abs(pos[f] - expected).max() < 5e-5  # a straight knee makes the swivel ill-conditioned


@pytest.mark.parametrize("speed", [0.5, 0.8, 1.1, 1.3, 1.6, 2.0])
def test_no_foot_skate_at_every_speed(model: GaitModel, speed: float) -> None:
    result = walk(model, np.full(seconds(8.0), speed))
    assert planted_drift(result, model.canon.legs) < 1.0 * MM
    # It really walks at that speed: the pelvis covers the distance the input asks for.
    travel = result.root[result.driven_frames, 2] - result.root[0, 2]
    assert travel == pytest.approx(speed * result.driven_frames / FPS, abs=0.05)


def pelvis_error_at_loop_ends(result: Synthesis) -> tuple[np.ndarray, np.ndarray, float]:
    """Pelvis-to-ideal ground distance at the end of every second step (where step 1 hands over
    to step 0 again, closing the clip's loop), those frames, and the worst anywhere."""
    err = np.linalg.norm(result.root[:, [0, 2]] - result.ideal, axis=1)
    loop_ends = np.nonzero((result.step[1:] == 0) & (result.step[:-1] == 1))[0] + 1
    loop_ends = loop_ends[loop_ends <= result.driven_frames]
    return err[loop_ends], loop_ends, float(err.max())


CASES = {
    "circle of 1.5 m at 1 m/s": lambda t: (np.full_like(t, 1.0), t / 1.5),
    "90 degree corner": lambda t: (np.full_like(t, 1.3), np.where(t < 4.0, 0.0, np.pi / 2)),
    "S-curve": lambda t: (np.full_like(t, 1.2), 0.8 * np.sin(2 * np.pi * t / 5.0)),
    "0.5 to 2.0 m/s mid-stride": lambda t: (np.where(t < 3.3, 0.5, 2.0), np.zeros_like(t)),
    "2.0 to 0.5 m/s mid-stride": lambda t: (np.where(t < 3.3, 2.0, 0.5), np.zeros_like(t)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_paths_skate_free_and_faithful(model: GaitModel, case: str) -> None:
    t = np.arange(seconds(10.0)) / FPS
    speeds, headings = CASES[case](t)
    result = walk(model, speeds, headings)
    assert planted_drift(result, model.canon.legs) < 1.0 * MM
    ends, frames, worst = pelvis_error_at_loop_ends(result)
    quarter_stride = 0.25 * 2.0 * model.profile.step_length(np.array(speeds.max()))
    assert worst < quarter_stride
    assert len(ends) >= 4
    # Every second step the pelvis meets the ideal position; a sharp corner may take one extra loop.
    # So may a speed step met as the swing foot comes down, which lands where it was going to
    # (ckernel/advance.c): the first loop end after it misses by at most the speed change times
    # what is left of that step at the old speed (its step duration), every later one meets it.
    # That holds for this step at 3.3 s. A step to the profile's top speed met at other frames
    # leaves a lag that no quicker gait can walk off, so only the landings take it up (about
    # 0.07 m a step): 0.5 to 2.0 m/s at frame 171 misses 5 loop ends, by 0.49 down to 0.12 m.
    misses = np.flatnonzero(ends > 0.01)
    if "corner" in case:
        assert len(misses) <= 1, ends
    else:
        changed = np.flatnonzero(np.diff(speeds))
        assert len(misses) == 0 or (len(changed) == 1 and list(misses) == [np.searchsorted(frames, changed[0])]), ends
        if len(misses):
            old, new = speeds[changed[0]], speeds[changed[0] + 1]
            assert ends[misses[0]] <= abs(new - old) * float(model.profile.step_length(np.array(old))) / old, ends


@pytest.mark.parametrize("low, high", [(0.5, 2.0), (2.0, 0.5), (1.0, 1.6)])
def test_no_pops_at_replans(model: GaitModel, low: float, high: float) -> None:
    """A sudden speed change anywhere in the stride: second differences stay within 3x steady walking."""
    steady = max(second_differences(walk(model, np.full(seconds(6.0), v)).clip.world()[1])[seconds(2.0) :].max() for v in (low, high))
    for change_at in (3.0, 3.1, 3.2, 3.35):
        t = np.arange(seconds(6.0)) / FPS
        result = walk(model, np.where(t < change_at, low, high))
        around = second_differences(result.clip.world()[1])[seconds(change_at) - 3 : seconds(change_at) + seconds(1.2)]
        assert around.max() <= 3.0 * steady


@pytest.fixture(scope="module", params=["bundled", *SHARED_CLIPS])
def clip(request: pytest.FixtureRequest) -> tuple[str, GaitModel]:
    """The bundled walk or a shared real clip: its name and its model."""
    return request.param, clip_model(request.param)


@pytest.mark.parametrize("speed", [0.5, 0.8, 1.1, 1.4, 1.7, 2.0])
def test_a_walk_started_walking_begins_as_it_goes_on(clip: tuple[str, GaitModel], speed: float) -> None:
    """A walk started at a speed without standing starts in that speed's steady walk, so at 60 fps
    its first step is no rougher than the steps after it, over every joint and the pelvis alone:
    within a quarter of the roughest of them (where the frames fall in a step moves a step's
    largest second difference by up to 18 %: the bundled pelvis at 1.1 m/s, 0.89 to 1.08
    mm/frame^2), on the bundled walk and every shared clip. The pelvis began at step 0's own
    landing offset and flat, into a nadir planned from an offset of 0: at 2.0 m/s it rose 6.8 mm
    in the first frame (every joint's largest second difference 1.43x the later steps'), at
    0.8 m/s it fell 8.6 mm in the 41 ms to the nadir (the pelvis's 3.3x). It begins as the steady
    walk carries it over the switch, at the virtual previous step's landing."""
    name, model = clip
    result = walk(model, np.full(seconds(8.0), speed))
    switches = np.flatnonzero(np.diff(result.step[: result.driven_frames + 1])) + 1
    # 4 s, or five steps where they take longer (CesiumMan's and RobotExpressive's at 0.5 m/s).
    end = max(seconds(4.0), int(switches[4])) + 1
    steps = result.step[:end]
    positions = result.clip.world()[1][:end]
    bounds = [0, *(np.flatnonzero(np.diff(steps)) + 1), len(steps)]
    assert len(bounds) >= 6
    pelvis = model.canon.pelvis
    for joints in (slice(None), slice(pelvis, pelvis + 1)):  # every joint, then the pelvis
        rough = second_differences(positions[:, joints])  # row f: frame f + 1
        first = rough[: bounds[1] - 1].max()
        later = rough[bounds[1] - 1 :].max()
        assert first <= 1.25 * later, (
            f"{name} at {speed} m/s, joints {joints}: first step {first * 1000:.2f} mm/frame^2, later {later * 1000:.2f}"
        )


@pytest.mark.parametrize("radius", [1.5, 2.5, 4.0])
@pytest.mark.parametrize("speed", [0.8, 1.0, 1.4])
def test_the_pelvis_does_not_pop_at_step_switches_on_a_circle(model: GaitModel, radius: float, speed: float) -> None:
    """Turning re-plans every frame, the last one before a step switch too. At 60 fps that one can
    fall within a millisecond of the landing; re-planned there, the landing's targets moved within
    less than a frame, the slopes that took were carried over the switch, and the pelvis dropped
    12 mm for one frame (1 m/s on any circle: 6x its 99th percentile). Within two frames of every
    switch the pelvis's second difference stays within the pop ratio's 3x of its 99th percentile."""
    t = np.arange(seconds(8.0)) / FPS
    result = walk(model, np.full_like(t, speed), speed * t / radius)
    pelvis = second_differences(result.clip.world()[1][:, :1])  # joint 0, the pelvis
    switches = np.flatnonzero(np.diff(result.step)) + 1
    assert len(switches) >= 8
    at_switches = max(pelvis[max(f - 2, 0) : f + 1].max() for f in switches)
    assert at_switches <= 3.0 * np.percentile(pelvis, 99.0)


def test_online_past_does_not_depend_on_future(model: GaitModel) -> None:
    t = np.arange(seconds(6.0)) / FPS
    k = seconds(2.7)
    base = heading_velocities(np.full_like(t, 1.2), np.zeros_like(t))
    other = base.copy()
    other[k:] = heading_velocities(np.full(len(t) - k, 1.9), np.full(len(t) - k, 1.0))
    a = Walker(model, speed=1.2)
    b = Walker(model, speed=1.2)
    for f in range(len(t)):
        pa = a.update(1.0 / FPS, base[f])
        pb = b.update(1.0 / FPS, other[f])
        if f < k:
            assert np.array_equal(pa.rotations, pb.rotations) and np.array_equal(pa.translations, pb.translations)
    assert not np.allclose(pa.translations, pb.translations)


def test_steady_state_constraints_of_tables_2_and_3(model: GaitModel) -> None:
    """A fresh step at a steady speed carries Table 2's constraints."""
    speed = 1.7
    state = initial_state(model, np.zeros((1, 2)), np.zeros(1), np.array([speed]))
    canon = model.canon
    profile = model.profile
    f = profile.step_frequency(speed) * canon.step_durations.mean() / canon.step_durations[0]
    ds = profile.double_support(profile.step_frequency(speed)) * model.double_support_ratio[0]
    duration = 1.0 / f
    ev = canon.events[0]

    def value(curve: int, w: float) -> float:
        return float(evaluate(state.knot_t[0, curve], state.knot_x[0, curve], state.knot_dx[0, curve], np.array(w))[0])

    # Time warp: (0, T_IC), (DS / f, T_OT), (1 / f, T_OC).
    assert value(TAU, 0.0) == pytest.approx(ev[0], abs=1e-9)
    assert value(TAU, ds * duration) == pytest.approx(ev[1], abs=1e-9)
    assert value(TAU, duration) == pytest.approx(ev[3], abs=1e-6)
    # Monotone over the whole step.
    w = np.linspace(0.0, duration, 400)
    tau = evaluate(state.knot_t[0, TAU], state.knot_x[0, TAU], state.knot_dx[0, TAU], w)[0]
    assert np.all(np.diff(tau) > 0.0)
    # The clip's own step-length unevenness is kept: l_k = v / f_k scaled by L_k / (V / f_clip_k).
    length = speed * duration * model.length_ratio[0]
    gamma = length - model.step_length[0]
    # root.tz: (T_IC, (beta_W - 1) Gamma, 0), (T_OC, beta_P Gamma, 0).
    assert value(ROOT_Z, 0.0) == pytest.approx((model.beta_w[0] - 1.0) * gamma, abs=1e-9)
    assert value(ROOT_Z, duration) == pytest.approx(model.beta_p[0] * gamma, abs=2e-3)
    # swing.tz ends at Gamma, swing.tx at 0; root.ry's scale is F_PS(l) / F_PS(L).
    assert value(SWING_Z, duration) == pytest.approx(gamma, abs=5e-3)
    assert value(SWING_X, duration) == pytest.approx(0.0, abs=1e-9)
    scale = profile.pelvic_swivel(np.array(length)) / profile.pelvic_swivel(model.step_length[0])
    assert value(ROOT_RY, duration) == pytest.approx(float(scale), rel=2e-2)


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_crowd_equals_separate_walkers(model: GaitModel, threads: int) -> None:
    """The same motion whether walkers run together, over threads (uneven ranges for 3), or alone."""
    rng = np.random.default_rng(7)
    n = 5
    frames = seconds(4.0)
    speeds = rng.uniform(0.6, 1.9, size=(n, 1)) + 0.2 * np.sin(np.arange(frames) / 20.0 + rng.uniform(0, 6, size=(n, 1)))
    headings = np.cumsum(rng.normal(0.0, 0.01, size=(n, frames)), axis=1)
    vel = heading_velocities(speeds, headings)
    starts = rng.uniform(-5, 5, size=(n, 2))
    crowd = Crowd(model, starts, headings[:, 0], np.linalg.norm(vel[:, 0], axis=1), threads=threads)
    walkers = [Walker(model, starts[i], headings[i, 0], float(np.linalg.norm(vel[i, 0]))) for i in range(n)]
    for f in range(frames):
        group = crowd.update(1.0 / FPS, vel[:, f])
        for i, walker in enumerate(walkers):
            single = walker.update(1.0 / FPS, vel[i, f])
            assert np.abs(group.rotations[i] - single.rotations).max() < 1e-9
            assert np.abs(group.translations[i] - single.translations).max() < 1e-9
            assert np.array_equal(group.contacts[i], single.contacts) and group.switched[i] == single.switched


def test_update_into_a_reused_pose_equals_a_fresh_one(model: GaitModel) -> None:
    rng = np.random.default_rng(8)
    n = 6
    starts = rng.uniform(-3, 3, size=(n, 2))
    fresh, reused = (Crowd(model, starts, 0.3, 1.2, threads=2) for _ in range(2))
    out = reused.update(1.0 / FPS, np.tile([0.4, 1.1], (n, 1)))
    fresh.update(1.0 / FPS, np.tile([0.4, 1.1], (n, 1)))
    for f in range(seconds(2.0)):
        vel = np.stack((np.full(n, 0.4 + 0.3 * np.sin(f / 9)), np.full(n, 1.1)), axis=1) + rng.normal(0, 0.05, (n, 2))
        expected = fresh.update(1.0 / FPS, vel)
        got = reused.update(1.0 / FPS, vel, out=out)
        assert got is out
        for name in ("rotations", "translations", "contacts", "ideal", "root", "step", "switched"):
            assert np.array_equal(getattr(got, name), getattr(expected, name)), name
    with pytest.raises(ValueError, match=r"out\.rotations"):
        reused.update(1.0 / FPS, vel, out=Crowd(model, starts[:2]).pose())


def test_a_state_the_kernel_cannot_read_is_refused_naming_the_field(model: GaitModel) -> None:
    """The compiled kernel trusts its arrays: the Python side checks them first, one line per field."""
    state = initial_state(model, np.zeros((3, 2)), 0.0, 1.3)
    strided = state._replace(lean=np.zeros(6)[::2])
    with pytest.raises(ValueError, match=r"state\.lean: expected a writeable C-contiguous float64 array over 3 walkers"):
        advance_in_place(model, strided, 1.0 / FPS, np.tile([0.0, 1.3], (3, 1)))
    with pytest.raises(ValueError, match=r"state\.step"):
        advance_in_place(model, state._replace(step=state.step.astype(np.int32)), 1.0 / FPS, np.tile([0.0, 1.3], (3, 1)))
    # The state itself still advances.
    assert advance_in_place(model, state, 1.0 / FPS, np.tile([0.0, 1.3], (3, 1))).rotations.shape == (3, model.num_joints, 4)


def test_ends_with_both_feet_on_the_ground(model: GaitModel) -> None:
    """When the input runs out the walker finishes its step: the last frame is an initial contact."""
    result = walk(model, np.full(seconds(2.3), 1.4))
    assert result.clip.num_frames > result.driven_frames + 1
    pos = result.clip.world()[1]
    canon = model.canon
    legs = canon.legs[:, 2:]
    # Each foot touches down where a planted ankle or toe joint of the clip sits.
    planted = np.array([[np.median(canon.world[1][canon.contacts[:, leg, c], legs[leg, c], 1]) for c in range(2)] for leg in range(2)])
    above = pos[-1, legs.ravel(), 1].reshape(2, 2) - planted
    # At heel strike the heel, not a joint, touches: the bundled walk's ankle is 14.6 mm above its
    # planted height there, so a foot is down when a joint is within 2 cm of where it plants.
    assert np.all(above.min(axis=1) < 0.02), above


velocity_sequences = st.lists(
    st.tuples(st.floats(0.5, 2.0), st.floats(-0.6, 0.6), st.integers(5, 90)),
    min_size=2,
    max_size=6,
)


def deferred_lag(model: GaitModel, result: Synthesis, speeds: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """(F,) at each frame of ``result``, how far the ideal has run from where the walker's own
    plans' speeds would have taken it. A new speed asked for once the swing foot is coming down
    (the step's time warp past the clip's feet adjacent) waits for the step switch, which keeps
    that step's landing, where and when (ckernel/advance.c): until then the ideal moves at the new
    speed and the step at the speed it was planned for, so the walker falls behind (or runs ahead)
    by their difference over that time, and catches up from the landing on. Summed over the walk:
    how far the walker may be left behind, not how soon it catches up. Walks the same online
    update frame by frame (the last velocity held through the finish, as ``synthesize`` does),
    checking that it is the same walk and that a speed waits only past feet adjacent."""
    velocities = heading_velocities(speeds, headings)
    state = initial_state(model, np.zeros((1, 2)), headings[:1], speeds[:1])
    lag = np.zeros(len(result.root))
    for f in range(1, len(lag)):
        velocity = velocities[min(f, len(velocities)) - 1]
        now = state.time[0] + 1.0 / FPS
        clip_time = evaluate(state.knot_t[0, TAU], state.knot_x[0, TAU], state.knot_dx[0, TAU], np.array(now))[0]
        coming_down = clip_time >= model.canon.events[state.step[0], 2]
        pose = advance_in_place(model, state, 1.0 / FPS, velocity[None])
        assert np.abs(pose.root[0] - result.root[f]).max() < 1e-9, f
        waiting = abs(np.clip(np.linalg.norm(velocity), *model.profile.speed_range) - state.plan_speed[0])
        assert waiting < 1e-9 or coming_down, f
        lag[f] = lag[f - 1] + waiting / FPS
    return lag


# Found by hypothesis: 2.0 m/s asked for past feet adjacent of a step slowed to 0.625, 5 frames
# before the input ends; the step lands 0.35 s later, 0.48 m behind (0.50 m with the pelvis's own
# sway). Then two that a search of 2000 finds: slowing down past feet adjacent, and waiting in
# several steps. And one a run on main found: up to 2.0 m/s twice, the second time 5 frames before
# the end (1.04 m from the ideal, against the flat quarter stride's 0.428).
@example([(1.0, 0.0, 7), (0.625, 0.0, 19), (2.0, 0.0, 5)])
@example([(0.5, 0.0, 5), (2.0, 0.0, 22), (0.5, 0.0, 11), (2.0, 0.0, 5)])
@example([(1.801, 0.0, 90), (0.5, -0.409, 8), (1.801, -0.227, 90), (0.5, -0.409, 8)])
@example([(0.5, 0.528, 31), (1.0, 0.0, 57), (1.973, 0.445, 76), (0.592, 0.0, 11), (1.9, 0.0, 31), (1.0, 0.0, 57)])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(velocity_sequences)
def test_random_velocity_sequences(model: GaitModel, segments: list[tuple[float, float, int]]) -> None:
    """Random piecewise speeds and turn rates within the limits keep every promise."""
    speeds = np.concatenate([np.full(n, v) for v, _, n in segments])
    rates = np.concatenate([np.full(n, r) for _, r, n in segments])
    headings = np.cumsum(rates) / FPS
    result = walk(model, speeds, headings)
    pos = result.clip.world()[1]
    assert np.all(np.isfinite(pos))
    assert planted_drift(result, model.canon.legs, pos) < 1.0 * MM
    # The pelvis sways about the ideal by less than a quarter stride (issue 4), behind or ahead of
    # it by what the speeds that waited for a step switch left it at most.
    err = np.linalg.norm(result.root[:, [0, 2]] - result.ideal, axis=1)
    quarter_stride = 0.25 * 2.0 * model.profile.step_length(np.array(2.0))
    assert np.all(err < quarter_stride + deferred_lag(model, result, speeds, headings)), err.max()
    assert len(contact_runs(result.contacts[:, 0, 1])) >= 1


def _landings(model: GaitModel, result) -> np.ndarray:
    """Where each new support ankle stands (z) at the frames a step begins."""
    pos = result.clip.world()[1]
    starts = np.flatnonzero(np.diff(result.step) != 0) + 1
    return np.array([pos[f, model.canon.legs[result.step[f], 2], 2] for f in starts])


def test_a_disturbance_dies_out_in_the_step_lengths(model: GaitModel) -> None:
    """A speed change mid-stride from 1.0 to 1.8 m/s: the step lengths settle on the new steady
    step, each step's error smaller than the one before (not long and short steps in turn), or
    within the steady steps' own spread about their median (the clip's two steps differ)."""
    change = seconds(2.37)
    result = walk(model, np.r_[np.full(change, 1.0), np.full(seconds(6.0), 1.8)])
    lengths = np.diff(_landings(model, result))
    after = lengths[np.searchsorted(np.flatnonzero(np.diff(result.step) != 0), change) + 1 :]
    steady = float(np.median(after[-4:]))
    error = np.abs(after - steady)
    assert error[-4:].max() < 0.01 * steady
    assert np.all(error[1:6] <= np.maximum(error[:5], error[-4:].max()) + 1e-3)
