"""GLB writer: a clip as a complete, validator-clean glTF 2.0 character.

Two shapes of output:

- without an asset: the skeleton as a node hierarchy (rest TRS), a skin, and a small skinned mesh
  of one octahedral bone per parent→child segment (each vertex weighted wholly to the parent joint,
  so the mesh shows the skeleton in any viewer), plus one LINEAR animation;
- with the :class:`~gaitwalk.io.gltf.GltfAsset` the clip was read from: the original character
  (meshes, materials, textures, skins, nodes) with its animations replaced by the new one. The
  reader folded non-joint ancestors and scale into the joints; the writer solves each joint node's
  local translation and rotation back in its original parent space, keeping the node's own scale.
  The binary buffer is rebuilt from what the character still uses, so the old animations' bytes
  are gone. Two defects common in exported files that the validator reports are repaired: skinned
  mesh nodes move to the scene root without local transforms (glTF ignores both, but engines do
  not agree on it), and vertex weights that do not sum to one are renormalized.

The output is deterministic (no timestamps, stable order) and written atomically.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

from gaitwalk import __version__
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Array, Clip
from gaitwalk.io.atomic import write_bytes_atomic
from gaitwalk.io.errors import InputError
from gaitwalk.io.gltf import (
    COMPONENT_TYPES,
    STATIC_TOLERANCE,
    GltfAsset,
    nearest_rotation,
    node_hierarchy,
    node_trs,
    read_accessor,
    resolve_uri,
    trs_matrix,
    view_bytes,
)

_FLOAT, _UNSIGNED_BYTE, _UNSIGNED_SHORT = 5126, 5121, 5123
_ARRAY_BUFFER = 34962
# Extensions that keep mesh data where a plain rebuild of the buffer would lose it.
_UNSUPPORTED_EXTENSIONS = ("KHR_draco_mesh_compression", "EXT_meshopt_compression", "EXT_mesh_gpu_instancing")
_BONE_COLOUR = {"baseColorFactor": [0.8, 0.75, 0.7, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.7}
_IMAGE_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp", ".ktx2": "image/ktx2"}


def write_glb(
    clip: Clip, path: str | Path, *, asset: GltfAsset | None = None, animation_name: str = "walk", in_place: bool = False
) -> None:
    """Write ``clip`` to the GLB file ``path`` (atomically); see :func:`glb_bytes`."""
    write_bytes_atomic(path, glb_bytes(clip, asset=asset, animation_name=animation_name, in_place=in_place))


def glb_bytes(clip: Clip, *, asset: GltfAsset | None = None, animation_name: str = "walk", in_place: bool = False) -> bytes:
    """The GLB file of ``clip``: on its own skeleton, or re-targeting the character of ``asset``.

    ``asset`` must be what :func:`gaitwalk.io.gltf.read_gltf` returned for the character, and the
    clip must animate the same joints (names). ``in_place`` removes the horizontal travel of the
    topmost travelling joint (its vertical bob stays), as many engines want.
    """
    if in_place:
        clip = without_travel(clip)
    binary = _Binary()
    doc = _skeleton_document(clip, binary, animation_name) if asset is None else _character_document(clip, asset, binary, animation_name)
    return _glb(doc, bytes(binary.data))


class _Binary:
    """The binary chunk being assembled, and the bufferViews and accessors that point into it."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def view(self, data: bytes, **fields: Any) -> int:
        # Every view starts 4-byte aligned, so every accessor in it is aligned to its components.
        self.data += b"\0" * (-len(self.data) % 4)
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": len(data), **fields})
        self.data += data
        return len(self.views) - 1

    def accessor(self, values: np.ndarray, kind: str, *, component: int = _FLOAT, bounds: bool = False, **view_fields: Any) -> int:
        arr = np.ascontiguousarray(values, dtype=COMPONENT_TYPES[component]).reshape(len(values), -1)
        acc: dict[str, Any] = {
            "bufferView": self.view(arr.tobytes(), **view_fields),
            "componentType": component,
            "count": len(arr),
            "type": kind,
        }
        if bounds:
            acc["min"] = arr.min(axis=0).tolist()
            acc["max"] = arr.max(axis=0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _glb(doc: dict[str, Any], binary: bytes) -> bytes:
    doc["buffers"] = [{"byteLength": len(binary)}]
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join(
        (
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(text), b"JSON"),
            text,
            struct.pack("<I4s", len(binary), b"BIN\0"),
            binary,
        )
    )


def _asset_info() -> dict[str, str]:
    return {"version": "2.0", "generator": f"gaitwalk {__version__}"}


def _moving_joints(clip: Clip) -> list[int]:
    """Joints that get a translation channel: the root and every joint whose offset is animated."""
    skeleton = clip.skeleton
    if clip.joint_translations is None:
        return [0]
    size = float(np.ptp(skeleton.rest_pose()[1], axis=0).max()) or 1.0
    deviation = np.abs(clip.joint_translations - skeleton.rest_offsets).max(axis=(0, 2))
    return [0] + [j for j in range(1, skeleton.num_joints) if deviation[j] > STATIC_TOLERANCE * size]


def _animation(binary: _Binary, name: str, clip: Clip, nodes: list[int], rotations: Array, translations: Array) -> dict[str, Any]:
    """One LINEAR animation: rotation channels for all joints, translation for the moving ones."""
    times = binary.accessor(clip.times, "SCALAR", bounds=True)
    moving = set(_moving_joints(clip))
    samplers: list[dict[str, Any]] = []
    channels: list[dict[str, Any]] = []
    for j, node in enumerate(nodes):
        outputs = [("translation", translations[:, j], "VEC3")] if j in moving else []
        outputs.append(("rotation", quat.normalize(rotations[:, j]), "VEC4"))
        for path, values, kind in outputs:
            channels.append({"sampler": len(samplers), "target": {"node": node, "path": path}})
            samplers.append({"input": times, "interpolation": "LINEAR", "output": binary.accessor(values, kind)})
    return {"name": name, "channels": channels, "samplers": samplers}


def without_travel(clip: Clip) -> Clip:
    """``clip`` with the world horizontal (XZ) travel of its topmost travelling joint held at frame 0.

    Held in world space, so a travelling pelvis under a tilted static root stays put too (holding
    its local X and Z would let its bob leak into the ground plane through the tilt)."""
    skeleton = clip.skeleton
    rot, pos = clip.world()
    size = float(np.ptp(skeleton.rest_pose()[1], axis=0).max()) or 1.0
    travel = np.ptp(pos[..., [0, 2]], axis=0).max(axis=-1)
    k = next((j for j in range(skeleton.num_joints) if travel[j] > STATIC_TOLERANCE * size), None)
    if k is None:
        return clip
    shift = pos[:, k] - pos[0, k]
    shift[:, 1] = 0.0
    trans = clip.local_translations()
    p = skeleton.parents[k]
    # The shift is in world space; a non-root joint's translation is in its parent's frame.
    trans[:, k] -= shift if p < 0 else quat.rotate(quat.inv(rot[:, p]), shift)
    keep_all = k > 0 or clip.joint_translations is not None
    return Clip(skeleton, clip.fps, clip.rotations, trans[:, 0], trans if keep_all else None)


# --- a skeleton of our own ------------------------------------------------------------------


def _octahedron(a: Array, b: Array) -> Array:
    """(8, 3, 3) outward-wound triangles of a thin octahedral bone from point ``a`` to ``b``."""
    length = float(np.linalg.norm(b - a))
    d = (b - a) / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    middle = a + 0.2 * length * d
    width = 0.1 * length
    ring = [middle + width * e1, middle + width * e2, middle - width * e1, middle - width * e2]
    triangles = []
    for k in range(4):
        r0, r1 = ring[k], ring[(k + 1) % 4]
        for tip in (a, b):
            tri = np.array([tip, r0, r1])
            normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
            # Wind each face counter-clockwise seen from outside (its normal away from the axis).
            if np.dot(normal, tri.mean(axis=0) - middle) < 0:
                tri = tri[[0, 2, 1]]
            triangles.append(tri)
    return np.array(triangles)


def _bone_mesh(clip: Clip) -> tuple[Array, Array, np.ndarray]:
    """Flat-shaded bone geometry in the bind (rest) pose: positions, normals (V, 3), joints (V,)."""
    skeleton = clip.skeleton
    _, rest_pos = skeleton.rest_pose()
    size = float(np.ptp(rest_pos, axis=0).max())
    segments = [(int(p), j) for j, p in enumerate(skeleton.parents) if p >= 0 and np.linalg.norm(rest_pos[j] - rest_pos[p]) > 1e-6 * size]
    triangles, owners = [], []
    for p, j in segments:
        triangles.append(_octahedron(rest_pos[p], rest_pos[j]))
        owners.append(p)
    if not segments:
        # A lone joint (or only coincident ones): an upright marker so the mesh is not empty.
        triangles.append(_octahedron(rest_pos[0], rest_pos[0] + [0.0, max(size, 0.1), 0.0]))
        owners.append(0)
    tris = np.concatenate(triangles)
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    return tris.reshape(-1, 3), np.repeat(normals, 3, axis=0), np.repeat(owners, 24)


def _skeleton_document(clip: Clip, binary: _Binary, animation_name: str) -> dict[str, Any]:
    skeleton = clip.skeleton
    count = skeleton.num_joints
    nodes: list[dict[str, Any]] = []
    for j in range(count):
        node: dict[str, Any] = {
            "name": skeleton.names[j],
            "translation": skeleton.rest_offsets[j].tolist(),
            "rotation": skeleton.rest_rotations[j].tolist(),
        }
        if skeleton.children(j):
            node["children"] = skeleton.children(j)
        nodes.append(node)
    roots = [j for j in range(count) if skeleton.parents[j] < 0]

    positions, normals, owners = _bone_mesh(clip)
    joints = np.zeros((len(owners), 4), dtype=np.int64)
    joints[:, 0] = owners
    weights = np.zeros((len(owners), 4))
    weights[:, 0] = 1.0
    joint_type = _UNSIGNED_BYTE if count <= 256 else _UNSIGNED_SHORT
    attributes = {
        "POSITION": binary.accessor(positions, "VEC3", bounds=True, target=_ARRAY_BUFFER),
        "NORMAL": binary.accessor(normals, "VEC3", target=_ARRAY_BUFFER),
        "JOINTS_0": binary.accessor(joints, "VEC4", component=joint_type, target=_ARRAY_BUFFER),
        "WEIGHTS_0": binary.accessor(weights, "VEC4", target=_ARRAY_BUFFER),
    }
    # Inverse bind matrices: the inverse of each joint's rest world transform, column-major.
    rest_rot, rest_pos = skeleton.rest_pose()
    inverse = np.zeros((count, 4, 4))
    inverse[:, :3, :3] = np.swapaxes(quat.to_matrix(rest_rot), -1, -2)
    inverse[:, :3, 3] = -(inverse[:, :3, :3] @ rest_pos[..., None])[..., 0]
    inverse[:, 3, 3] = 1.0
    skin: dict[str, Any] = {
        "inverseBindMatrices": binary.accessor(np.swapaxes(inverse, -1, -2).reshape(count, 16), "MAT4"),
        "joints": list(range(count)),
    }
    if len(roots) == 1:
        skin["skeleton"] = roots[0]
    nodes.append({"name": "bones", "mesh": 0, "skin": 0})

    animation = _animation(binary, animation_name, clip, list(range(count)), clip.rotations, clip.local_translations())
    return {
        "asset": _asset_info(),
        "scene": 0,
        "scenes": [{"nodes": [*roots, count]}],
        "nodes": nodes,
        "meshes": [{"name": "bones", "primitives": [{"attributes": attributes, "material": 0}]}],
        "materials": [{"name": "bone", "pbrMetallicRoughness": _BONE_COLOUR}],
        "skins": [skin],
        "animations": [animation],
        "accessors": binary.accessors,
        "bufferViews": binary.views,
    }


# --- the original character with a new animation ---------------------------------------------


def _decompose(m: Array) -> tuple[Array, Array, Array]:
    """Translation, xyzw rotation and per-axis scale of a 4x4 local matrix (no shear assumed)."""
    q = nearest_rotation(m[:3, :3])[0]
    return m[:3, 3].copy(), q, np.diag(quat.to_matrix(q).T @ m[:3, :3]).copy()


def _joint_locals(clip: Clip, asset: GltfAsset, doc: dict[str, Any]) -> tuple[Array, Array]:
    """Node-local rotations (F, J, 4) and translations (F, J, 3) of the joint nodes for ``clip``.

    Nodes between and above the joints keep their rest transforms and each joint node its rest
    scale; translation and rotation are solved so the joint's world position is the clip's and its
    world rotation is the clip's up to that scale (exact for uniform scale).
    """
    file = asset.source
    parents, order = node_hierarchy(asset.document, file)
    t, r, s, matrices = node_trs(asset.document, file)
    rest_local = trs_matrix(t, r, s)
    joint_of = {n: j for j, n in enumerate(asset.joint_nodes)}
    for n, m in matrices.items():
        rest_local[n] = m
        if n in joint_of:
            # An animated node may not have a matrix: give the joint node the same transform as TRS.
            t[n], r[n], s[n] = _decompose(m)
            node = doc["nodes"][n]
            del node["matrix"]
            node.update(translation=t[n].tolist(), rotation=r[n].tolist(), scale=s[n].tolist())
    world_rot, world_pos = clip.world()
    frames = clip.num_frames
    local_rot = np.empty_like(world_rot)
    local_pos = np.empty_like(world_pos)
    needed = set(asset.joint_nodes)
    for n in asset.joint_nodes:
        while parents[n] >= 0:
            n = int(parents[n])
            needed.add(n)
    world: dict[int, Array] = {}
    for n in (int(i) for i in order if i in needed):
        parent = world[int(parents[n])] if parents[n] >= 0 else np.broadcast_to(np.eye(4), (frames, 4, 4))
        if n not in joint_of:
            world[n] = parent @ rest_local[n]
            continue
        j = joint_of[n]
        inverse = np.linalg.inv(parent)
        local_pos[:, j] = (inverse[:, :3, :3] @ world_pos[:, j, :, None])[..., 0] + inverse[:, :3, 3]
        local_rot[:, j] = quat.mul(quat.inv(nearest_rotation(parent[:, :3, :3])[0]), world_rot[:, j])
        world[n] = parent @ trs_matrix(local_pos[:, j], local_rot[:, j], np.broadcast_to(s[n], (frames, 3)))
    return local_rot, local_pos


def _skinned_meshes_to_root(doc: dict[str, Any], parents: np.ndarray) -> None:
    """Move skinned mesh nodes to their scene's root and clear their (ignored) local transforms."""
    for n, node in enumerate(doc["nodes"]):
        if "skin" not in node:
            continue
        for key in ("translation", "rotation", "scale", "matrix"):
            node.pop(key, None)
        if parents[n] < 0:
            continue
        doc["nodes"][parents[n]]["children"].remove(n)
        if not doc["nodes"][parents[n]]["children"]:
            del doc["nodes"][parents[n]]["children"]
        root = n
        while parents[root] >= 0:
            root = int(parents[root])
        for scene in doc.get("scenes", []):
            if root in scene.get("nodes", []):
                scene["nodes"].append(n)


class _Copier:
    """Copies the accessors, buffer views and images the character still uses into a new buffer."""

    def __init__(self, asset: GltfAsset, doc: dict[str, Any], binary: _Binary) -> None:
        self.asset, self.doc, self.binary = asset, doc, binary
        self.views: dict[int, int] = {}
        self.accessors: dict[int, int] = {}

    def view(self, old: int) -> int:
        if old not in self.views:
            data, _ = view_bytes(self.asset.document, self.asset.buffers, old, self.asset.source, f"/bufferViews/{old}")
            fields = {k: v for k, v in self.doc["bufferViews"][old].items() if k not in ("buffer", "byteOffset", "byteLength")}
            self.views[old] = self.binary.view(bytes(data), **fields)
        return self.views[old]

    def accessor(self, old: int) -> int:
        if old not in self.accessors:
            acc = json.loads(json.dumps(self.doc["accessors"][old]))
            if "bufferView" in acc:
                acc["bufferView"] = self.view(acc["bufferView"])
            for part in ("indices", "values"):
                if part in acc.get("sparse", {}):
                    acc["sparse"][part]["bufferView"] = self.view(acc["sparse"][part]["bufferView"])
            self.binary.accessors.append(acc)
            self.accessors[old] = len(self.binary.accessors) - 1
        return self.accessors[old]

    def weights(self, primitive: dict[str, Any]) -> None:
        """Remap the primitive's WEIGHTS_n, renormalized to sum to one where they do not."""
        keys = sorted(k for k in primitive["attributes"] if k.startswith("WEIGHTS_"))
        if not keys:
            return
        sets = [read_accessor(self.asset.document, self.asset.buffers, primitive["attributes"][k], self.asset.source) for k in keys]
        total = sum(w.sum(axis=1) for w in sets)
        if np.all((np.abs(total - 1.0) <= 1e-6) | (total == 0)):
            for k in keys:
                primitive["attributes"][k] = self.accessor(primitive["attributes"][k])
            return
        scale = np.where(total > 0, 1.0 / np.where(total > 0, total, 1.0), 0.0)[:, None]
        for k, w in zip(keys, sets, strict=True):
            primitive["attributes"][k] = self.binary.accessor(w * scale, "VEC4", target=_ARRAY_BUFFER)

    def image(self, image: dict[str, Any], where: str) -> None:
        if "bufferView" in image:
            image["bufferView"] = self.view(image["bufferView"])
            return
        uri = image.get("uri", "")
        if uri.startswith("data:"):
            return
        # A GLB stands alone: embed images that lay beside a .gltf.
        mime = _IMAGE_TYPES.get(Path(uri.split("?")[0]).suffix.lower())
        if mime is None:
            raise InputError(self.asset.source, where, f"cannot embed image {uri!r}: unknown image type")
        image["bufferView"] = self.binary.view(resolve_uri(self.asset.source, uri, where))
        image["mimeType"] = mime
        del image["uri"]


def _character_document(clip: Clip, asset: GltfAsset, binary: _Binary, animation_name: str) -> dict[str, Any]:
    if clip.skeleton.names != asset.clip.skeleton.names:
        raise InputError(asset.source, None, "the clip's joints are not the character's: retarget the clip to this skeleton first")
    import pygltflib  # only a character's own document needs it (see gltf.load_document)

    doc: dict[str, Any] = pygltflib.delete_empty_keys(json.loads(asset.document.to_json()))
    used = [e for e in doc.get("extensionsUsed", []) if e in _UNSUPPORTED_EXTENSIONS]
    if used:
        raise InputError(asset.source, "/extensionsUsed", f"re-exporting files that use {used} is not supported")
    parents, _ = node_hierarchy(asset.document, asset.source)
    local_rot, local_pos = _joint_locals(clip, asset, doc)
    _skinned_meshes_to_root(doc, parents)

    copier = _Copier(asset, doc, binary)
    for mesh in doc.get("meshes", []):
        for primitive in mesh["primitives"]:
            copier.weights(primitive)
            for key, old in primitive["attributes"].items():
                if not key.startswith("WEIGHTS_"):
                    primitive["attributes"][key] = copier.accessor(old)
            if "indices" in primitive:
                primitive["indices"] = copier.accessor(primitive["indices"])
            for target in primitive.get("targets", []):
                for key, old in target.items():
                    target[key] = copier.accessor(old)
    for skin in doc.get("skins", []):
        if "inverseBindMatrices" in skin:
            skin["inverseBindMatrices"] = copier.accessor(skin["inverseBindMatrices"])
    for i, image in enumerate(doc.get("images", [])):
        copier.image(image, f"/images/{i}")

    doc["asset"] = {**doc.get("asset", {}), **_asset_info()}
    doc["animations"] = [_animation(binary, animation_name, clip, list(asset.joint_nodes), local_rot, local_pos)]
    doc["accessors"] = binary.accessors
    doc["bufferViews"] = binary.views
    return doc
