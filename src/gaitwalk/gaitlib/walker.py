"""The walking synthesizer of the paper (sections 4.2–4.5), online and vectorised over walkers.

One implementation serves one walker and a crowd: every quantity is an array over N walkers
(struct of arrays), and :class:`Walker` is the N = 1 case of :class:`Crowd`. Each frame a walker
sees only the velocity it is given now; it never sees the future path.

How a step is made
------------------
A walker is always in one of the canonical clip's two steps (``step`` 0 or 1; step k is supported
by leg k). *Step space* is the clip's own space shifted so the support foot's planted ankle (its
*anchor*) is at the origin; a *frame* (origin ``O`` on the ground, heading ``h``) places step space
in the world. Within a step, warp curves are Hermite curves over *world time since the step began*
``w``:

- ``TAU``: the time warp τ(w) → clip time (Table 2 / Table 4), monotone.
- ``ROOT_Z``, ``ROOT_Y``: offsets of the pelvis along the walk and up; ``ROOT_RY``: scale of the
  pelvis yaw (pelvic swivel).
- ``SWING_X``, ``SWING_Y``, ``SWING_Z``, ``SWING_YAW``: offsets of the swing ankle from lift-off (T_OT)
  to landing (T_OC). The paper warps tx and tz and, at a step switch, tx and ry (section 4.4);
  ``SWING_Y`` carries the small height difference between the foot rolling on its toe at lift-off
  and the clip's foot, which the paper leaves implicit.
- ``TURN_ALPHA``, ``TURN_D``: the turn of the swing space about the support foot and its lateral
  translation (Fig. 1, equations 2–4), zero during double support.
- ``FLEX_SUPPORT``, ``FLEX_SWING``, ``FLEX_TRAILING``: foot-flexion functions (Table 3): extra pitch
  of a foot about its lateral axis. The support curve runs past T_OC to the foot's own toe-off and
  is carried into the next step as ``FLEX_TRAILING`` (reading notes 5).

At a step switch the landing foot becomes the support foot: the new frame is the old one carried
through the swing's turn and offsets, so the landing foot does not move; the old support foot is
held in its old frame, rolling on its toe, until lift-off. A speed or heading change re-plans every
curve from the current time, with the current value and slope as the first constraint (Table 4),
so nothing pops and velocities stay continuous.

Centre of mass and the ideal position
-------------------------------------
The application's *ideal position* is the Euler integral of the velocity it gives. The pelvis
(projected on the ground; our centre-of-mass proxy) is planned to meet the ideal position at the
end of each step, offset by where the clip's own pelvis lies from its constant-velocity line at
that moment. That offset is zero at the end of every second step (the loop), so the pelvis meets
the ideal position exactly every second step and oscillates about it in between (section 4.3).

Readings of the paper this module takes (see ``shared/notes/reading-the-paper.md``): F_f is the
step frequency, l = v / F_f(v), Γ = l − L, τ maps world time to clip time, the pole value is the
knee's swivel angle, and the lean spring's steady angle is the inverted pendulum's atan(a_c / g).

Under input no walker could follow (a reversal every frame, a 180-degree turn in one frame, noise),
the model keeps its promise about the feet and gives way on the path: the lean follows the turn
rate the walker can take (``max_turn_per_step`` a step), the end-of-step pelvis target stays
between the feet and within ``MAX_LATERAL`` step lengths aside (``ckernel/plan.c``), and a pelvis
still out of a planted leg's reach after it is lowered is pulled toward that ankle (``ckernel/pose.c``). The walker then lags the ideal
position by a few steps at most and meets it again once the input is sane.

How it runs
-----------
The model is one compiled kernel (C, built at install: :mod:`gaitwalk.gaitlib.kernel` says where
each step of the paper lives): a walker's frame, advancing the state, re-planning and solving the
pose, and loops over walkers, serial or, for large crowds, over threads (the kernel releases the
GIL). A crowd keeps its state as arrays over walkers and the kernel updates them in place;
:func:`~gaitwalk.gaitlib.model.build_model` builds the constants once; :mod:`gaitwalk.gaitlib.threads`
spreads walkers over the cores. The kernel allocates nothing: each call keeps its working memory on
its own stack. Nothing global is accumulated: positions are only ever the frame origin and the
ideal position, times restart at every step, so ten hours of walking are as well conditioned as
ten seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import _kernel
from gaitwalk.gaitlib.kernel import CrowdState, bind
from gaitwalk.gaitlib.model import GaitModel
from gaitwalk.gaitlib.threads import PARALLEL_MIN_WALKERS, cores, over_walkers

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Pose:
    """Synthesised poses of N walkers for one frame.

    rotations (N, J, 4) and translations (N, J, 3) are local joint transforms of the canonical
    clip's skeleton; contacts (N, 2, 2) flag planted (ankle, toe) per leg; ideal (N, 2) is the
    ideal ground position; switched (N,) marks walkers that began a new step this frame.
    """

    rotations: Array
    translations: Array
    contacts: NDArray[np.bool_]
    ideal: Array
    root: Array
    step: IntArray
    switched: NDArray[np.bool_]


# --- the public API ------------------------------------------------------------------------------


def initial_state(model: GaitModel, positions: ArrayLike, headings: ArrayLike, speeds: ArrayLike) -> CrowdState:
    """Walkers in steady-state walking at the start of step 0, pelvis over ``positions`` (N, 2);
    a walker whose speed is below the model's ``stand_speed`` (0, say) stands there instead, facing
    its heading."""
    positions = np.ascontiguousarray(np.atleast_2d(np.asarray(positions, dtype=np.float64)))
    n = positions.shape[0]
    if positions.shape != (n, 2) or n == 0:
        raise ValueError(f"positions: expected shape (N, 2) with N >= 1, got {positions.shape}")
    heading = np.ascontiguousarray(np.broadcast_to(np.asarray(headings, dtype=np.float64), (n,)))
    speed = np.ascontiguousarray(np.broadcast_to(np.asarray(speeds, dtype=np.float64), (n,)))
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(heading)) and np.all(np.isfinite(speed))):
        raise ValueError("positions, headings and speeds must be finite")
    state = CrowdState.empty(n)
    bind(model.kernel, state).initial(positions, heading, speed)
    return state


def _rests_input(rests: ArrayLike | None, n: int) -> Array | None:
    """(n, 2) stop points, NaN rows for none; None when none is given at all."""
    if rests is None:
        return None
    r = np.ascontiguousarray(np.asarray(rests, dtype=np.float64).reshape(-1, 2))
    if r.shape[0] != n:
        raise ValueError(f"stop_at: expected one (x, z) per walker, shape ({n}, 2), got {np.shape(rests)}")
    if np.any(np.isinf(r)):
        raise ValueError("stop_at: coordinates must be finite, or NaN for no stop point")
    return r


def _frames_input(velocity: ArrayLike, n: int, dt: float) -> Array:
    v = np.ascontiguousarray(np.asarray(velocity, dtype=np.float64).reshape(-1, 2))
    if v.shape[0] != n:
        raise ValueError(f"velocity: expected one (vx, vz) per walker, shape ({n}, 2), got {np.shape(velocity)}")
    if not np.all(np.isfinite(v)):
        raise ValueError("velocity: every component must be finite")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt: must be a positive number of seconds, got {dt!r}")
    return v


def _new_pose(model: GaitModel, n: int) -> tuple[Array, Array, NDArray[np.bool_], Array, Array, IntArray, NDArray[np.bool_]]:
    """Arrays for a :class:`Pose` of ``n`` walkers, in its field order."""
    j = model.num_joints
    return (
        np.empty((n, j, 4)), np.empty((n, j, 3)), np.empty((n, 2, 2), dtype=np.bool_), np.empty((n, 2)), np.empty((n, 3)),
        np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.bool_),
    )  # fmt: skip


def advance_in_place(
    model: GaitModel,
    state: CrowdState,
    dt: float,
    velocity: ArrayLike,
    threads: int | None = None,
    out: Pose | None = None,
    stop_at: ArrayLike | None = None,
) -> Pose:
    """Advance every walker of ``state`` (updated in place) by ``dt`` seconds under ground
    velocities ``velocity`` (N, 2) (x, z), and return their poses. ``threads``: how many cores to
    spread the walkers over (default: all of them from PARALLEL_MIN_WALKERS walkers on, else 1).

    A velocity slower than the model's ``stand_speed`` stops a walker (it brakes within a step or
    two, a little past where it was asked to) and it stands; a faster one starts it again. While
    standing, a velocity too slow to walk but not zero turns it on the spot to face that way.
    ``stop_at`` (N, 2), where known: the point each walker is to come to rest at (NaN: none), so
    it brakes ahead of it and stands there (a trajectory's stop; the game's predicted stop).

    ``out``: a pose of these walkers (an earlier return value) to write this frame's into, and
    return, instead of new arrays. A frame loop that reuses one saves fresh memory every frame
    (12 MB for 10,000 walkers), which costs time, most of all when threads fault it in together.
    """
    return _advance(model, state, bind(model.kernel, state), dt, velocity, threads, out, stop_at)


def _advance(
    model: GaitModel,
    state: CrowdState,
    bound: _kernel.State,
    dt: float,
    velocity: ArrayLike,
    threads: int | None,
    out: Pose | None,
    stop_at: ArrayLike | None = None,
) -> Pose:
    n = state.size
    v = _frames_input(velocity, n, float(dt))
    rests = _rests_input(stop_at, n)
    if out is None:
        out = Pose(*_new_pose(model, n))
    else:
        _check_pose(out, n, model.num_joints)
    if threads is None:
        threads = cores() if n >= PARALLEL_MIN_WALKERS else 1
    over_walkers(bound.frame, n, threads, float(dt), v, out.rotations, out.translations, out.contacts, out.root, out.switched, rests)
    np.copyto(out.ideal, state.ideal)
    np.copyto(out.step, state.step)
    return out


def _check_pose(pose: Pose, n: int, j: int) -> None:
    expected = (
        ("rotations", (n, j, 4), np.float64),
        ("translations", (n, j, 3), np.float64),
        ("contacts", (n, 2, 2), np.bool_),
        ("ideal", (n, 2), np.float64),
        ("root", (n, 3), np.float64),
        ("step", (n,), np.int64),
        ("switched", (n,), np.bool_),
    )
    for name, shape, dtype in expected:
        a = getattr(pose, name)
        if a.shape != shape or a.dtype != dtype or not a.flags.c_contiguous or not a.flags.writeable:
            raise ValueError(f"out.{name}: expected a writeable C-contiguous {np.dtype(dtype).name} array of shape {shape}")


def advance(model: GaitModel, state: CrowdState, dt: float, velocity: ArrayLike) -> tuple[CrowdState, Pose]:
    """Advance every walker by ``dt`` seconds under ground velocities ``velocity`` (N, 2) (x, z);
    ``state`` is left as it was (see :func:`advance_in_place`)."""
    new = state.copy()
    return new, advance_in_place(model, new, dt, velocity)


def pose_of(model: GaitModel, state: CrowdState, switched: NDArray[np.bool_] | None = None) -> Pose:
    """The pose of every walker in ``state``: warps, turning, lean and IK (sections 4.2–4.5)."""
    pose = Pose(*_new_pose(model, state.size))
    bind(model.kernel, state).pose(pose.rotations, pose.translations, pose.contacts, pose.root)
    np.copyto(pose.ideal, state.ideal)
    np.copyto(pose.step, state.step)
    if switched is not None:
        np.copyto(pose.switched, switched)
    return pose


@dataclass(frozen=True, eq=False)
class Run:
    """N walkers driven through whole velocity sequences (see :func:`run`), per walker and frame.

    rotations (N, T, J, 4), translations (N, T, J, 3), contacts (N, T, 2, 2), ideal (N, T, 2),
    root (N, T, 3), step (N, T); clamped_frames and steps (N,) count clamped inputs and initial
    contacts made; length (N,) is each walker's own frame count (start, driven frames, finish).
    Frame 0 is the start; frames past a walker's length repeat its last pose.
    """

    rotations: Array
    translations: Array
    contacts: NDArray[np.bool_]
    ideal: Array
    root: Array
    step: IntArray
    clamped_frames: IntArray
    steps: IntArray
    length: IntArray


def run(
    model: GaitModel,
    state: CrowdState,
    dt: float,
    velocities: ArrayLike,
    finish_frames: int,
    frames: ArrayLike | None = None,
    stop_at: ArrayLike | None = None,
    stop: bool = False,
    leads: ArrayLike | None = None,
) -> Run:
    """Drive the walkers of ``state`` (updated in place) frame by frame through ``velocities``
    (N, F, 2), each frame the same online update as :meth:`Crowd.update` (``stop_at`` (N, F, 2):
    its stop points, as :func:`advance_in_place` takes them); then, for up to ``finish_frames``
    more, hold each walker's last velocity until its next initial contact (both feet on the
    ground), or with ``stop`` ask for none until it stands still, and hold its pose from there.
    ``frames`` (N,) gives walkers inputs of their own length (the first ``frames[i]`` rows of
    theirs; default all F). ``leads`` (N, F): seconds each frame's input runs ahead of the path
    since its last start (a start begun early: the ramp after it catches up with where the input
    was that long before; default 0). Walkers run in parallel over the cores.
    """
    v = np.ascontiguousarray(np.asarray(velocities, dtype=np.float64))
    n = state.size
    if v.ndim != 3 or v.shape[0] != n or v.shape[2] != 2 or v.shape[1] == 0:
        raise ValueError(f"velocities: expected shape ({n}, F, 2) with F >= 1, got {v.shape}")
    driven = np.full(n, v.shape[1], dtype=np.int64) if frames is None else np.ascontiguousarray(np.asarray(frames, dtype=np.int64))
    if driven.shape != (n,) or driven.min() < 1 or driven.max() > v.shape[1]:
        raise ValueError(f"frames: expected ({n},) counts between 1 and {v.shape[1]}")
    _frames_input(v[:, 0], n, float(dt))
    if not all(np.all(np.isfinite(v[i, : driven[i]])) for i in range(n)):
        raise ValueError("velocities: every component must be finite")
    rests = None
    if stop_at is not None:
        rests = np.ascontiguousarray(np.asarray(stop_at, dtype=np.float64))
        if rests.shape != v.shape:
            raise ValueError(f"stop_at: expected shape {v.shape} like the velocities, got {rests.shape}")
        if np.any(np.isinf(rests)):
            raise ValueError("stop_at: coordinates must be finite, or NaN for no stop point")
    ahead = None
    if leads is not None:
        ahead = np.ascontiguousarray(np.asarray(leads, dtype=np.float64))
        if ahead.shape != v.shape[:2] or np.any(np.isnan(ahead)) or np.any(ahead < 0.0):
            raise ValueError(f"leads: expected shape {v.shape[:2]} of seconds >= 0, got {ahead.shape}")
    total = int(driven.max()) + 1 + max(int(finish_frames), 0)
    j = model.num_joints
    out = Run(
        rotations=np.empty((n, total, j, 4)),
        translations=np.empty((n, total, j, 3)),
        contacts=np.empty((n, total, 2, 2), dtype=np.bool_),
        ideal=np.empty((n, total, 2)),
        root=np.empty((n, total, 3)),
        step=np.empty((n, total), dtype=np.int64),
        clamped_frames=np.zeros(n, dtype=np.int64),
        steps=np.zeros(n, dtype=np.int64),
        length=np.zeros(n, dtype=np.int64),
    )
    over_walkers(bind(model.kernel, state).run, n, cores(), float(dt), v.shape[1], total, v, driven, out.rotations, out.translations,
                  out.contacts, out.ideal, out.root, out.step, out.clamped_frames, out.steps, out.length, rests, ahead,
                  bool(stop))  # fmt: skip
    used = int(out.length.max())
    return Run(
        out.rotations[:, :used], out.translations[:, :used], out.contacts[:, :used], out.ideal[:, :used], out.root[:, :used],
        out.step[:, :used], out.clamped_frames, out.steps, out.length,
    )  # fmt: skip


class Crowd:
    """N walkers sharing one model; ``update(dt, velocities)`` advances all of them one frame.

    The state's arrays are updated in place. ``threads`` as for :func:`advance_in_place`.
    """

    def __init__(
        self, model: GaitModel, positions: ArrayLike, headings: ArrayLike = 0.0, speeds: ArrayLike | None = None, threads: int | None = None
    ) -> None:
        self.model = model
        self.threads = threads
        positions = np.atleast_2d(np.asarray(positions, dtype=np.float64))
        start = model.canon.speed if speeds is None else speeds
        self._state = initial_state(model, positions, headings, start)
        self._bound = bind(model.kernel, self._state)

    @property
    def state(self) -> CrowdState:
        return self._state

    def update(self, dt: float, velocities: ArrayLike, out: Pose | None = None, stop_at: ArrayLike | None = None) -> Pose:
        """Advance one frame; ``out`` and ``stop_at`` as for :func:`advance_in_place` (reuse a
        pose's arrays; where the walkers are to stop)."""
        return _advance(self.model, self._state, self._bound, dt, velocities, self.threads, out, stop_at)

    def pose(self) -> Pose:
        return pose_of(self.model, self._state)


class Walker:
    """One walker: ``update(dt, velocity)`` with a ground velocity (vx, vz) returns its pose.

    The pose's arrays drop the walker axis: rotations (J, 4), translations (J, 3), contacts (2, 2).
    Every update returns new arrays, which the walker never writes again: a caller may keep them.
    """

    def __init__(self, model: GaitModel, position: ArrayLike = (0.0, 0.0), heading: float = 0.0, speed: float | None = None) -> None:
        self.model = model
        start = model.canon.speed if speed is None else [speed]
        self._state = initial_state(model, np.asarray(position, dtype=np.float64)[None], heading, start)
        self._bound = bind(model.kernel, self._state)
        self._velocity = np.empty((1, 2))
        self._switched = np.empty(1, dtype=np.bool_)
        self._joints = model.num_joints

    @property
    def state(self) -> CrowdState:
        return self._state

    def update(self, dt: float, velocity: ArrayLike, stop_at: ArrayLike | None = None) -> Pose:
        """Advance one frame under ground velocity (vx, vz): (0, 0) stops the walker, a velocity
        again starts it (see :func:`advance_in_place`, also for ``stop_at``, where to stop)."""
        # The lean path of one walker (most of its cost at N = 1 is Python's, not the kernel's): the
        # checks of _frames_input on two numbers, and the kernel's frame written straight into the
        # fresh arrays the pose returns, rather than into arrays of its own that are then copied.
        velocity_in = self._velocity
        try:
            vx, vz = velocity  # type: ignore[misc, str-unpack]
            velocity_in[0, 0], velocity_in[0, 1] = vx, vz
        except (TypeError, ValueError):
            velocity_in[:] = _frames_input(velocity, 1, float(dt))
        dt = float(dt)
        if not (math.isfinite(velocity_in[0, 0]) and math.isfinite(velocity_in[0, 1])):
            raise ValueError("velocity: every component must be finite")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt: must be a positive number of seconds, got {dt!r}")
        rests = None if stop_at is None else _rests_input(stop_at, 1)
        j = self._joints
        rotations, translations, root = np.empty((j, 4)), np.empty((j, 3)), np.empty(3)
        contacts = np.empty((2, 2), dtype=np.bool_)
        self._bound.frame(0, 1, dt, velocity_in, rotations, translations, contacts, root, self._switched, rests)
        state = self._state
        # A frozen dataclass's __init__ sets each field through object.__setattr__: 1 us of the 8 here.
        pose = object.__new__(Pose)
        pose.__dict__.update(rotations=rotations, translations=translations, contacts=contacts, ideal=state.ideal[0].copy(), root=root,
                             step=state.step[0], switched=self._switched[0])  # fmt: skip
        return pose

    def pose(self) -> Pose:
        return _single(pose_of(self.model, self._state))


def _single(pose: Pose) -> Pose:
    return Pose(pose.rotations[0], pose.translations[0], pose.contacts[0], pose.ideal[0], pose.root[0], pose.step[0], pose.switched[0])
