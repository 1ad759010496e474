"""Readers that use none of gaitwalk's code: the oracles for every fidelity test and the benchmark.

- **BVH**: the joint tree, channels, offsets and End Sites as bvhio parses them; the MOTION numbers
  read here in float64 (bvhio keeps them, and composes its transforms, in float32, which on a clip
  walking 5 m in centimetres is off by up to 3 µm) and composed with scipy's Euler rotations:
  channels in file order are intrinsic rotations, position channels replace the offset (bvhio's
  reading). World positions at the file's frames, or at any times with each joint's local rotation
  slerped and its translation interpolated between the frames around it.
- **glTF**: the document as pygltflib parses it, accessors decoded here with numpy, animation
  channels sampled here (LINEAR, STEP, CUBICSPLINE, glTF 2.0 Appendix C), TRS composed into world
  matrices from the scene's roots down, so transforms of nodes above the skeleton (a Z-up rotation,
  a unit scale) are applied.

Both return positions in the file's own units and axes.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class WorldPositions:
    """names (J,), parents (J,) with -1 for roots, times (F,) seconds, positions (F, J, 3).

    End Sites of a BVH are points too, named ``<parent> End Site``, after the joints. nodes: the
    glTF node index of each point (a file's node names need not be unique); empty for a BVH."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    times: Array
    positions: Array
    nodes: tuple[int, ...] = ()

    def index(self, name: str) -> int:
        if self.names.count(name) != 1:
            raise KeyError(f"{self.names.count(name)} points are called {name!r}")
        return self.names.index(name)

    def of_nodes(self, nodes: tuple[int, ...] | list[int]) -> Array:
        """(F, len(nodes), 3) positions of glTF nodes ``nodes``."""
        return self.positions[:, [self.nodes.index(n) for n in nodes]]

    def of(self, names: tuple[str, ...] | list[str]) -> Array:
        """(F, len(names), 3) positions of the points called ``names``."""
        return self.positions[:, [self.index(n) for n in names]]


# --- BVH ---------------------------------------------------------------------------------------


def _motion_numbers(path: Path, frames: int) -> Array:
    """The MOTION block's numbers (frames, channels) in float64."""
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().lower().startswith("frame time")) + 1
    rows = [line.split() for line in lines[start:] if line.strip()]
    return np.array(rows[:frames], dtype=np.float64)


def bvh_world_positions(path: str | Path, times: Array | None = None) -> WorldPositions:
    """World positions of every joint and End Site of a BVH file, at its frames or at ``times`` (s)."""
    import bvhio

    path = Path(path)
    container = bvhio.readAsBvh(str(path), loadKeyFrames=False)
    frames, frame_time = int(container.FrameCount), float(container.FrameTime)
    motion = _motion_numbers(path, frames)
    joints = [joint for joint, _, _ in container.Root.layout()]
    index = {id(j): i for i, j in enumerate(joints)}
    parents = [-1] * len(joints)
    for i, joint in enumerate(joints):
        for child in joint.Children:
            parents[index[id(child)]] = i

    column = 0
    local_rot: list[Rotation] = []
    local_pos = np.zeros((frames, len(joints), 3))
    for i, joint in enumerate(joints):
        local_pos[:, i] = np.array(joint.Offset, dtype=np.float64)
        order, angles = "", []
        for channel in joint.Channels:
            axis = "XYZ".index(channel[0].upper())
            if channel.lower().endswith("position"):
                local_pos[:, i, axis] = motion[:, column]
            else:
                order += channel[0].upper()
                angles.append(motion[:, column])
            column += 1
        local_rot.append(Rotation.from_euler(order, np.stack(angles, axis=1), degrees=True) if order else Rotation.identity(frames))

    file_times = np.arange(frames, dtype=np.float64) * frame_time
    if times is None:
        times = file_times
        rot = np.stack([r.as_matrix() for r in local_rot], axis=1)
    else:
        times = np.asarray(times, dtype=np.float64)
        at = np.clip(times, 0.0, file_times[-1])
        rot = np.stack([Slerp(file_times, r)(at).as_matrix() for r in local_rot], axis=1)
        flat = local_pos.reshape(frames, -1)
        local_pos = np.stack([np.interp(at, file_times, flat[:, c]) for c in range(flat.shape[1])], axis=1).reshape(len(at), -1, 3)

    world_rot = np.zeros_like(rot)
    world_pos = np.zeros_like(local_pos)
    for i, p in enumerate(parents):
        if p < 0:
            world_rot[:, i], world_pos[:, i] = rot[:, i], local_pos[:, i]
        else:
            world_rot[:, i] = world_rot[:, p] @ rot[:, i]
            world_pos[:, i] = world_pos[:, p] + np.einsum("fab,fb->fa", world_rot[:, p], local_pos[:, i])

    names = [j.Name for j in joints]
    sites, site_parents = [], []
    for i, joint in enumerate(joints):
        if not joint.Children:
            offset = np.array(joint.EndSite, dtype=np.float64)
            sites.append(world_pos[:, i] + np.einsum("fab,b->fa", world_rot[:, i], offset))
            site_parents.append(i)
            names.append(f"{joint.Name} End Site")
    positions = np.concatenate((world_pos, np.stack(sites, axis=1)), axis=1) if sites else world_pos
    return WorldPositions(tuple(names), tuple(parents + site_parents), times, positions)


def bvh_loop_period(path: str | Path) -> float:
    """Seconds after which a BVH take, played as a loop, repeats: its frames but the last when the
    last frame's joint rotations repeat the first's (to 0.01 degree; its root may have travelled),
    else all of them (the loop runs from its last frame back to its first as from one to the next)."""
    import bvhio

    container = bvhio.readAsBvh(str(path), loadKeyFrames=False)
    frames, frame_time = int(container.FrameCount), float(container.FrameTime)
    motion = _motion_numbers(Path(path), frames)
    column, worst = 0, 0.0
    for joint, _, _ in container.Root.layout():
        order, angles = "", []
        for channel in joint.Channels:
            if not channel.lower().endswith("position"):
                order += channel[0].upper()
                angles.append(motion[[0, -1], column])
            column += 1
        if order:
            first, last = Rotation.from_euler(order, np.stack(angles, axis=1), degrees=True)
            worst = max(worst, float(np.degrees((first.inv() * last).magnitude())))
    return (frames - 1 if worst <= 0.01 else frames) * frame_time


# --- glTF --------------------------------------------------------------------------------------

_COMPONENTS = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _buffers(doc: pygltflib.GLTF2, path: Path) -> list[bytes]:
    out = []
    for i, buffer in enumerate(doc.buffers):
        if buffer.uri is None:
            out.append(bytes(doc.binary_blob()))
        elif buffer.uri.startswith("data:"):
            out.append(base64.b64decode(buffer.uri.split(",", 1)[1]))
        else:
            out.append((path.parent / buffer.uri).read_bytes())
        assert len(out[i]) >= buffer.byteLength
    return out


def _accessor(doc: pygltflib.GLTF2, buffers: list[bytes], index: int) -> Array:
    """(count, width) float64 values of an accessor (normalized integers mapped to [-1, 1] / [0, 1])."""
    acc = doc.accessors[index]
    assert acc.sparse is None, "sparse accessors are not needed by the oracle's files"
    view = doc.bufferViews[acc.bufferView]
    dtype = np.dtype(_COMPONENTS[acc.componentType])
    width = _WIDTHS[acc.type]
    stride = view.byteStride or dtype.itemsize * width
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    raw = buffers[view.buffer]
    rows = [np.frombuffer(raw, dtype=dtype, count=width, offset=start + k * stride) for k in range(acc.count)]
    values = np.array(rows, dtype=np.float64).reshape(acc.count, width)
    if acc.normalized:
        values = np.maximum(values / np.iinfo(dtype).max, -1.0)
    return values


def _slerp(a: Array, b: Array, u: Array) -> Array:
    """Shortest-path slerp of xyzw quaternions (K, 4) by fractions (K,)."""
    dot = np.sum(a * b, axis=1)
    b = np.where(dot[:, None] < 0, -b, b)
    dot = np.abs(dot)
    angle = np.arccos(np.clip(dot, -1.0, 1.0))
    small = angle < 1e-9
    sin = np.where(small, 1.0, np.sin(angle))
    wa = np.where(small, 1.0 - u, np.sin((1.0 - u) * angle) / sin)
    wb = np.where(small, u, np.sin(u * angle) / sin)
    return wa[:, None] * a + wb[:, None] * b


def sample(interpolation: str, key_times: Array, values: Array, t: Array, rotation: bool) -> Array:
    """A glTF sampler's values at times ``t``: values (K, C), or (K, 3, C) in-tangent, value,
    out-tangent for CUBICSPLINE; held at the first and last key outside them."""
    k = len(key_times)
    if interpolation == "CUBICSPLINE":
        points, in_tangent, out_tangent = values[:, 1], values[:, 0], values[:, 2]
    else:
        points = values
    if k == 1 or interpolation == "STEP":
        i = np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, k - 1)
        out = points[i]
    else:
        i = np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, k - 2)
        dt = key_times[i + 1] - key_times[i]
        s = np.clip((t - key_times[i]) / dt, 0.0, 1.0)
        if interpolation == "LINEAR":
            out = _slerp(points[i], points[i + 1], s) if rotation else points[i] + s[:, None] * (points[i + 1] - points[i])
        else:
            s2, s3 = s * s, s * s * s
            out = (
                (2 * s3 - 3 * s2 + 1)[:, None] * points[i]
                + ((s3 - 2 * s2 + s) * dt)[:, None] * out_tangent[i]
                + (-2 * s3 + 3 * s2)[:, None] * points[i + 1]
                + ((s3 - s2) * dt)[:, None] * in_tangent[i + 1]
            )
    if rotation:
        out = out / np.linalg.norm(out, axis=1, keepdims=True)
    return out


def _trs(t: Array, r: Array, s: Array) -> Array:
    m = np.zeros((len(t), 4, 4))
    m[:, :3, :3] = Rotation.from_quat(r).as_matrix() * s[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


def gltf_document(path: str | Path) -> pygltflib.GLTF2:
    return pygltflib.GLTF2().load(str(path))


def gltf_animation_times(path: str | Path, animation: str | int | None, fps: float) -> Array:
    """``t0 + k / fps`` from the animation's first key to its last (every sampler's keys together)."""
    doc = gltf_document(path)
    buffers = _buffers(doc, Path(path))
    anim = _animation(doc, animation)
    keys = [_accessor(doc, buffers, s.input)[:, 0] for s in anim.samplers]
    t0, t1 = min(k[0] for k in keys), max(k[-1] for k in keys)
    return t0 + np.arange(round((t1 - t0) * fps) + 1) / fps


def gltf_loop_period(path: str | Path, animation: str | int | None) -> float:
    """Seconds after which the animation, played as a loop, repeats: its keyed span when its last
    keys repeat its first (:func:`gltf_keys_close_the_loop`), else that span and one key interval
    more (the loop runs from its last key back to its first as from one key to the next)."""
    doc = gltf_document(path)
    keys = [_accessor(doc, _buffers(doc, Path(path)), s.input)[:, 0] for s in _animation(doc, animation).samplers]
    span = max(k[-1] for k in keys) - min(k[0] for k in keys)
    return float(span if gltf_keys_close_the_loop(path, animation) else span + np.median(np.concatenate([np.diff(k) for k in keys])))


def gltf_keys_close_the_loop(path: str | Path, animation: str | int | None) -> bool:
    """Whether every channel's last key repeats its first (a rotation up to its sign, to 1e-6)."""
    doc = gltf_document(path)
    buffers = _buffers(doc, Path(path))
    anim = _animation(doc, animation)
    for channel in anim.channels:
        sampler = anim.samplers[channel.sampler]
        values = _accessor(doc, buffers, sampler.output)
        if sampler.interpolation == "CUBICSPLINE":
            values = values.reshape(-1, 3, values.shape[-1])[:, 1]
        apart = np.abs(values[-1] - values[0]).max()
        if channel.target.path == "rotation":
            apart = min(apart, np.abs(values[-1] + values[0]).max())
        if apart > 1e-6 * max(1.0, float(np.abs(values[0]).max())):
            return False
    return True


def _animation(doc: pygltflib.GLTF2, animation: str | int | None) -> pygltflib.Animation:
    animations = doc.animations
    if isinstance(animation, int):
        return animations[animation]
    if animation is None:
        assert len(animations) == 1, "name the animation"
        return animations[0]
    return next(a for a in animations if a.name == animation)


def gltf_world_positions(
    path: str | Path, times: Array, animation: str | int | None = None, rest: bool = False, period: float | None = None
) -> WorldPositions:
    """World positions of every node of the default scene at ``times`` (s), animated by ``animation``
    (name or index; the only one when None), or at rest (the nodes' own transforms) with ``rest``.
    Nodes are named as in the file (``node_<i>`` if unnamed). With ``period`` (s), the animation
    loops: times wrap onto one period from its first key, and a channel whose last key falls short
    of the first one period on runs from its last key back to its first over that gap (a take
    keyed 0.042..2.0 s looping every 2 s is not held still for the last 1/24 s)."""
    doc, times, parents, world = _gltf_world(Path(path), np.asarray(times, dtype=np.float64), animation, rest, period)
    order = sorted(world)
    nodes = doc.nodes
    names = tuple(nodes[n].name or f"node_{n}" for n in order)
    return WorldPositions(
        names,
        tuple(order.index(parents[n]) if parents[n] in world else -1 for n in order),
        times,
        np.stack([world[n][:, :3, 3] for n in order], axis=1),
        tuple(order),
    )


def gltf_world_matrices(
    path: str | Path, times: Array, animation: str | int | None = None, period: float | None = None
) -> dict[int, Array]:
    """(F, 4, 4) world matrix of every node of the default scene, by node index, at ``times`` (s),
    as :func:`gltf_world_positions` composes them."""
    return _gltf_world(Path(path), np.asarray(times, dtype=np.float64), animation, False, period)[3]


def _gltf_world(
    path: Path, times: Array, animation: str | int | None, rest: bool, period: float | None
) -> tuple[pygltflib.GLTF2, Array, list[int], dict[int, Array]]:
    """The document, the times sampled (wrapped onto the period), each node's parent (-1 for none)
    and each scene node's world matrices (F, 4, 4)."""
    doc = gltf_document(path)
    buffers = _buffers(doc, path)
    anim = pygltflib.Animation() if rest else _animation(doc, animation)
    if period is not None:
        first = min((float(_accessor(doc, buffers, s.input)[0, 0]) for s in anim.samplers), default=0.0)
        times = first + np.mod(times - first, period)
    nodes = doc.nodes
    frames = len(times)
    trs = []
    for node in nodes:
        trs.append(
            [
                np.tile(np.array(node.translation or [0.0, 0.0, 0.0], dtype=np.float64), (frames, 1)),
                np.tile(np.array(node.rotation or [0.0, 0.0, 0.0, 1.0], dtype=np.float64), (frames, 1)),
                np.tile(np.array(node.scale or [1.0, 1.0, 1.0], dtype=np.float64), (frames, 1)),
            ]
        )
    for channel in anim.channels:
        sampler = anim.samplers[channel.sampler]
        key_times = _accessor(doc, buffers, sampler.input)[:, 0]
        values = _accessor(doc, buffers, sampler.output)
        path_name = channel.target.path
        if path_name == "weights":
            continue
        if sampler.interpolation == "CUBICSPLINE":
            values = values.reshape(len(key_times), 3, -1)
        elif period is not None and key_times[-1] < key_times[0] + period - 1e-6:
            key_times, values = np.append(key_times, key_times[0] + period), np.concatenate([values, values[:1]])
        slot = ("translation", "rotation", "scale").index(path_name)
        trs[channel.target.node][slot] = sample(sampler.interpolation or "LINEAR", key_times, values, times, path_name == "rotation")

    parents = [-1] * len(nodes)
    for i, node in enumerate(nodes):
        for child in node.children or []:
            parents[child] = i
    world: dict[int, Array] = {}
    scene = doc.scenes[doc.scene or 0]
    stack = list(scene.nodes)
    while stack:
        n = stack.pop()
        node = nodes[n]
        if node.matrix is not None:
            local = np.broadcast_to(np.array(node.matrix, dtype=np.float64).reshape(4, 4).T, (frames, 4, 4))
        else:
            local = _trs(*trs[n])
        world[n] = local if parents[n] < 0 else world[parents[n]] @ local
        stack.extend(node.children or [])
    return doc, times, parents, world


def skin_joint_names(path: str | Path, skin: int = 0) -> tuple[str, ...]:
    """Names of a skin's joints (an empty tuple for a file without skins)."""
    doc = gltf_document(path)
    skins = doc.skins
    if not skins:
        return ()
    return tuple(doc.nodes[j].name or f"node_{j}" for j in skins[skin].joints)


def world_positions(path: str | Path, times: Array | None = None, animation: str | int | None = None, fps: float = 30.0) -> WorldPositions:
    """Either reader by the file's suffix: a BVH at its frames (or ``times``), a glTF animation at
    ``times`` (default: its keys' span at ``fps``)."""
    path = Path(path)
    if path.suffix.lower() == ".bvh":
        return bvh_world_positions(path, times)
    return gltf_world_positions(path, gltf_animation_times(path, animation, fps) if times is None else times, animation)
