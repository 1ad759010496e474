"""glTF 2.0 reader (.glb and .gltf): one animation of a character as a :class:`Clip`.

What it reads:

- buffers from the GLB binary chunk, ``data:`` URIs, or files inside the asset's own folder (never an
  absolute path, a path escaping the folder, or a network URI);
- accessors of every component type and element type, with ``byteStride``, ``normalized`` and
  ``sparse``, bounds-checked against their buffer view and buffer before anything is allocated;
- the skeleton: the joints of a skin (or, without skins, the animated nodes' hierarchy), in
  parents-before-children order, named after their nodes;
- one animation (LINEAR, STEP or CUBICSPLINE samplers) read at its own keys when they are evenly
  spaced (``fps=None``), else (or at a rate the caller names) resampled at a fixed frame rate.

Our data model has no scale and no non-joint nodes, so the reader evaluates the glTF scene's world
matrices and takes each joint's world rotation (the rotation part of its world matrix) and world
position: world-space FK of the returned clip reproduces the glTF scene exactly, with the transforms
of non-joint ancestors (a Z-up rotation, a 0.01 root scale) folded into the root joint and uniform
scale folded into the joints' offsets. Non-uniform scale cannot be represented: positions stay exact,
rotations become the nearest rotation, and :attr:`GltfAsset.notes` says so.

Every problem with the file raises :class:`InputError` with a JSON pointer (``/accessors/7``).
"""

from __future__ import annotations

import base64
import json
import struct
import urllib.parse
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Clip, Skeleton, local_from_world
from gaitwalk.io.clips import DEFAULT_GLTF_FPS
from gaitwalk.io.errors import InputError
from gaitwalk.io.files import read_limited

if TYPE_CHECKING:
    import pygltflib

Array = NDArray[np.float64]

MAX_FILE_BYTES = 512 * 2**20
MAX_DATA_URI_BYTES = 256 * 2**20
# Resampled frames x joints: the reader holds a 4x4 world matrix for each (640 MB at this limit),
# so key times far apart (a corrupt time accessor) are refused before anything is allocated.
MAX_FRAME_JOINTS = 5_000_000

COMPONENT_TYPES: dict[int, np.dtype] = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
# Element types: (rows, columns); columns > 1 are matrices, stored column by column.
ELEMENT_TYPES: dict[str, tuple[int, int]] = {
    "SCALAR": (1, 1),
    "VEC2": (2, 1),
    "VEC3": (3, 1),
    "VEC4": (4, 1),
    "MAT2": (2, 2),
    "MAT3": (3, 3),
    "MAT4": (4, 4),
}
_OBJECT_ARRAYS = (
    "accessors", "animations", "buffers", "bufferViews", "cameras", "images", "materials", "meshes", "nodes", "samplers", "scenes",
    "skins", "textures",
)  # fmt: skip
_PATH_WIDTH = {"translation": 3, "rotation": 4, "scale": 3}
_INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
# Relative to the skeleton's size: translations that move less than this are not "animated".
STATIC_TOLERANCE = 1e-6
# Keys are evenly spaced when each lies within this share of a frame of the grid (float32 key
# times drift by about 1e-6 s over a few seconds, 3e-5 of a 30 fps frame).
KEY_GRID_TOLERANCE = 1e-3
# A channel's last value repeats its first (a loop's) within this share of its size.
LOOP_TOLERANCE = 1e-5


@dataclass(frozen=True)
class AnimationInfo:
    """One animation of a file: its (unique) name, index, number of channels and duration in seconds."""

    name: str
    index: int
    channels: int
    duration: float


@dataclass(frozen=True, eq=False)
class GltfAsset:
    """A glTF character and one of its animations read as a clip.

    clip: the chosen animation on the skeleton. animations: (name, index, duration) of every
    animation in the file. source: the file read. animation: the chosen animation's name. notes:
    what could not be represented exactly, and how the animation was chosen when nobody named it.
    The remaining fields are for :func:`gaitwalk.io.gltf_write.write_glb` to re-export the
    character: the parsed document, its buffers' bytes, the glTF node of each joint, and the skin
    the skeleton came from (None when it came from the animated nodes). keyed: the clip's frames
    are the animation's own keys (read at :func:`key_rate`), so between them it is what the keys
    interpolate (local rotations slerped, translations lerped, for LINEAR samplers exactly).
    """

    clip: Clip
    animations: tuple[tuple[str, int, float], ...]
    source: Path
    document: pygltflib.GLTF2
    buffers: tuple[bytes, ...]
    joint_nodes: tuple[int, ...]
    skin: int | None
    animation: str = ""
    notes: tuple[str, ...] = ()
    keyed: bool = False


def read_gltf(
    path: str | Path,
    *,
    animation: str | int | None = None,
    fps: float | None = DEFAULT_GLTF_FPS,
    offset: float = 0.0,
    loop_at_keys: bool = False,
) -> GltfAsset:
    """Read ``path`` (.glb or .gltf) and its animation ``animation`` (name or index) sampled at ``fps``.

    fps None: at the animation's own keys when they are evenly spaced (the take's frames, nothing
    interpolated away: :func:`key_rate`), else at :data:`DEFAULT_GLTF_FPS` (a note says so).
    loop_at_keys: a loop (its last keys repeat its first) whose keyed span is not a whole number of
    frames at ``fps`` is read at its own keys instead, when they are evenly spaced: at ``fps`` its
    last sample would fall past its last key and hold it, and its period (RobotExpressive's walk:
    23/24 s, 28.75 frames at 30 fps) would be no whole number of frames to tile it by. With
    ``animation=None`` the file's only animation, or of several the only one whose name holds
    "walk" (any case); otherwise the InputError lists them. offset: see :func:`read_gltf_phases`.
    :attr:`GltfAsset.keyed` says whether the frames are the keys.
    """
    return read_gltf_phases(path, animation=animation, fps=fps, offsets=(offset,), loop_at_keys=loop_at_keys)[0]


def read_gltf_phases(
    path: str | Path,
    *,
    animation: str | int | None = None,
    fps: float | None = DEFAULT_GLTF_FPS,
    offsets: Sequence[float] = (0.0,),
    loop_at_keys: bool = False,
) -> tuple[GltfAsset, ...]:
    """:func:`read_gltf` once per offset, the file parsed once: offset is how many seconds (0 to a
    frame) the samples fall after the animation's first key, frame for frame as many as without
    one (the take at another sub-frame phase). An offset needs the rate named (``fps``, and no
    ``loop_at_keys``)."""
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: must be a positive number, got {fps!r}")
    for offset in offsets:
        if (fps is None or loop_at_keys) and offset != 0.0:
            raise ValueError(f"offset: a frame's length needs the rate named (fps, without loop_at_keys), got offset {offset!r}")
        if not (np.isfinite(offset) and 0.0 <= offset < (np.inf if fps is None else 1.0 / fps)):
            raise ValueError(f"offset: must be at least 0 and less than a frame (1/fps s), got {offset!r}")
    path = Path(path)
    doc, buffers = load_document(path)
    # The checks below name what they find wrong; this is the net for malformed values the
    # checks do not foresee (a string where a number belongs...), so no traceback escapes.
    try:
        rate = None if fps is None else float(fps)
        return _read(path, doc, buffers, animation, rate, [float(offset) for offset in offsets], loop_at_keys)
    except InputError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, ArithmeticError) as e:
        raise InputError(path, None, f"malformed glTF ({type(e).__name__}: {e})") from e


def list_animations(path: str | Path) -> tuple[AnimationInfo, ...]:
    """The animations of ``path`` without choosing one (for listing them to a user)."""
    path = Path(path)
    doc, buffers = load_document(path)
    return _animation_infos(doc, buffers, path)


# --- file, buffers, accessors ---------------------------------------------------------------


def load_document(path: Path) -> tuple[pygltflib.GLTF2, tuple[bytes, ...]]:
    """Parse ``path`` and load every buffer's bytes (checked against its ``byteLength``)."""
    if not path.is_file():
        raise InputError(path, None, "no such file")
    data = read_limited(path, MAX_FILE_BYTES)
    text, glb_bin = _split_glb(path, data) if data[:4] == b"glTF" else (data, None)
    try:
        raw = json.loads(text.decode("utf-8-sig"))
    except UnicodeDecodeError as e:
        raise InputError(path, None, f"JSON is not UTF-8 ({e})") from e
    except json.JSONDecodeError as e:
        raise InputError(path, f"line {e.lineno}", f"invalid JSON: {e.msg}") from e
    if not isinstance(raw, dict):
        raise InputError(path, "/", "a glTF document must be a JSON object")
    asset = raw.get("asset")
    if not isinstance(asset, dict):
        raise InputError(path, "/asset", "missing or not an object (it names the glTF version)")
    version = str(asset.get("version", ""))
    if not version.startswith("2."):
        raise InputError(path, "/asset/version", f"only glTF 2.x is supported, got {version!r}")
    # pygltflib keeps a null or scalar where an array of objects belongs, and the code below iterates them.
    for key in _OBJECT_ARRAYS:
        items = raw.get(key, [])
        if not isinstance(items, list):
            raise InputError(path, f"/{key}", f"must be an array, got {type(items).__name__}")
        bad = next((i for i, item in enumerate(items) if not isinstance(item, dict)), None)
        if bad is not None:
            raise InputError(path, f"/{key}/{bad}", f"must be an object, got {type(items[bad]).__name__}")
    # Imported here: pygltflib takes longer to import than writing a walk, which does not need it.
    import pygltflib

    try:
        doc = pygltflib.GLTF2.from_json(json.dumps(raw), infer_missing=True)
    except Exception as e:  # pygltflib raises whatever its decoder meets; all of it is bad input here
        raise InputError(path, _decode_failure(raw), f"malformed glTF ({type(e).__name__}: {e})") from e
    buffers = []
    for i, buf in enumerate(doc.buffers):
        where = f"/buffers/{i}"
        if buf.uri is None:
            if glb_bin is None or i != 0:
                raise InputError(path, where, "buffer has no uri and there is no GLB binary chunk")
            blob = glb_bin
        else:
            blob = resolve_uri(path, buf.uri, where)
        length = buf.byteLength
        if not isinstance(length, int) or length < 0 or length > len(blob):
            raise InputError(path, where, f"byteLength {length} but {len(blob)} bytes of data")
        buffers.append(blob)
    return doc, tuple(buffers)


def _decode_failure(raw: dict[str, object]) -> str | None:
    """The JSON pointer of the value pygltflib cannot decode (``/accessors/0/count``), found by
    decoding the top-level arrays' items and then their keys one at a time; None if not found."""

    import pygltflib

    def fails(key: str, value: object) -> bool:
        try:
            pygltflib.GLTF2.from_json(json.dumps({key: value}), infer_missing=True)
        except Exception:
            return True
        return False

    for key, value in raw.items():
        if not fails(key, value):
            continue
        if not isinstance(value, list):
            return f"/{key}"
        for i, item in enumerate(value):
            if fails(key, [item]):
                field = next((k for k in item if fails(key, [{k: item[k]}])), None) if isinstance(item, dict) else None
                return f"/{key}/{i}" + (f"/{field}" if field is not None else "")
        return f"/{key}"
    return None


def _split_glb(path: Path, data: bytes) -> tuple[bytes, bytes | None]:
    """The JSON chunk and the optional BIN chunk of a GLB container."""
    if len(data) < 20:
        raise InputError(path, None, "GLB file is truncated (shorter than its 20-byte header)")
    _, version, length = struct.unpack_from("<4sII", data)
    if version != 2:
        raise InputError(path, None, f"GLB container version {version}, only 2 is supported")
    if length > len(data):
        raise InputError(path, None, f"GLB header says {length} bytes but the file has {len(data)}")
    chunks: list[tuple[bytes, bytes]] = []
    offset = 12
    while offset + 8 <= length:
        size, kind = struct.unpack_from("<I4s", data, offset)
        if offset + 8 + size > length:
            raise InputError(path, f"byte {offset}", f"GLB chunk of {size} bytes runs past the end of the file")
        chunks.append((kind, data[offset + 8 : offset + 8 + size]))
        offset += 8 + size
    if not chunks or chunks[0][0] != b"JSON":
        raise InputError(path, None, "GLB file does not start with a JSON chunk")
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == b"BIN\x00" else None
    return chunks[0][1], binary


def gltf_dependencies(path: Path) -> list[str]:
    """The files a glTF/GLB's buffers and images name by relative URI (decoded, relative to its
    folder), for sending the asset elsewhere whole; [] for a file that does not parse (reading it
    says why)."""
    try:
        data = read_limited(path, MAX_FILE_BYTES)
        text = _split_glb(path, data)[0] if data[:4] == b"glTF" else data
        raw = json.loads(text.decode("utf-8-sig"))
    except (InputError, OSError, UnicodeDecodeError, json.JSONDecodeError):
        return []
    lists = [raw.get(key) for key in ("buffers", "images")] if isinstance(raw, dict) else []
    items = [item for found in lists if isinstance(found, list) for item in found]
    uris = [item["uri"] for item in items if isinstance(item, dict) and isinstance(item.get("uri"), str)]
    parts = [urllib.parse.urlsplit(uri) for uri in uris if not uri.startswith("data:")]
    return [urllib.parse.unquote(part.path) for part in parts if not part.scheme and not part.netloc]


def resolve_uri(path: Path, uri: str, where: str) -> bytes:
    """The bytes a buffer or image ``uri`` of the file ``path`` refers to.

    Only ``data:`` URIs and relative paths to files inside the asset's folder are read: a glTF
    file must not make us fetch from the network or read files elsewhere on the machine.
    """
    if not isinstance(uri, str):
        raise InputError(path, where, "uri must be a string")
    if uri.startswith("data:"):
        head, comma, payload = uri.partition(",")
        if not comma:
            raise InputError(path, where, "data URI without a ',' before its payload")
        if len(payload) * 3 // 4 > MAX_DATA_URI_BYTES:
            raise InputError(path, where, f"data URI holds more than {MAX_DATA_URI_BYTES} bytes")
        if not head.endswith(";base64"):
            return urllib.parse.unquote_to_bytes(payload)
        try:
            return base64.b64decode(payload, validate=True)
        except ValueError as e:  # binascii.Error, or a plain ValueError for non-ASCII text
            raise InputError(path, where, f"data URI is not valid base64 ({e})") from e
    parts = urllib.parse.urlsplit(uri)
    if parts.scheme or parts.netloc:
        raise InputError(path, where, f"refusing to load {uri!r}: only data: URIs and files beside the asset are read")
    relative = urllib.parse.unquote(parts.path)
    if PurePosixPath(relative).is_absolute() or PureWindowsPath(relative).is_absolute() or PureWindowsPath(relative).drive:
        raise InputError(path, where, f"refusing to load {uri!r}: absolute paths are not allowed")
    folder = path.resolve().parent
    target = (folder / relative).resolve()
    if not target.is_relative_to(folder):
        raise InputError(path, where, f"refusing to load {uri!r}: it points outside the asset's folder")
    if not target.is_file():
        raise InputError(path, where, f"{uri!r} not found beside the asset")
    return read_limited(target, MAX_FILE_BYTES)


def _index(value: object, count: int, file: Path, where: str, what: str) -> int:
    """``value`` as an index into a list of ``count`` items, or an InputError."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < count:
        raise InputError(file, where, f"{what} {value!r} does not exist (there are {count})")
    return value


def view_bytes(
    doc: pygltflib.GLTF2, buffers: tuple[bytes, ...], view_index: object, file: Path, where: str
) -> tuple[memoryview, int | None]:
    """A buffer view's bytes (bounds-checked against its buffer) and its byteStride."""
    v = _index(view_index, len(doc.bufferViews), file, where, "bufferView")
    view = doc.bufferViews[v]
    vwhere = f"/bufferViews/{v}"
    b = _index(view.buffer, len(buffers), file, vwhere + "/buffer", "buffer")
    start, length = view.byteOffset or 0, view.byteLength
    if not isinstance(start, int) or not isinstance(length, int) or start < 0 or length < 0 or start + length > len(buffers[b]):
        raise InputError(file, vwhere, f"bytes {start}..{start}+{length} lie outside buffer {b} ({len(buffers[b])} bytes)")
    return memoryview(buffers[b])[start : start + length], view.byteStride


def _tight(view: memoryview, offset: object, count: int, dtype: np.dtype, file: Path, where: str) -> np.ndarray:
    """``count`` tightly packed values of ``dtype`` at ``offset`` in ``view`` (sparse indices/values)."""
    if not isinstance(offset, int) or offset < 0 or offset + count * dtype.itemsize > len(view):
        raise InputError(
            file, where, f"{count} values of {dtype.itemsize} bytes at offset {offset} overrun the buffer view ({len(view)} bytes)"
        )
    return np.frombuffer(view, dtype=dtype, count=count, offset=offset)


def read_accessor(doc: pygltflib.GLTF2, buffers: tuple[bytes, ...], index: object, file: Path) -> Array:
    """Accessor ``index`` as a (count, components) float64 array, normalized integers decoded.

    Matrices come out column-major, flattened (16 values for MAT4), as stored.
    """
    i = _index(index, len(doc.accessors), file, "/accessors", "accessor")
    where = f"/accessors/{i}"
    acc = doc.accessors[i]
    dtype = COMPONENT_TYPES.get(acc.componentType)
    if dtype is None:
        raise InputError(file, where + "/componentType", f"unknown component type {acc.componentType!r}")
    if acc.type not in ELEMENT_TYPES:
        raise InputError(file, where + "/type", f"unknown accessor type {acc.type!r}")
    rows, cols = ELEMENT_TYPES[acc.type]
    count = acc.count
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise InputError(file, where + "/count", f"count must be a positive integer, got {count!r}")
    size = dtype.itemsize
    # Matrix columns of 1- and 2-byte components are padded to 4 bytes.
    column_bytes = rows * size if cols == 1 else -(-rows * size // 4) * 4
    element_bytes = column_bytes * cols
    if acc.bufferView is None:
        if count * rows * cols * 8 > MAX_FILE_BYTES:
            raise InputError(file, where, f"count {count} is absurdly large for an accessor without data")
        values = np.zeros((count, rows * cols), dtype=dtype)
    else:
        view, stride = view_bytes(doc, buffers, acc.bufferView, file, where + "/bufferView")
        stride = stride or element_bytes
        offset = acc.byteOffset or 0
        if not isinstance(stride, int) or stride < element_bytes:
            raise InputError(file, where, f"byteStride {stride} is smaller than the {element_bytes}-byte element")
        if not isinstance(offset, int) or offset < 0 or offset + stride * (count - 1) + element_bytes > len(view):
            layout = f"{count} elements of {element_bytes} bytes (stride {stride}, offset {offset})"
            raise InputError(file, where, f"{layout} overrun the buffer view ({len(view)} bytes)")
        raw = np.frombuffer(view, dtype=np.uint8, count=stride * (count - 1) + element_bytes, offset=offset)
        rows_bytes = np.lib.stride_tricks.as_strided(raw, shape=(count, element_bytes), strides=(stride, 1))
        packed = np.concatenate([rows_bytes[:, c * column_bytes : c * column_bytes + rows * size] for c in range(cols)], axis=1)
        values = np.ascontiguousarray(packed).view(dtype)
    if acc.sparse is not None:
        values = _apply_sparse(doc, buffers, acc.sparse, values, dtype, file, where)
    if not acc.normalized:
        return values.astype(np.float64)
    if dtype.kind == "f" or size == 4:
        raise InputError(
            file, where + "/normalized", f"normalized is only allowed for 8- and 16-bit integers, not component type {acc.componentType}"
        )
    top = float(np.iinfo(dtype).max)
    return np.maximum(values / top, -1.0)


def _apply_sparse(
    doc: pygltflib.GLTF2, buffers: tuple[bytes, ...], sparse: pygltflib.Sparse, values: np.ndarray, dtype: np.dtype, file: Path, where: str
) -> np.ndarray:
    swhere = where + "/sparse"
    n = sparse.count
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= len(values):
        raise InputError(file, swhere + "/count", f"sparse count {n!r} must be between 1 and the accessor count {len(values)}")
    if sparse.indices.componentType not in (5121, 5123, 5125):
        raise InputError(
            file, swhere + "/indices/componentType", f"sparse indices must be unsigned integers, got {sparse.indices.componentType!r}"
        )
    view, _ = view_bytes(doc, buffers, sparse.indices.bufferView, file, swhere + "/indices/bufferView")
    indices = _tight(view, sparse.indices.byteOffset or 0, n, COMPONENT_TYPES[sparse.indices.componentType], file, swhere + "/indices")
    if np.any(indices >= len(values)):
        raise InputError(file, swhere + "/indices", f"sparse index {int(indices.max())} is beyond the accessor count {len(values)}")
    view, _ = view_bytes(doc, buffers, sparse.values.bufferView, file, swhere + "/values/bufferView")
    width = values.shape[1]
    replaced = _tight(view, sparse.values.byteOffset or 0, n * width, dtype, file, swhere + "/values").reshape(n, width)
    values = np.array(values)
    values[indices] = replaced
    return values


# --- node hierarchy and transforms ----------------------------------------------------------


def node_hierarchy(doc: pygltflib.GLTF2, file: Path) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Each node's parent (-1 for roots) and an order of all nodes with parents before children."""
    n = len(doc.nodes)
    parents = np.full(n, -1, dtype=np.int64)
    for i, node in enumerate(doc.nodes):
        for k, child in enumerate(node.children or []):
            c = _index(child, n, file, f"/nodes/{i}/children/{k}", "node")
            if parents[c] != -1 or c == i:
                raise InputError(file, f"/nodes/{c}", "node is the child of more than one node (or of itself)")
            parents[c] = i
    depth = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        chain = []
        k = i
        while k != -1 and depth[k] < 0:
            chain.append(k)
            k = int(parents[k])
            if len(chain) > n:
                raise InputError(file, f"/nodes/{i}", "the node hierarchy has a cycle")
        d = -1 if k == -1 else int(depth[k])
        for m in reversed(chain):
            d += 1
            depth[m] = d
    return parents, np.argsort(depth, kind="stable")


def _vector(value: object, width: int, default: list[float], file: Path, where: str) -> Array:
    if value is None:
        return np.array(default, dtype=np.float64)
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(file, where, f"expected {width} numbers ({e})") from e
    if v.shape != (width,) or not np.all(np.isfinite(v)):
        raise InputError(file, where, f"expected {width} finite numbers, got {value!r}")
    return v


def node_trs(doc: pygltflib.GLTF2, file: Path) -> tuple[Array, Array, Array, dict[int, Array]]:
    """Rest translation (N, 3), rotation (N, 4, xyzw, normalized), scale (N, 3) of every node, and
    the 4x4 local matrix of the nodes that give ``matrix`` instead of TRS."""
    n = len(doc.nodes)
    t, r, s = np.zeros((n, 3)), quat.identity((n,)), np.ones((n, 3))
    matrices = {}
    for i, node in enumerate(doc.nodes):
        where = f"/nodes/{i}"
        if node.matrix is not None:
            # glTF matrices are column-major.
            matrices[i] = _vector(node.matrix, 16, [], file, where + "/matrix").reshape(4, 4).T
            continue
        t[i] = _vector(node.translation, 3, [0.0, 0.0, 0.0], file, where + "/translation")
        q = _vector(node.rotation, 4, [0.0, 0.0, 0.0, 1.0], file, where + "/rotation")
        if np.linalg.norm(q) < 1e-6:
            raise InputError(file, where + "/rotation", "rotation quaternion has zero length")
        r[i] = quat.normalize(q)
        s[i] = _vector(node.scale, 3, [1.0, 1.0, 1.0], file, where + "/scale")
    return t, r, s, matrices


def trs_matrix(t: Array, r: Array, s: Array) -> Array:
    """Local matrices (..., 4, 4) = T · R · S from translations, xyzw rotations and scales."""
    m = np.zeros((*t.shape[:-1], 4, 4))
    m[..., :3, :3] = quat.to_matrix(r) * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def nearest_rotation(m: Array) -> tuple[Array, Array]:
    """Nearest rotation (polar decomposition) of 3x3 matrices (..., 3, 3) as xyzw quaternions,
    and their singular values (the scale they carry), sorted descending; a mirror is folded out."""
    u, sv, vt = np.linalg.svd(m)
    mirror = np.linalg.det(u @ vt) < 0
    u[..., :, 2] = np.where(mirror[..., None], -u[..., :, 2], u[..., :, 2])
    return quat.from_matrix(u @ vt), np.where(mirror[..., None], sv * [1.0, 1.0, -1.0], sv)


# --- animations -----------------------------------------------------------------------------


class _Channel(NamedTuple):
    node: int
    path: str
    interpolation: str
    times: Array  # (K,)
    values: Array  # (K, C), or (K, 3, C) in-tangent/value/out-tangent for CUBICSPLINE


def _unique(names: list[str]) -> list[str]:
    """``names`` with repeats renamed ``name_1``, ``name_2``... (first come, first kept)."""
    seen: set[str] = set()
    out = []
    for name in names:
        unique, k = name, 1
        while unique in seen:
            unique, k = f"{name}_{k}", k + 1
        seen.add(unique)
        out.append(unique)
    return out


def _times(doc: pygltflib.GLTF2, buffers: tuple[bytes, ...], a: int, c: int, file: Path) -> tuple[pygltflib.AnimationSampler, Array]:
    """The sampler of channel ``c`` of animation ``a`` and its key times (checked to increase)."""
    anim = doc.animations[a]
    where = f"/animations/{a}/channels/{c}"
    s = _index(anim.channels[c].sampler, len(anim.samplers), file, where + "/sampler", "sampler")
    sampler = anim.samplers[s]
    times = read_accessor(doc, buffers, sampler.input, file)
    if times.shape[1] != 1:
        raise InputError(file, f"/accessors/{sampler.input}", "animation input must be SCALAR times")
    times = times[:, 0]
    if np.any(np.diff(times) < 0) or not np.all(np.isfinite(times)):
        raise InputError(file, f"/accessors/{sampler.input}", "animation key times must be finite and increasing")
    return sampler, times


def _animation_infos(doc: pygltflib.GLTF2, buffers: tuple[bytes, ...], file: Path) -> tuple[AnimationInfo, ...]:
    names = _unique([anim.name or f"animation_{i}" for i, anim in enumerate(doc.animations)])
    infos = []
    for a, anim in enumerate(doc.animations):
        spans = [_times(doc, buffers, a, c, file)[1] for c in range(len(anim.channels))]
        duration = max(t[-1] for t in spans) - min(t[0] for t in spans) if spans else 0.0
        infos.append(AnimationInfo(names[a], a, len(anim.channels), float(duration)))
    return tuple(infos)


def _choose_animation(infos: tuple[AnimationInfo, ...], animation: str | int | None, file: Path) -> AnimationInfo:
    listing = ", ".join(f"{i.name!r} (index {i.index}, {i.duration:.3g} s)" for i in infos)
    if not infos:
        raise InputError(file, "/animations", "the file has no animations")
    if animation is None:
        walks = [i for i in infos if "walk" in i.name.lower()]
        if len(infos) == 1 or len(walks) == 1:
            return infos[0] if len(infos) == 1 else walks[0]
        raise InputError(file, "/animations", f"the file has {len(infos)} animations, choose one: {listing}")
    for info in infos:
        if animation == info.name or (isinstance(animation, int) and not isinstance(animation, bool) and animation == info.index):
            return info
    raise InputError(file, "/animations", f"no animation {animation!r}; the file has {listing}")


def _channels(doc: pygltflib.GLTF2, buffers: tuple[bytes, ...], a: int, file: Path) -> list[_Channel]:
    """The node-transform channels of animation ``a`` (morph-target ``weights`` are not ours)."""
    out = []
    for c, channel in enumerate(doc.animations[a].channels):
        where = f"/animations/{a}/channels/{c}"
        path = channel.target.path
        if path == "weights":
            continue
        if path not in _PATH_WIDTH:
            raise InputError(file, where + "/target/path", f"unsupported animation path {path!r}")
        node = _index(channel.target.node, len(doc.nodes), file, where + "/target/node", "node")
        if doc.nodes[node].matrix is not None:
            raise InputError(file, where + "/target/node", f"node {node} has a matrix and so cannot be animated")
        sampler, times = _times(doc, buffers, a, c, file)
        interpolation = sampler.interpolation or "LINEAR"
        if interpolation not in _INTERPOLATIONS:
            raise InputError(file, f"/animations/{a}/samplers/{channel.sampler}/interpolation", f"unknown interpolation {interpolation!r}")
        values = read_accessor(doc, buffers, sampler.output, file)
        width = _PATH_WIDTH[path]
        per_key = 3 if interpolation == "CUBICSPLINE" else 1
        if values.shape != (len(times) * per_key, width):
            raise InputError(
                file,
                f"/accessors/{sampler.output}",
                f"{len(times)} {interpolation} {path} keys need {len(times) * per_key} elements of {width} components, got {values.shape}",
            )
        if not np.all(np.isfinite(values)):
            raise InputError(file, f"/accessors/{sampler.output}", "animation output has NaN or infinite values")
        if per_key == 3:
            values = values.reshape(len(times), 3, width)
        out.append(_Channel(node, path, interpolation, times, values))
    if not out:
        raise InputError(file, f"/animations/{a}", "the animation moves no node (no translation, rotation or scale channel)")
    return out


def sample_channel(ch: _Channel, t: Array) -> Array:
    """Channel values at times ``t`` (F,); rotations are slerped (LINEAR) and normalized.

    Outside the key range the first/last value holds. CUBICSPLINE tangents are per second, so they
    are scaled by the key interval (glTF 2.0 spec, Appendix C).
    """
    times, values = ch.times, ch.values
    k = len(times)
    rotation = ch.path == "rotation"
    if ch.interpolation == "STEP" or k == 1:
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, k - 1)
        out = (values[:, 1] if ch.interpolation == "CUBICSPLINE" else values)[i]
    else:
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, k - 2)
        dt = times[i + 1] - times[i]
        u = np.clip((t - times[i]) / np.where(dt > 0, dt, 1.0), 0.0, 1.0)
        if ch.interpolation == "LINEAR":
            a, b = values[i], values[i + 1]
            out = quat.slerp(a, b, u) if rotation else a + (b - a) * u[:, None]
        else:
            u2, u3 = u * u, u * u * u
            h = [2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * dt, -2 * u3 + 3 * u2, (u3 - u2) * dt]
            v0, out_tangent, v1, in_tangent = values[i, 1], values[i, 2], values[i + 1, 1], values[i + 1, 0]
            out = h[0][:, None] * v0 + h[1][:, None] * out_tangent + h[2][:, None] * v1 + h[3][:, None] * in_tangent
    return quat.normalize(out) if rotation else np.array(out, dtype=np.float64)


# --- skeleton -------------------------------------------------------------------------------


def _preorder(parents: NDArray[np.int64], roots_first: list[int]) -> list[int]:
    """All nodes depth-first, children in order, starting from ``roots_first`` then other roots."""
    children: list[list[int]] = [[] for _ in parents]
    for c, p in enumerate(parents):
        if p >= 0:
            children[p].append(c)
    roots = [r for r in dict.fromkeys(roots_first) if parents[r] < 0] + [i for i, p in enumerate(parents) if p < 0]
    out: list[int] = []
    seen: set[int] = set()
    for root in roots:
        stack = [root]
        while stack:
            n = stack.pop()
            if n in seen:
                continue
            seen.add(n)
            out.append(n)
            stack.extend(reversed(children[n]))
    return out


def _ancestors(parents: NDArray[np.int64], node: int) -> list[int]:
    out = []
    while parents[node] >= 0:
        node = int(parents[node])
        out.append(node)
    return out


def _joint_set(doc: pygltflib.GLTF2, parents: NDArray[np.int64], animated: set[int], file: Path) -> tuple[set[int], int | None]:
    """The nodes that make the skeleton, and the skin they come from.

    With skins: the skin whose joints the animation moves most (the first on ties). Without:
    the animated nodes, the nodes linking them to the topmost animated node of their tree, and the
    descendants that carry no mesh or camera (end sites).
    """
    if doc.skins:
        joint_lists = []
        for s, skin in enumerate(doc.skins):
            listed = [_index(j, len(doc.nodes), file, f"/skins/{s}/joints/{k}", "node") for k, j in enumerate(skin.joints or [])]
            if not listed:
                raise InputError(file, f"/skins/{s}/joints", "skin has no joints")
            joint_lists.append(listed)
        best = max(range(len(joint_lists)), key=lambda s: (len(animated.intersection(joint_lists[s])), -s))
        return set(joint_lists[best]), best
    joints = set(animated)
    for n in animated:
        up = _ancestors(parents, n)
        top = max((k for k, a in enumerate(up) if a in animated), default=-1)
        joints.update(up[:top])
    children: dict[int, list[int]] = {}
    for c, p in enumerate(parents):
        children.setdefault(int(p), []).append(c)
    stack = list(joints)
    while stack:
        for c in children.get(stack.pop(), []):
            node = doc.nodes[c]
            if c not in joints and node.mesh is None and node.camera is None:
                joints.add(c)
                stack.append(c)
    return joints, None


def _read(
    path: Path,
    doc: pygltflib.GLTF2,
    buffers: tuple[bytes, ...],
    animation: str | int | None,
    fps: float | None,
    offsets: Sequence[float],
    loop_at_keys: bool = False,
) -> tuple[GltfAsset, ...]:
    """The chosen animation's asset sampled at each of ``offsets`` (at ``fps``, or its keys' own
    rate: see :func:`read_gltf`); its channels and joints read once."""
    infos = _animation_infos(doc, buffers, path)
    chosen = _choose_animation(infos, animation, path)
    channels = _channels(doc, buffers, chosen.index, path)
    parents, _ = node_hierarchy(doc, path)
    joint_set, skin = _joint_set(doc, parents, {ch.node for ch in channels}, path)
    notes = []
    if animation is None and len(infos) > 1:
        notes.append(f"{path.name}: using animation {chosen.name!r}, the only one of {len(infos)} named like a walk (--anim picks another)")
    keys = key_rate(channels) if fps is None or (loop_at_keys and loops_off_frames(channels, fps)) else None
    rate = keys or fps
    if rate is None:
        rate = DEFAULT_GLTF_FPS
        notes.append(f"{path.name}: {chosen.name!r} is not keyed at a steady rate; sampled at {rate:g} fps")
    where = f"/animations/{chosen.index}"
    assets = (_asset(path, doc, buffers, infos, joint_set, skin, channels, rate, chosen.name, notes, where, offset) for offset in offsets)
    return tuple(replace(asset, keyed=keys is not None) for asset in assets)


def loops_off_frames(channels: Sequence[_Channel], fps: float) -> bool:
    """Whether the channels make a loop (every one's value at the last key time, of any channel,
    repeats its value at the first: a rotation up to its sign, to :data:`LOOP_TOLERANCE` of its
    size) whose keyed span is no whole number of frames at ``fps`` (off by more than
    :data:`KEY_GRID_TOLERANCE` of a frame)."""
    if not channels:
        return False
    t0 = min(float(ch.times[0]) for ch in channels)
    t1 = max(float(ch.times[-1]) for ch in channels)
    frames = (t1 - t0) * fps
    if t1 <= t0 or abs(frames - round(frames)) <= KEY_GRID_TOLERANCE:
        return False
    for ch in channels:
        first, last = sample_channel(ch, np.array([t0, t1]))
        apart = float(np.abs(last - first).max())
        if ch.path == "rotation":
            apart = min(apart, float(np.abs(last + first).max()))
        if apart > LOOP_TOLERANCE * max(1.0, float(np.abs(first).max())):
            return False
    return True


def key_rate(channels: Sequence[_Channel]) -> float | None:
    """The rate the channels are keyed at when every key of every one of them falls on one grid of
    evenly spaced times from the first key (a whole rate when within float32 rounding of one); None
    when they do not, or there is no second key to space. The grid is the densest channel's."""
    if not channels:
        return None
    densest = max(channels, key=lambda ch: len(ch.times)).times
    span = float(densest[-1] - densest[0])
    if len(densest) < 2 or span <= 0.0:
        return None
    rate = (len(densest) - 1) / span
    if abs(rate - round(rate)) <= KEY_GRID_TOLERANCE / span:
        rate = float(round(rate))
    t0 = min(float(ch.times[0]) for ch in channels)
    frames = (np.concatenate([ch.times for ch in channels]) - t0) * rate
    return rate if np.abs(frames - np.round(frames)).max() <= KEY_GRID_TOLERANCE else None


def read_gltf_character(path: str | Path) -> GltfAsset:
    """The character of ``path`` (.glb or .gltf) in its rest pose, animated or not: its asset with a
    one-frame clip of the rest pose (the nodes' own transforms). The skeleton is the skin's joints
    (of several skins, the one with the most, the first on ties) or, without a skin, the nodes the
    file's animations move; a file with neither has no skeleton (InputError)."""
    path = Path(path)
    doc, buffers = load_document(path)
    try:
        infos = _animation_infos(doc, buffers, path)
        parents, _ = node_hierarchy(doc, path)
        if not doc.skins and not doc.animations:
            raise InputError(path, "/skins", "the file has no skin and no animated nodes: there is no skeleton to animate")
        if doc.skins:
            counts = [len(skin.joints or []) for skin in doc.skins]
            best = max(range(len(counts)), key=lambda s: (counts[s], -s))
            moved = set(_index(j, len(doc.nodes), path, f"/skins/{best}/joints", "node") for j in doc.skins[best].joints or [])
        else:
            moved = {ch.node for a in range(len(doc.animations)) for ch in _channels(doc, buffers, a, path)}
        joint_set, skin = _joint_set(doc, parents, moved, path)
        return _asset(path, doc, buffers, infos, joint_set, skin, [], 30.0, "", [], "/nodes")
    except InputError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, ArithmeticError) as e:
        raise InputError(path, None, f"malformed glTF ({type(e).__name__}: {e})") from e


def _asset(
    path: Path,
    doc: pygltflib.GLTF2,
    buffers: tuple[bytes, ...],
    infos: tuple[AnimationInfo, ...],
    joint_set: set[int],
    skin: int | None,
    channels: list[_Channel],
    fps: float,
    animation: str,
    notes: list[str],
    where: str,
    offset: float = 0.0,
) -> GltfAsset:
    """The asset with ``channels`` (none: the rest pose, one frame) sampled at ``fps``, ``offset``
    seconds after the first key, on the skeleton of ``joint_set``."""
    parents, order = node_hierarchy(doc, path)
    scene_roots = list(doc.scenes[doc.scene or 0].nodes or []) if doc.scenes else []
    scene_roots = [_index(r, len(doc.nodes), path, "/scenes", "node") for r in scene_roots]
    joint_nodes = [n for n in _preorder(parents, scene_roots) if n in joint_set]
    node_to_joint = {n: j for j, n in enumerate(joint_nodes)}
    # Each joint's parent is its nearest ancestor that is a joint; other nodes in between fold in.
    joint_parents = [next((node_to_joint[a] for a in _ancestors(parents, n) if a in node_to_joint), -1) for n in joint_nodes]
    names = _unique([doc.nodes[n].name or f"node_{n}" for n in joint_nodes])

    t0 = min((ch.times[0] for ch in channels), default=0.0)
    t1 = max((ch.times[-1] for ch in channels), default=0.0)
    frames = round((t1 - t0) * fps) + 1
    if frames * len(joint_nodes) > MAX_FRAME_JOINTS:
        size = f"{frames} frames x {len(joint_nodes)} joints"
        raise InputError(path, where, f"{t1 - t0:.6g} s at {fps:g} fps is {size}; refusing more than {MAX_FRAME_JOINTS}")
    times = t0 + offset + np.arange(frames) / fps

    rest_t, rest_r, rest_s, matrices = node_trs(doc, path)
    rest_local = trs_matrix(rest_t, rest_r, rest_s)
    for n, m in matrices.items():
        rest_local[n] = m
    animated: dict[int, list[Array]] = {}
    for ch in channels:
        rest = (rest_t[ch.node], rest_r[ch.node], rest_s[ch.node])
        trs = animated.setdefault(ch.node, [np.tile(v, (frames, 1)) for v in rest])
        trs[("translation", "rotation", "scale").index(ch.path)] = sample_channel(ch, times)

    # World matrices of the joints and their ancestors, at rest and on every frame.
    needed = set(joint_nodes).union(*(_ancestors(parents, n) for n in joint_nodes))
    rest_world: dict[int, Array] = {}
    world: dict[int, Array] = {}
    for n in (int(i) for i in order if i in needed):
        p = int(parents[n])
        local = trs_matrix(*animated[n]) if n in animated else rest_local[n]
        rest_world[n] = rest_local[n] if p < 0 else rest_world[p] @ rest_local[n]
        world[n] = np.broadcast_to(local, (frames, 4, 4)) if p < 0 else world[p] @ local
    rest_m = np.stack([rest_world[n] for n in joint_nodes])
    frame_m = np.stack([world[n] for n in joint_nodes], axis=1)

    rest_q, rest_scale = nearest_rotation(rest_m[:, :3, :3])
    frame_q, frame_scale = nearest_rotation(frame_m[..., :3, :3])
    notes = [*_scale_notes(path, names, np.concatenate([rest_scale[None], frame_scale])), *notes]
    jp = np.asarray(joint_parents, dtype=np.int64)
    rest_rot, rest_off = local_from_world(jp, rest_q, rest_m[:, :3, 3])
    rot, trans = local_from_world(jp, frame_q, frame_m[..., :3, 3])
    skeleton = Skeleton(tuple(names), jp, rest_off, quat.normalize(rest_rot))
    size = float(np.ptp(rest_m[:, :3, 3], axis=0).max()) or 1.0
    moving = np.abs(trans[:, 1:] - rest_off[1:]).max(initial=0.0) > STATIC_TOLERANCE * size
    clip = Clip(skeleton, fps, quat.normalize(rot), trans[:, 0], trans if moving else None)
    return GltfAsset(
        clip=clip,
        animations=tuple((i.name, i.index, i.duration) for i in infos),
        source=path,
        document=doc,
        buffers=buffers,
        joint_nodes=tuple(joint_nodes),
        skin=skin,
        animation=animation,
        notes=tuple(notes),
    )


def _scale_notes(path: Path, names: list[str], sv: Array) -> list[str]:
    """What the scale in the joints' world matrices (singular values (F, J, 3)) loses in our scale-free model."""
    notes = []
    magnitude = np.abs(sv)
    uneven = np.nonzero(np.any(magnitude[..., 0] > magnitude[..., 2] * (1 + 1e-3), axis=0))[0]
    if uneven.size:
        notes.append(
            f"{path.name}: non-uniform scale on joints {[names[j] for j in uneven]}: positions are exact, rotations the nearest rotation"
        )
    mirrored = np.nonzero(np.any(sv[..., 2] < 0, axis=0))[0]
    if mirrored.size:
        notes.append(f"{path.name}: mirrored (negative) scale on joints {[names[j] for j in mirrored]} is not representable, dropped")
    return notes
