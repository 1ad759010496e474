"""The synthesizer's kernel, the Python side: the state layout and the model's constants as the
compiled code (C, ``gaitlib/ckernel/``, built at install as ``gaitwalk.gaitlib._kernel``) reads them.

The kernel is written once, in C, over plain structs (``ckernel/model.h``): one function per step
of the paper (``plan.c``: the steady gait, re-timing and planning a step; ``advance.c``: the lean
and a walker's frame; ``pose.c``: the feet, the reach limit and the IK; ``stand.c``: starting,
stopping, standing and turning on the spot; ``ik.h``, ``hermite.h``,
``sampler.h``, ``vec.h``: the arithmetic). This module turns a model and a :class:`CrowdState`
into the kernel's :class:`~gaitwalk.gaitlib._kernel.Model` and
:class:`~gaitwalk.gaitlib._kernel.State`, which hold pointers into the arrays (and keep them
alive); their methods loop over walkers with the GIL released. Callers check shapes and dtypes
once; the kernel trusts them, allocates nothing (each call keeps its scratch on the C stack) and
keeps nothing between calls but what the state arrays hold.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import _kernel
from gaitwalk.gaitlib.canonical import CanonicalClip
from gaitwalk.gaitlib.profile import GAIT_FUNCTIONS, GaitProfile
from gaitwalk.gaitlib.sampling import LoopSampler
from gaitwalk.gaitlib.terrain import Terrain

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# What a walker is doing, in the kernel's order (ckernel/model.h's enum mode).
MODE_NAMES = ("walk", "ramp", "brake", "close", "stand", "start")
MODE_WALK, MODE_RAMP, MODE_BRAKE, MODE_CLOSE, MODE_STAND, MODE_START = range(len(MODE_NAMES))
# The warp curves of a step, in the kernel's order (ckernel/model.h's enum curve); the GROUND_*
# curves carry the swing foot over terrain (ckernel/terrain.c) and are zero on flat ground.
(
    TAU, ROOT_Z, ROOT_Y, ROOT_RY, SWING_X, SWING_Y, SWING_Z, SWING_YAW, TURN_ALPHA, TURN_D, FLEX_SUPPORT, FLEX_SWING, FLEX_TRAILING,
    GROUND_X, GROUND_Y, GROUND_Z, GROUND_PITCH, GROUND_ROLL,
) = range(18)  # fmt: skip
NUM_CURVES = _kernel.NUM_CURVES
KNOTS = _kernel.KNOTS  # knots per curve
GROUND_STATE = _kernel.GROUND_STATE  # per walker: the pelvis's ground filter and the planted feet's ground
SWING_SAMPLES = _kernel.SWING_SAMPLES  # a swing's clearance checks (model.h)
UPHILL_GRADES = _kernel.UPHILL_GRADES  # slopes of 0 to 9 degrees a step's reach uphill is known at (model.h)
MAX_HEEL_ELEVATION = _kernel.MAX_HEEL_ELEVATION  # radians: the steepest a lifted heel puts the ankle over the toe (model.h)


class CrowdState(NamedTuple):
    """The state of N walkers, every field an array over walkers (about 3.3 KB per walker).

    A :class:`~gaitwalk.gaitlib.walker.Crowd` updates its state's arrays in place;
    :func:`~gaitwalk.gaitlib.walker.advance` works on a copy.
    """

    step: IntArray  # (N,) 0 or 1
    time: Array  # (N,) world seconds since the current step began
    origin: Array  # (N, 2) frame origin on the ground (x, z)
    heading: Array  # (N,) frame heading
    trailing_origin: Array  # (N, 2) the previous step's frame, which holds the trailing foot
    trailing_heading: Array  # (N,)
    knots: Array  # (N, NUM_CURVES, 3, KNOTS) each curve's knot times, values and slopes (knot_t, knot_x, knot_dx)
    step_end: Array  # (N,) world time at which the step's time warp reaches T_OC (the step switch), kept with its knots
    ideal: Array  # (N, 2)
    plan_speed: Array  # (N,)
    plan_heading: Array  # (N,)
    velocity_heading: Array  # (N,) heading of the last velocity (for the lean)
    lean: Array  # (N,) radians, toward the walker's left
    lean_rate: Array  # (N,)
    clamped: NDArray[np.bool_]  # (N,) the last velocity was outside the profile's speed range
    ground: Array  # (N, GROUND_STATE) on terrain: the pelvis's filtered ground height and rate, the planted feet's ground
    # Starting, stopping and standing (ckernel/stand.c):
    mode: IntArray  # (N,) what each walker is doing (ckernel/model.h's enum mode; MODE_NAMES)
    follow: Array  # (N,) the speed a start's ramp or a stop has reached
    stop_point: Array  # (N, 2) where a stop brings the pelvis to rest
    blend: Array  # (N, 4) standing weight (0 walking, 1 standing), its rate, time to its target, walking curves' rest time
    stand_feet: Array  # (N, 2, 11) the standing feet: ankle position, rotation (xyzw), the toes' local rotation (xyzw)
    stand_time: Array  # (N,) seconds standing
    pivot: Array  # (N, 6) a pivot step: leg (-1: none), elapsed, angle, centre (x, z), first of a pair
    hold: Array  # (N, 2) clip times between which a start or a closing step holds its support foot's sample
    ideal_path: Array  # (N, 10) the ideal's own curve in a start or a stop
    input_ideal: Array  # (N, 2) where the input alone puts the ideal since a start (the ramp catches it up)
    heading_yaw: Array  # (N, 2, 4) sine and cosine of heading and of half of it, then of trailing_heading: what a frame's pose turns by
    lean_yaw: Array  # (N, 4) sine and cosine of lean and of half of it: what the pose leans by

    @property
    def knot_t(self) -> Array:
        """(N, NUM_CURVES, KNOTS) the curves' knot times: a view of ``knots``."""
        return self.knots[:, :, 0]

    @property
    def knot_x(self) -> Array:
        """(N, NUM_CURVES, KNOTS) the curves' knot values: a view of ``knots``."""
        return self.knots[:, :, 1]

    @property
    def knot_dx(self) -> Array:
        """(N, NUM_CURVES, KNOTS) the curves' knot slopes: a view of ``knots``."""
        return self.knots[:, :, 2]

    @property
    def size(self) -> int:
        return int(self.step.shape[0])

    def nbytes_per_walker(self) -> float:
        return sum(a.nbytes for a in self) / self.size

    def copy(self) -> CrowdState:
        return CrowdState(*(a.copy() for a in self))

    @staticmethod
    def empty(n: int) -> CrowdState:
        def f(*shape: int) -> Array:
            return np.zeros((n, *shape))

        return CrowdState(
            np.zeros(n, dtype=np.int64), f(), f(2), f(), f(2), f(), f(NUM_CURVES, 3, KNOTS), f(),
            f(2), f(), f(), f(), f(), f(), np.zeros(n, dtype=np.bool_), f(GROUND_STATE),
            np.zeros(n, dtype=np.int64), f(), f(2), f(4), f(2, 11), f(), f(6), f(2), f(10), f(2), f(2, 4), f(4),
        )  # fmt: skip


def bind(model: _kernel.Model, state: CrowdState) -> _kernel.State:
    """The kernel's view of ``state``'s arrays, which must be C-contiguous and of CrowdState.empty's dtypes and shapes."""
    n = state.size
    for name, a in zip(CrowdState._fields, state, strict=True):
        expected = np.bool_ if name == "clamped" else np.int64 if name in ("step", "mode") else np.float64
        if a.dtype != expected or a.shape[:1] != (n,) or not a.flags.c_contiguous or not a.flags.writeable:
            raise ValueError(f"state.{name}: expected a writeable C-contiguous {np.dtype(expected).name} array over {n} walkers")
    return _kernel.State(model, state._asdict(), n)


def kernel_model(
    canon: CanonicalClip, profile: GaitProfile, sampler: LoopSampler, parts: dict[str, Any], terrain: Terrain | None = None
) -> _kernel.Model:
    """The kernel's model from the clip, the anchored profile, the clip sampler and the per-step
    constants of :func:`gaitwalk.gaitlib.model.build_model` (``parts``, named as GaitModel's fields),
    on ``terrain`` (None: flat ground at y = 0)."""
    skel = canon.clip.skeleton
    curves = [getattr(profile, name) for name in GAIT_FUNCTIONS]
    width = max(c.t.size for c in curves)
    gait = np.zeros((3, 6, width))
    for g, c in enumerate(curves):
        gait[:, g, : c.t.size] = (c.t, c.x, c.dx)
    chain = np.array(parts["hip_chain"], dtype=np.int64)
    if chain.size + 1 > _kernel.MAX_CHAIN:
        raise ValueError(f"legs: {chain.size} joints between the pelvis and the thighs, at most {_kernel.MAX_CHAIN - 1}")
    # Where each joint's world transform sits in the kernel's scratch: the pelvis first, then the chain.
    slot = np.full(skel.num_joints, -1, dtype=np.int64)
    slot[canon.pelvis] = 0
    slot[chain] = np.arange(1, chain.size + 1)

    def f64(a: Any) -> Array:
        return np.ascontiguousarray(a, dtype=np.float64)

    fields: dict[str, Any] = {
        name: f64(parts[key])
        for name, key in (
            ("events", "events"),
            ("foot_flat", "foot_flat"),
            ("extremes", "extremes"),
            ("step_length", "step_length"),
            ("beta_p", "beta_p"),
            ("beta_w", "beta_w"),
            ("anchor", "anchor"),
            ("next_anchor", "next_anchor"),
            ("trailing_anchor", "trailing_anchor"),
            ("root_end", "root_end"),
            ("step_hips", "step_hips"),
            ("end_offset", "end_offset"),
            ("line_x", "line_x"),
            ("duration_ratio", "duration_ratio"),
            ("length_ratio", "length_ratio"),
            ("ds_ratio", "double_support_ratio"),
            ("flexion_ratio", "flexion_ratio"),
            ("flexion_at_clip", "flexion_at_clip"),
            ("landing_turn", "landing_turn"),
            ("swivel_at_clip", "swivel_at_clip"),
            ("apex_at_clip", "apex_at_clip"),
            ("nadir_at_clip", "nadir_at_clip"),
            ("toe_offset", "toe_offset"),
            ("leg_reach", "leg_reach"),
            ("max_step_length", "max_step_length"),
            ("uphill_reach", "uphill_reach"),
            ("foot_pivot", "foot_pivot"),
            ("foot_ankle", "foot_ankle"),
            ("foot_toe", "foot_toe"),
            ("toe_out", "toe_out"),
            ("foot_length", "foot_length"),
            ("swing_progress", "swing_progress"),
            ("swing_reach", "swing_reach"),
            ("swing_pitch", "swing_pitch"),
            ("swing_lift", "swing_lift"),
            ("stance_back", "stance_back"),
            ("stance_rise", "stance_rise"),
        )
    }
    fields.update(
        values=f64(sampler.values),
        slopes=f64(sampler.slopes),
        shift=f64(sampler.period_shift),
        fps=float(sampler.fps),
        period=sampler.period,
        channels=int(sampler.values.shape[1]),
        joints=skel.num_joints,
        is_apex=np.ascontiguousarray(parts["extreme_is_apex"], dtype=np.uint8),
        anc_rot=f64(parts["ancestors_world"][0]),
        anc_pos=f64(parts["ancestors_world"][1]),
        hip_chain=chain,
        hip_chain_length=int(chain.size),
        chain_slot=slot,
        parents=np.ascontiguousarray(skel.parents, dtype=np.int64),
        rest_offsets=f64(skel.rest_offsets),
        root_t0=f64(canon.clip.root_translation[0]),
        root0=f64(canon.root_position[0]),
        legs=np.ascontiguousarray(canon.legs, dtype=np.int64),
        pelvis=int(canon.pelvis),
        contacts=np.ascontiguousarray(canon.contacts, dtype=np.uint8),
        clip_fps=float(canon.clip.fps),
        num_frames=int(canon.clip.num_frames),
        speed_lo=float(profile.speed_range[0]),
        speed_hi=float(profile.speed_range[1]),
        lean_stiffness=float(profile.lean_stiffness),
        max_turn=float(profile.max_turn_per_step),
        gait_t=f64(gait[0]),
        gait_x=f64(gait[1]),
        gait_dx=f64(gait[2]),
        gait_k=np.array([c.t.size for c in curves], dtype=np.int64),
        gait_width=width,
        terrain_heights=None if terrain is None else terrain.heights,
        terrain_nx=0 if terrain is None else terrain.shape[1],
        terrain_nz=0 if terrain is None else terrain.shape[0],
        terrain_x0=0.0 if terrain is None else terrain.origin[0],
        terrain_z0=0.0 if terrain is None else terrain.origin[1],
        terrain_cell=1.0 if terrain is None else terrain.cell,
        pelvis_stiffness=float(profile.ground.pelvis_stiffness),
        heel_lift_ratio=float(profile.ground.heel_lift_ratio),
        lean_uphill=float(profile.ground.lean_uphill),
        lean_downhill=float(profile.ground.lean_downhill),
        cadence_uphill=float(profile.ground.cadence_uphill),
        cadence_downhill=float(profile.ground.cadence_downhill),
        shortest_uphill_step=float(profile.ground.shortest_uphill_step),
        toe_out_cos=f64(np.cos(parts["toe_out"])),
        toe_out_sin=f64(np.sin(parts["toe_out"])),
        stand_rotations=f64(parts["stand_rotations"]),
        stand_root_rot=f64(parts["stand_root_rotation"]),
        stand_height=float(parts["stand_height"]),
        stand_hips=f64(parts["stand_hips"]),
        stand_reach=f64(parts["stand_reach"]),
        stand_bend=f64(parts["stand_bend"]),
        stance_width=float(parts["stance_width"]),
        flat_time=f64(parts["flat_time"]),
        left_leg=int(parts["left_leg"]),
        max_acceleration=float(profile.max_acceleration),
        max_deceleration=float(profile.max_deceleration),
        stand_speed=float(parts["stand_speed"]),
        heel_clear=float(parts["heel_clear"]),
        idle=1.0 if profile.stand_idle else 0.0,
    )
    return _kernel.Model(fields)
