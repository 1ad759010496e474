"""glTF reader and GLB writer, against hand-computed matrices, an independent sampler of the real
files' accessors, the Khronos validator and three.js's GLTFLoader."""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation, Slerp

from gaitwalk import __version__
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Clip, Skeleton
from gaitwalk.io.errors import InputError
from gaitwalk.io.gltf import list_animations, read_accessor, read_gltf, read_gltf_phases
from gaitwalk.io.gltf_write import glb_bytes, write_glb
from nodetools import three_sample, validate

REAL = {
    "CesiumMan.glb": None,
    "RobotExpressive.glb": "Walking",
    "bandai1_walk_normal_001_blender_skeleton_only.glb": None,
}


def real_file(shared_data: Path, name: str) -> Path:
    """``../shared/data/gltf/<name>`` (from conftest's ``shared_data`` fixture), or skip."""
    path = shared_data / "gltf" / name
    if not path.is_file():
        pytest.skip(f"{path} not available")
    return path


# --- a handwritten character: a rotated, scaled frame above a 4-joint chain ------------------

KEY_TIMES = np.array([0.0, 0.5, 1.0])
HIPS_T = np.array([[0.0, 2.0, 0.0], [0.0, 2.2, 1.0], [0.0, 2.0, 2.0]])
HIPS_YAW = np.radians([0.0, 40.0, 80.0])
KNEE_PITCH = np.radians([0.0, 60.0, 30.0])
KNEE_S = np.array([1.0, 1.5, 1.0])
# CUBICSPLINE tangents (per second); the middle key's in- and out-tangents differ on purpose.
HIPS_T_IN = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 1.5], [0.0, 0.0, 2.0]])
HIPS_T_OUT = np.array([[0.0, 0.4, 2.0], [0.0, -0.5, 2.5], [0.0, 0.0, 0.0]])
KNEE_S_IN = np.array([0.0, 0.0, -1.0])
KNEE_S_OUT = np.array([1.0, 0.0, 0.0])

FRAME_T, FRAME_R, FRAME_S = np.array([1.0, 0.0, 0.0]), Rotation.from_euler("x", 90, degrees=True), 0.5
NODE3_T, NODE3_R = np.array([0.0, -1.0, 0.2]), Rotation.from_euler("z", 10, degrees=True)
TOE_T = np.array([0.0, 0.0, 0.3])


def yaw(a: np.ndarray) -> np.ndarray:
    return Rotation.from_euler("y", np.reshape(a, (-1, 1))).as_quat().reshape((*np.shape(a), 4))


def pitch(a: np.ndarray) -> np.ndarray:
    return Rotation.from_euler("x", np.reshape(a, (-1, 1))).as_quat().reshape((*np.shape(a), 4))


class Builder:
    """Accessors appended to one buffer of a pygltflib document."""

    def __init__(self) -> None:
        self.doc = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0"))
        self.blob = bytearray()

    def accessor(self, values: np.ndarray, kind: str, component: int = pygltflib.FLOAT, **extra: object) -> int:
        data = np.ascontiguousarray(values, dtype={pygltflib.FLOAT: "<f4", pygltflib.UNSIGNED_INT: "<u4"}[component])
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.doc.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=data.nbytes))
        self.blob += data.tobytes()
        acc = pygltflib.Accessor(bufferView=len(self.doc.bufferViews) - 1, componentType=component, count=len(data), type=kind, **extra)
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def save(self, path: Path) -> Path:
        """Save as .glb, or as .gltf with the buffer in a data: URI."""
        if path.suffix == ".glb":
            self.doc.buffers = [pygltflib.Buffer(byteLength=len(self.blob))]
            self.doc.set_binary_blob(bytes(self.blob))
            self.doc.save_binary(str(path))
        else:
            uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(self.blob)).decode()
            self.doc.buffers = [pygltflib.Buffer(byteLength=len(self.blob), uri=uri)]
            self.doc.save_json(str(path))
        return path


def chain_builder(interpolations: tuple[str, ...] = ("LINEAR", "STEP", "CUBICSPLINE"), skin: bool = False) -> Builder:
    """Nodes: 0 frame (rotated 90° about X, scaled 0.5) > 1 hips > 2 knee (animated scale) > 3 (unnamed) > 4 toe.

    One animation per interpolation, named after it in lower case.
    """
    b = Builder()
    q = FRAME_R.as_quat().tolist()
    b.doc.nodes = [
        pygltflib.Node(name="frame", translation=FRAME_T.tolist(), rotation=q, scale=[FRAME_S] * 3, children=[1]),
        pygltflib.Node(name="hips", translation=[0.0, 2.0, 0.0], children=[2]),
        pygltflib.Node(name="knee", translation=[0.0, -1.0, 0.0], children=[3]),
        pygltflib.Node(translation=NODE3_T.tolist(), rotation=NODE3_R.as_quat().tolist(), children=[4]),
        pygltflib.Node(name="toe", translation=TOE_T.tolist()),
    ]
    b.doc.scenes = [pygltflib.Scene(nodes=[0])]
    b.doc.scene = 0
    if skin:
        # Children listed before parents: the reader must still order parents first.
        b.doc.skins = [pygltflib.Skin(joints=[4, 3, 2, 1])]
    times = b.accessor(KEY_TIMES, "SCALAR", min=[0.0], max=[1.0])
    for interpolation in interpolations:
        outputs = {
            (1, "translation"): (HIPS_T, HIPS_T_IN, HIPS_T_OUT, "VEC3"),
            (1, "rotation"): (yaw(HIPS_YAW), np.zeros((3, 4)), np.zeros((3, 4)), "VEC4"),
            (2, "rotation"): (pitch(KNEE_PITCH), np.zeros((3, 4)), np.zeros((3, 4)), "VEC4"),
            (2, "scale"): (KNEE_S[:, None] * [1, 1, 1], KNEE_S_IN[:, None] * [1, 1, 1], KNEE_S_OUT[:, None] * [1, 1, 1], "VEC3"),
        }
        samplers: list[pygltflib.AnimationSampler] = []
        channels: list[pygltflib.AnimationChannel] = []
        for (node, path), (values, tin, tout, kind) in outputs.items():
            data = np.stack([tin, values, tout], axis=1).reshape(-1, values.shape[1]) if interpolation == "CUBICSPLINE" else values
            channels.append(
                pygltflib.AnimationChannel(sampler=len(samplers), target=pygltflib.AnimationChannelTarget(node=node, path=path))
            )
            samplers.append(pygltflib.AnimationSampler(input=times, output=b.accessor(data, kind), interpolation=interpolation))
        b.doc.animations.append(pygltflib.Animation(name=interpolation.lower(), channels=channels, samplers=samplers))
    return b


def hand_local(interpolation: str, t: float) -> dict[str, np.ndarray]:
    """The animated local values at time t, by the formulas of the glTF spec (Appendix C)."""
    k = min(int(np.searchsorted(KEY_TIMES, t, side="right")) - 1, 1)
    dt = KEY_TIMES[k + 1] - KEY_TIMES[k]
    u = (t - KEY_TIMES[k]) / dt
    if interpolation == "STEP":
        k = int(np.searchsorted(KEY_TIMES, t, side="right")) - 1
        return {"hips_t": HIPS_T[k], "hips_q": yaw(HIPS_YAW[k]), "knee_q": pitch(KNEE_PITCH[k]), "knee_s": KNEE_S[k]}
    if interpolation == "LINEAR":
        # Rotations about one fixed axis slerp linearly in angle.
        return {
            "hips_t": (1 - u) * HIPS_T[k] + u * HIPS_T[k + 1],
            "hips_q": yaw((1 - u) * HIPS_YAW[k] + u * HIPS_YAW[k + 1]),
            "knee_q": pitch((1 - u) * KNEE_PITCH[k] + u * KNEE_PITCH[k + 1]),
            "knee_s": (1 - u) * KNEE_S[k] + u * KNEE_S[k + 1],
        }
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2

    def hermite(v: np.ndarray, tin: np.ndarray, tout: np.ndarray) -> np.ndarray:
        return h00 * v[k] + h10 * dt * tout[k] + h01 * v[k + 1] + h11 * dt * tin[k + 1]

    def unit(q: np.ndarray) -> np.ndarray:
        return q / np.linalg.norm(q)

    # With zero tangents a quaternion spline is the normalized blend of its two keys.
    return {
        "hips_t": hermite(HIPS_T, HIPS_T_IN, HIPS_T_OUT),
        "hips_q": unit(h00 * yaw(HIPS_YAW[k]) + h01 * yaw(HIPS_YAW[k + 1])),
        "knee_q": unit(h00 * pitch(KNEE_PITCH[k]) + h01 * pitch(KNEE_PITCH[k + 1])),
        "knee_s": hermite(KNEE_S, KNEE_S_IN, KNEE_S_OUT),
    }


def matrix(t: np.ndarray, r: Rotation, s: float | np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = r.as_matrix() * s
    m[:3, 3] = t
    return m


def hand_world(interpolation: str, t: float, frame_scale: float | np.ndarray = FRAME_S) -> list[np.ndarray]:
    """World matrices of hips, knee, node 3 and toe at time t: the product of the node TRS chain."""
    v = hand_local(interpolation, t)
    frame = matrix(FRAME_T, FRAME_R, frame_scale)
    hips = frame @ matrix(v["hips_t"], Rotation.from_quat(v["hips_q"]), 1.0)
    knee = hips @ matrix(np.array([0.0, -1.0, 0.0]), Rotation.from_quat(v["knee_q"]), float(v["knee_s"]))
    node3 = knee @ matrix(NODE3_T, NODE3_R, 1.0)
    return [hips, knee, node3, node3 @ matrix(TOE_T, Rotation.identity(), 1.0)]


@pytest.mark.parametrize("interpolation", ["LINEAR", "STEP", "CUBICSPLINE"])
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_chain_fk_matches_hand_computed_world_matrices(tmp_path: Path, interpolation: str, suffix: str) -> None:
    path = chain_builder().save(tmp_path / f"chain{suffix}")
    asset = read_gltf(path, animation=interpolation.lower(), fps=8.0)
    clip = asset.clip
    assert clip.skeleton.names == ("hips", "knee", "node_3", "toe")
    assert list(clip.skeleton.parents) == [-1, 0, 1, 2]
    assert asset.joint_nodes == (1, 2, 3, 4)
    assert clip.num_frames == 9
    # The knee's animated scale stretches the offsets below it, so they are per-frame data.
    assert clip.joint_translations is not None
    world_rot, world_pos = clip.world()
    for f, t in enumerate(clip.times):
        assert t == pytest.approx(f / 8.0)
        for j, m in enumerate(hand_world(interpolation, t)):
            # The file stores float32 keys; the hand values use the exact ones.
            np.testing.assert_allclose(world_pos[f, j], m[:3, 3], rtol=0, atol=1e-6, err_msg=f"{interpolation} t={t} joint {j}")
            scale = np.cbrt(np.linalg.det(m[:3, :3]))
            np.testing.assert_allclose(Rotation.from_quat(world_rot[f, j]).as_matrix(), m[:3, :3] / scale, rtol=0, atol=1e-6)


def test_skin_joints_are_ordered_parents_first(tmp_path: Path) -> None:
    path = chain_builder(("LINEAR",), skin=True).save(tmp_path / "skinned.glb")
    asset = read_gltf(path)
    assert asset.skin == 0
    assert asset.joint_nodes == (1, 2, 3, 4)
    _, pos = asset.clip.world()
    np.testing.assert_allclose(pos[15, 3], hand_world("LINEAR", 0.5)[3][:3, 3], rtol=0, atol=1e-6)


def test_non_uniform_scale_keeps_positions_and_says_so(tmp_path: Path) -> None:
    b = chain_builder(("LINEAR",))
    b.doc.nodes[0].scale = [0.5, 1.0, 2.0]
    asset = read_gltf(b.save(tmp_path / "squashed.glb"), fps=4.0)
    assert len(asset.notes) == 1 and "non-uniform scale" in asset.notes[0]
    _, pos = asset.clip.world()
    for f, t in enumerate(asset.clip.times):
        expected = [m[:3, 3] for m in hand_world("LINEAR", t, np.array([0.5, 1.0, 2.0]))]
        np.testing.assert_allclose(pos[f], expected, rtol=0, atol=1e-6)
    assert read_gltf(chain_builder(("LINEAR",)).save(tmp_path / "uniform.glb")).notes == ()


def test_skeleton_without_skin_links_animated_nodes_and_skips_meshes(tmp_path: Path) -> None:
    b = chain_builder(("LINEAR",))
    anim = b.doc.animations[0]
    # Animate hips and node 3 only: the knee between them must still be a joint.
    for ch in anim.channels:
        if ch.target.node == 2:
            ch.target.node = 3
    anim.channels = [ch for ch in anim.channels if ch.target.path != "scale"]
    b.doc.nodes[4].children = [5]
    b.doc.nodes.append(pygltflib.Node(name="toe_mesh", mesh=0))
    b.doc.meshes = [pygltflib.Mesh(primitives=[])]
    asset = read_gltf(b.save(tmp_path / "linked.glb"))
    assert asset.skin is None
    assert asset.joint_nodes == (1, 2, 3, 4)
    assert asset.clip.joint_translations is None  # no animated offsets and no animated scale


def test_size_limits_are_checked_before_reading(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import gaitwalk.io.gltf as gltf

    path = chain_builder(("LINEAR",)).save(tmp_path / "chain.gltf")
    monkeypatch.setattr(gltf, "MAX_DATA_URI_BYTES", 100)
    with pytest.raises(InputError, match="/buffers/0: data URI holds more than 100 bytes"):
        read_gltf(path)
    monkeypatch.setattr(gltf, "MAX_FILE_BYTES", 100)
    with pytest.raises(InputError, match="the limit is 100 bytes"):
        read_gltf(path)


def test_animations_by_name_and_index_and_ambiguity(tmp_path: Path) -> None:
    path = chain_builder().save(tmp_path / "chain.glb")
    infos = list_animations(path)
    assert [(i.name, i.index, i.channels) for i in infos] == [("linear", 0, 4), ("step", 1, 4), ("cubicspline", 2, 4)]
    for info in infos:
        by_name = read_gltf(path, animation=info.name)
        by_index = read_gltf(path, animation=info.index)
        np.testing.assert_array_equal(by_name.clip.rotations, by_index.clip.rotations)
        assert by_name.animations == (("linear", 0, 1.0), ("step", 1, 1.0), ("cubicspline", 2, 1.0))
    linear, step = read_gltf(path, animation=0).clip, read_gltf(path, animation=1).clip
    assert not np.allclose(linear.rotations, step.rotations)
    with pytest.raises(InputError) as err:
        read_gltf(path)
    assert "/animations" in str(err.value)
    assert all(repr(name) in str(err.value) for name in ("linear", "step", "cubicspline"))
    with pytest.raises(InputError, match="no animation 'walk'"):
        read_gltf(path, animation="walk")
    with pytest.raises(InputError, match="no animation 3"):
        read_gltf(path, animation=3)


def test_external_buffer_beside_the_asset(tmp_path: Path) -> None:
    b = chain_builder(("STEP",))
    (tmp_path / "chain.bin").write_bytes(bytes(b.blob))
    b.doc.buffers = [pygltflib.Buffer(byteLength=len(b.blob), uri="chain.bin")]
    b.doc.save_json(str(tmp_path / "chain.gltf"))
    clip = read_gltf(tmp_path / "chain.gltf").clip
    _, pos = clip.world()
    np.testing.assert_allclose(pos[-1, 3], hand_world("STEP", 1.0)[3][:3, 3], rtol=0, atol=1e-6)


def test_accessor_stride_normalized_and_sparse(tmp_path: Path) -> None:
    b = Builder()
    # Interleaved: 3 elements of (SHORT VEC4 normalized rotation, 8 bytes) padded to a 12-byte stride.
    shorts = np.array([[0, 0, 0, 32767], [32767, 0, 0, 0], [-32767, 0, 0, 0]], dtype="<i2")
    raw = b"".join(row.tobytes() + b"\xff" * 4 for row in shorts)
    b.blob += raw
    b.doc.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=0, byteLength=len(raw), byteStride=12))
    b.doc.accessors.append(pygltflib.Accessor(bufferView=0, componentType=pygltflib.SHORT, normalized=True, count=3, type="VEC4"))
    # Sparse: zeros with element 1 replaced.
    indices = b.accessor(np.array([1]), "SCALAR", pygltflib.UNSIGNED_INT)  # only its buffer view is used below
    values = b.accessor(np.array([[1.0, 2.0, 3.0]]), "VEC3")
    sparse = pygltflib.Sparse(
        count=1,
        indices=pygltflib.AccessorSparseIndices(bufferView=b.doc.accessors[indices].bufferView, componentType=pygltflib.UNSIGNED_INT),
        values=pygltflib.AccessorSparseValues(bufferView=b.doc.accessors[values].bufferView),
    )
    b.doc.accessors.append(pygltflib.Accessor(componentType=pygltflib.FLOAT, count=3, type="VEC3", sparse=sparse))
    b.doc.buffers = [pygltflib.Buffer(byteLength=len(b.blob))]
    blobs = (bytes(b.blob),)
    np.testing.assert_allclose(read_accessor(b.doc, blobs, 0, tmp_path), [[0, 0, 0, 1], [1, 0, 0, 0], [-1, 0, 0, 0]])
    np.testing.assert_array_equal(read_accessor(b.doc, blobs, 3, tmp_path), [[0, 0, 0], [1, 2, 3], [0, 0, 0]])


# --- bad input ------------------------------------------------------------------------------


def test_no_animation(tmp_path: Path) -> None:
    b = chain_builder(())
    with pytest.raises(InputError, match=r"/animations: the file has no animations"):
        read_gltf(b.save(tmp_path / "still.glb"))


def test_out_of_bounds_accessor(tmp_path: Path) -> None:
    b = chain_builder(("LINEAR",))
    b.doc.accessors[3].count = 10**9  # an output accessor claims far more data than its view
    with pytest.raises(InputError, match=r"/accessors/3: 1000000000 elements"):
        read_gltf(b.save(tmp_path / "big.glb"))


def test_bad_component_type(tmp_path: Path) -> None:
    b = chain_builder(("LINEAR",))
    b.doc.accessors[0].componentType = 5130
    with pytest.raises(InputError, match=r"/accessors/0/componentType"):
        read_gltf(b.save(tmp_path / "bad.glb"))


@pytest.mark.parametrize(
    ("uri", "problem"),
    [
        ("../outside.bin", "outside the asset's folder"),
        ("sub/../../outside.bin", "outside the asset's folder"),
        ("/etc/hostname", "absolute paths"),
        ("http://example.com/chain.bin", "only data: URIs"),
        ("https://example.com/chain.bin", "only data: URIs"),
        ("file:///etc/hostname", "only data: URIs"),
    ],
)
def test_refused_buffer_uris(tmp_path: Path, uri: str, problem: str) -> None:
    b = chain_builder(("LINEAR",))
    (tmp_path / "outside.bin").write_bytes(bytes(b.blob))
    folder = tmp_path / "asset"
    folder.mkdir()
    b.doc.buffers = [pygltflib.Buffer(byteLength=len(b.blob), uri=uri)]
    b.doc.save_json(str(folder / "chain.gltf"))
    with pytest.raises(InputError, match="/buffers/0: refusing") as err:
        read_gltf(folder / "chain.gltf")
    assert problem in str(err.value)


def test_malformed_containers(tmp_path: Path) -> None:
    good = chain_builder(("LINEAR",)).save(tmp_path / "good.glb").read_bytes()
    (tmp_path / "cut.glb").write_bytes(good[: len(good) // 2])
    with pytest.raises(InputError, match=r"cut\.glb"):
        read_gltf(tmp_path / "cut.glb")
    (tmp_path / "bad.gltf").write_text('{"asset": {"version": "2.0"},\n "nodes": [}')
    with pytest.raises(InputError, match="line 2: invalid JSON"):
        read_gltf(tmp_path / "bad.gltf")
    (tmp_path / "old.gltf").write_text(json.dumps({"asset": {"version": "1.0"}}))
    with pytest.raises(InputError, match="/asset/version"):
        read_gltf(tmp_path / "old.gltf")
    with pytest.raises(InputError, match="no such file"):
        read_gltf(tmp_path / "missing.glb")


# --- the real files, against an independent evaluation of their JSON and accessors -----------


def oracle_world(doc: pygltflib.GLTF2, animation: int, nodes: tuple[int, ...], times: np.ndarray) -> np.ndarray:
    """World matrices (T, len(nodes), 4, 4) of ``nodes`` at ``times``, sampled straight from the file."""
    blob = doc.binary_blob()

    def floats(i: int) -> np.ndarray:
        acc = doc.accessors[i]
        view = doc.bufferViews[acc.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
        assert acc.componentType == pygltflib.FLOAT and acc.sparse is None
        stride = view.byteStride or 4 * width
        start = view.byteOffset + acc.byteOffset
        return np.array([np.frombuffer(blob, "<f4", width, start + k * stride) for k in range(acc.count)], dtype=np.float64)

    anim = doc.animations[animation]
    local = {}
    for n, node in enumerate(doc.nodes):
        if node.matrix is not None:
            local[n] = np.broadcast_to(np.array(node.matrix).reshape(4, 4).T, (len(times), 4, 4))
            continue
        trs = {
            "translation": np.tile(node.translation or [0.0, 0.0, 0.0], (len(times), 1)),
            "rotation": Rotation.from_quat(np.tile(node.rotation or [0.0, 0.0, 0.0, 1.0], (len(times), 1))),
            "scale": np.tile(node.scale or [1.0, 1.0, 1.0], (len(times), 1)),
        }
        for ch in anim.channels:
            if ch.target.node != n or ch.target.path == "weights":
                continue
            sampler = anim.samplers[ch.sampler]
            keys, values = floats(sampler.input)[:, 0], floats(sampler.output)
            assert sampler.interpolation in ("LINEAR", "STEP")
            if sampler.interpolation == "STEP" or len(keys) == 1:
                value = values[np.clip(np.searchsorted(keys, times, side="right") - 1, 0, len(keys) - 1)]
                trs[ch.target.path] = Rotation.from_quat(value) if ch.target.path == "rotation" else value
            elif ch.target.path == "rotation":
                trs["rotation"] = Slerp(keys, Rotation.from_quat(values))(np.clip(times, keys[0], keys[-1]))
            else:
                trs[ch.target.path] = np.stack([np.interp(times, keys, values[:, c]) for c in range(3)], axis=1)
        m = np.zeros((len(times), 4, 4))
        m[:, :3, :3] = trs["rotation"].as_matrix() * trs["scale"][:, None, :]
        m[:, :3, 3] = trs["translation"]
        m[:, 3, 3] = 1.0
        local[n] = m
    parent = {c: p for p, node in enumerate(doc.nodes) for c in node.children or []}

    def world(n: int) -> np.ndarray:
        return world(parent[n]) @ local[n] if n in parent else local[n]

    return np.stack([world(n) for n in nodes], axis=1)


def body_size(positions: np.ndarray) -> float:
    return float(np.ptp(positions.reshape(-1, 3), axis=0).max())


@pytest.mark.parametrize("name", list(REAL))
def test_real_file_fk_matches_independent_evaluation(shared_data: Path, name: str) -> None:
    path = real_file(shared_data, name)
    asset = read_gltf(path, animation=REAL[name])
    doc = pygltflib.GLTF2().load(str(path))
    index = next(i for n, i, _ in asset.animations if n == (REAL[name] or n))
    clip = asset.clip
    assert clip.skeleton.names == tuple(doc.nodes[n].name for n in asset.joint_nodes)
    if doc.skins:
        assert set(asset.joint_nodes) == set(doc.skins[asset.skin].joints)
    anim = doc.animations[index]
    t0 = min(doc.accessors[s.input].min[0] for s in anim.samplers)
    frames = np.array([0, 1, clip.num_frames // 3, clip.num_frames // 2, clip.num_frames - 2])
    expected = oracle_world(doc, index, asset.joint_nodes, t0 + frames / clip.fps)
    world_rot, world_pos = clip.world()
    size = body_size(expected[..., :3, 3])
    error = np.abs(world_pos[frames] - expected[..., :3, 3]).max()
    assert error <= 1e-5 * size, f"{name}: FK off by {error} (body size {size})"
    linear = expected[..., :3, :3] / np.cbrt(np.linalg.det(expected[..., :3, :3]))[..., None, None]
    angle = (Rotation.from_matrix(linear.reshape(-1, 3, 3)).inv() * Rotation.from_quat(world_rot[frames].reshape(-1, 4))).magnitude()
    assert angle.max() < 1e-4


def test_a_take_read_at_sub_frame_offsets_is_the_take_at_those_times(shared_data: Path) -> None:
    """RobotExpressive's walk is keyed at 24 fps; read at 30 fps it is sampled at other phases of its
    keys the later the offset. Every offset read has as many frames as the plain read, each the
    file's pose at ``first key + offset + frame / fps`` (held at the last key past it); an offset
    outside one frame is refused."""
    path = real_file(shared_data, "RobotExpressive.glb")
    plain = read_gltf(path, animation="Walking")
    offsets = (0.0, 1.0 / 240.0, 7.0 / 240.0)
    phases = read_gltf_phases(path, animation="Walking", offsets=offsets)
    doc = pygltflib.GLTF2().load(str(path))
    index = next(i for n, i, _ in plain.animations if n == "Walking")
    t0 = min(doc.accessors[s.input].min[0] for s in doc.animations[index].samplers)
    frames = np.arange(plain.clip.num_frames)
    size = body_size(plain.clip.world()[1])
    for offset, asset in zip(offsets, phases, strict=True):
        assert asset.clip.num_frames == plain.clip.num_frames and asset.clip.fps == 30.0
        expected = oracle_world(doc, index, asset.joint_nodes, t0 + offset + frames / 30.0)[..., :3, 3]
        assert np.abs(asset.clip.world()[1] - expected).max() <= 1e-5 * size
    np.testing.assert_array_equal(phases[0].clip.rotations, plain.clip.rotations)
    assert np.abs(phases[2].clip.world()[1] - plain.clip.world()[1]).max() > 0.01 * size  # a different phase
    for bad in (-0.001, 1.0 / 30.0):
        with pytest.raises(ValueError, match="offset"):
            read_gltf(path, animation="Walking", offset=bad)


# The shared takes' key rates, and whether their keys close a loop no whole number of 30 fps frames long.
KEY_RATES = {
    "CesiumMan.glb": (24.0, False),
    "RobotExpressive.glb": (24.0, True),
    "bandai1_walk_normal_001_blender_skeleton_only.glb": (30.0, False),
}


@pytest.mark.parametrize("name", list(REAL))
def test_a_take_read_at_its_keys_is_its_keys(shared_data: Path, name: str) -> None:
    """fps=None reads a take at its keys' own rate, one frame a key, each the file's pose at that
    key (pygltflib, the float32 key times); loop_at_keys does so only for a loop (its last keys
    repeat its first, tests/independent.py) whose span is no whole number of 30 fps frames
    (RobotExpressive's walk, 23/24 s: 28.75), and read_clip does that by default. A take read at
    30 fps is not keyed; an offset needs a rate."""
    import independent as I
    from gaitwalk.io.clips import read_clip

    path = real_file(shared_data, name)
    rate, loops_off = KEY_RATES[name]
    asset = read_gltf(path, animation=REAL[name], fps=None)
    doc = pygltflib.GLTF2().load(str(path))
    index = next(i for n, i, _ in asset.animations if n == (REAL[name] or n))
    keys = np.unique(np.concatenate([I._accessor(doc, I._buffers(doc, path), s.input)[:, 0] for s in doc.animations[index].samplers]))
    assert asset.keyed and asset.clip.fps == rate and asset.clip.num_frames == len(keys)
    expected = oracle_world(doc, index, asset.joint_nodes, keys)[..., :3, 3]
    size = body_size(expected)
    assert np.abs(asset.clip.world()[1] - expected).max() <= 1e-5 * size
    assert I.gltf_keys_close_the_loop(path, REAL[name]) == loops_off
    looped = read_gltf(path, animation=REAL[name], loop_at_keys=True)
    loaded = read_clip(path, animation=REAL[name])
    assert (looped.keyed, looped.clip.fps) == (loops_off, rate if loops_off else 30.0)
    assert (loaded.keyed, loaded.clip.fps) == (looped.keyed, looped.clip.fps)
    assert not read_gltf(path, animation=REAL[name]).keyed
    with pytest.raises(ValueError, match="offset"):
        read_gltf(path, animation=REAL[name], fps=None, offset=0.01)


def test_keyed_takes_are_the_file_between_its_keys(shared_data: Path) -> None:
    """A take read at its keys, resampled at 30 fps at 8 phases of a frame (a reference walk's
    phases of a keyed take: quality.keyed_takes), is the file at those times (pygltflib): a
    glTF's LINEAR keys are slerped and lerped between, as it is resampled."""
    from gaitwalk.gaitlib.quality import keyed_takes

    path = real_file(shared_data, "RobotExpressive.glb")
    asset = read_gltf(path, animation="Walking", fps=None)
    doc = pygltflib.GLTF2().load(str(path))
    index = next(i for n, i, _ in asset.animations if n == "Walking")
    t0 = min(doc.accessors[s.input].min[0] for s in doc.animations[index].samplers)
    takes = keyed_takes(asset.clip, 8)
    assert len({take.num_frames for take in takes}) == 1 and all(take.fps == 30.0 for take in takes)
    size = body_size(asset.clip.world()[1])
    for k, take in enumerate(takes):
        expected = oracle_world(doc, index, asset.joint_nodes, t0 + (k / 8.0 + np.arange(take.num_frames)) / 30.0)[..., :3, 3]
        assert np.abs(take.world()[1] - expected).max() <= 1e-5 * size


def test_robot_walking_is_one_of_many(shared_data: Path) -> None:
    path = real_file(shared_data, "RobotExpressive.glb")
    infos = list_animations(path)
    assert len(infos) == 14
    walking = next(i for i in infos if i.name == "Walking")
    clip = read_gltf(path, animation=walking.index).clip
    assert clip.duration == pytest.approx(walking.duration, abs=0.5 / 30)
    with pytest.raises(InputError, match="'Walking' \\(index 10"):
        read_gltf(path)


# --- writer ---------------------------------------------------------------------------------


def chain_clip(tmp_path: Path) -> Clip:
    return read_gltf(chain_builder(("CUBICSPLINE",)).save(tmp_path / "chain.glb"), fps=30.0).clip


def assert_same_motion(a: Clip, b: Clip, size: float) -> None:
    assert b.skeleton.names == a.skeleton.names
    assert b.num_frames == a.num_frames
    error = np.abs(b.world()[1] - a.world()[1]).max()
    assert error <= 2e-6 * size, f"world positions differ by {error} (size {size})"


def new_motion(clip: Clip) -> Clip:
    """A different animation on the same skeleton: played backwards, the root lifted a little."""
    lift = np.array([0.0, 0.01 * body_size(clip.world()[1]), 0.0])
    jt = None
    if clip.joint_translations is not None:
        jt = clip.joint_translations[::-1].copy()
        jt[:, 0] += lift
    return Clip(clip.skeleton, clip.fps, clip.rotations[::-1], clip.root_translation[::-1] + lift, jt)


def test_skeleton_glb_round_trip_and_validator(tmp_path: Path) -> None:
    clip = chain_clip(tmp_path)
    out = tmp_path / "out.glb"
    write_glb(clip, out, animation_name="walk")
    back = read_gltf(out)
    assert back.animations == (("walk", 0, pytest.approx(clip.duration)),)
    assert_same_motion(clip, back.clip, body_size(clip.world()[1]))
    doc = back.document
    assert doc.asset.generator == f"gaitwalk {__version__}"
    assert len(doc.skins) == 1 and len(doc.meshes) == 1
    # The skinned mesh node sits at the scene root; its inverse bind matrices undo the rest pose.
    mesh_node = next(i for i, n in enumerate(doc.nodes) if n.skin is not None)
    assert mesh_node in doc.scenes[0].nodes
    ibm = read_accessor(doc, back.buffers, doc.skins[0].inverseBindMatrices, out).reshape(-1, 4, 4).transpose(0, 2, 1)
    rest_rot, rest_pos = clip.skeleton.rest_pose()
    bind = np.zeros_like(ibm)
    bind[:, :3, :3] = Rotation.from_quat(rest_rot).as_matrix()
    bind[:, :3, 3] = rest_pos
    bind[:, 3, 3] = 1
    np.testing.assert_allclose(ibm @ bind, np.broadcast_to(np.eye(4), ibm.shape), atol=1e-5)
    report = validate(out)["issues"]
    assert (report["numErrors"], report["numWarnings"], report["numInfos"]) == (0, 0, 0), report["messages"]
    assert glb_bytes(clip) == out.read_bytes()  # deterministic


def walker(helper_root: bool) -> Clip:
    """Hips walking 2 m along +Z with a 5 cm bob and a sway, a leg below; optionally under a static helper root."""
    frames = 31
    phase = np.linspace(0.0, 4 * np.pi, frames)
    hips = np.stack([0.03 * np.sin(phase / 2), 1.0 + 0.05 * np.cos(phase), np.linspace(0.0, 2.0, frames)], axis=1)
    names, parents, offsets = ["hips", "leg"], [-1, 0], [[0.0, 1.0, 0.0], [0.1, -0.9, 0.0]]
    if helper_root:
        names, parents, offsets = ["helper", *names], [-1, 0, 1], [[0.0, 0.0, 0.0], *offsets]
    skeleton = Skeleton(tuple(names), np.array(parents), np.array(offsets), quat.identity((len(names),)))
    rotations = np.broadcast_to(quat.about_y(0.3 * np.sin(phase))[:, None], (frames, len(names), 4))
    if not helper_root:
        return Clip(skeleton, 30.0, rotations, hips)
    jt = np.broadcast_to(skeleton.rest_offsets, (frames, 3, 3)).copy()
    jt[:, 0] = 0.0
    # The helper root is turned a quarter turn, so the hips' offset is in a rotated frame.
    rotations = rotations.copy()
    rotations[:, 0] = quat.about_y(np.pi / 2)
    jt[:, 1] = quat.rotate(quat.inv(rotations[:, 0]), hips)
    return Clip(skeleton, 30.0, rotations, jt[:, 0], jt)


@pytest.mark.parametrize("helper_root", [False, True])
def test_in_place_removes_travel_and_keeps_bob(tmp_path: Path, helper_root: bool) -> None:
    clip = walker(helper_root)
    hips = clip.skeleton.index("hips")
    before = clip.world()[1]
    assert np.ptp(before[:, hips, 2]) == pytest.approx(2.0)
    after = read_gltf(_write(clip, tmp_path / "inplace.glb", in_place=True)).clip.world()[1]
    np.testing.assert_allclose(after[:, hips, [0, 2]], np.broadcast_to(before[0, hips, [0, 2]], (clip.num_frames, 2)), atol=1e-6)
    np.testing.assert_allclose(after[:, hips, 1], before[:, hips, 1], atol=1e-6)
    # The body below the hips moves with them: the leg keeps its place relative to them.
    np.testing.assert_allclose(after[:, hips:] - after[:, hips : hips + 1], before[:, hips:] - before[:, hips : hips + 1], atol=1e-6)


def _write(clip: Clip, path: Path, **options: Any) -> Path:
    write_glb(clip, path, **options)
    return path


@pytest.mark.parametrize("name", list(REAL))
def test_real_file_skeleton_export_round_trip(tmp_path: Path, shared_data: Path, name: str) -> None:
    clip = read_gltf(real_file(shared_data, name), animation=REAL[name]).clip
    back = read_gltf(_write(clip, tmp_path / "skeleton.glb")).clip
    assert_same_motion(clip, back, body_size(clip.world()[1]))


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RobotExpressive.glb"])
def test_character_re_export(tmp_path: Path, shared_data: Path, name: str) -> None:
    source = real_file(shared_data, name)
    asset = read_gltf(source, animation=REAL[name])
    clip = new_motion(asset.clip)
    out = _write(clip, tmp_path / "character.glb", asset=asset, animation_name="new_walk")
    back = read_gltf(out)
    # Same character (meshes, skins, joints), one animation: the new one, in the original node spaces.
    assert back.animations[0][0] == "new_walk" and len(back.animations) == 1
    assert back.joint_nodes == asset.joint_nodes
    assert [m.name for m in back.document.meshes] == [m.name for m in asset.document.meshes]
    assert len(back.document.images) == len(asset.document.images)
    for n in asset.joint_nodes:
        assert back.document.nodes[n].scale == asset.document.nodes[n].scale  # scale preserved
    assert_same_motion(clip, back.clip, body_size(clip.world()[1]))
    # No dead bytes: every byte of the buffer belongs to a buffer view (up to alignment padding).
    views = back.document.bufferViews
    assert sum(v.byteLength for v in views) >= len(back.buffers[0]) - 3 * len(views)
    assert glb_bytes(clip, asset=asset, animation_name="new_walk") == out.read_bytes()  # deterministic
    report = validate(out)["issues"]
    assert (report["numErrors"], report["numWarnings"]) == (0, 0), [m for m in report["messages"] if m["severity"] < 2]


@pytest.mark.parametrize(("name", "joint"), [("CesiumMan.glb", "leg_joint_L_5"), ("RobotExpressive.glb", "LowerLeg.R"), (None, "toe")])
def test_three_js_plays_what_we_wrote(tmp_path: Path, request: pytest.FixtureRequest, name: str | None, joint: str) -> None:
    if name is None:
        clip, asset = chain_clip(tmp_path), None
    else:
        asset = read_gltf(real_file(request.getfixturevalue("shared_data"), name), animation=REAL[name])
        clip = new_motion(asset.clip)
    out = _write(clip, tmp_path / "three.glb", asset=asset)
    j = clip.skeleton.index(joint)
    node = j if asset is None else asset.joint_nodes[j]
    frames = [1, clip.num_frames // 2, clip.num_frames - 2]
    result = three_sample(out, node, "walk", [f / clip.fps for f in frames])
    assert result["animations"][0]["duration"] == pytest.approx(clip.duration, abs=1e-6)
    ours = clip.world()[1][frames, j]
    np.testing.assert_allclose(result["positions"], ours, atol=1e-4)
