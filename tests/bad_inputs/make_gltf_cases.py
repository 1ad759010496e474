"""Write the glTF cases of the bad-input corpus: ``python tests/bad_inputs/make_gltf_cases.py``.

Each case is a small valid two-joint character (:func:`base`) with one thing broken. The files are
committed; ``tests/test_bad_inputs.py`` checks that this script still makes exactly them, so the
corpus stays reproducible. Pure ``json`` and ``struct``: no glTF library decides what is written.
"""

from __future__ import annotations

import base64
import copy
import json
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

FOLDER = Path(__file__).resolve().parent / "gltf"

# Key times (2 floats), rotations of the knee (2 x VEC4), translations of the hips (2 x VEC3).
TIMES = struct.pack("<2f", 0.0, 1.0)
ROTATIONS = struct.pack("<8f", 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.38268343, 0.9238795)
TRANSLATIONS = struct.pack("<6f", 0.0, 1.0, 0.0, 0.0, 1.0, 0.5)
BIN = TIMES + ROTATIONS + TRANSLATIONS


def base() -> dict[str, Any]:
    """A valid document (buffer 0 is the GLB binary chunk; :func:`as_gltf` embeds it instead)."""
    views = [(0, len(TIMES)), (len(TIMES), len(ROTATIONS)), (len(TIMES) + len(ROTATIONS), len(TRANSLATIONS))]
    return {
        "asset": {"version": "2.0", "generator": "gaitwalk bad-input corpus"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "Hips", "children": [1], "translation": [0.0, 1.0, 0.0]}, {"name": "Knee", "translation": [0.0, -0.5, 0.0]}],
        "skins": [{"joints": [0, 1]}],
        "buffers": [{"byteLength": len(BIN)}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in views],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]},
            {"bufferView": 1, "componentType": 5126, "count": 2, "type": "VEC4"},
            {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC3"},
        ],
        "animations": [
            {
                "name": "Walk",
                "samplers": [{"input": 0, "output": 1}, {"input": 0, "output": 2}],
                "channels": [
                    {"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                    {"sampler": 1, "target": {"node": 0, "path": "translation"}},
                ],
            }
        ],
    }


def as_gltf(doc: dict[str, Any], data: bytes = BIN) -> bytes:
    """``doc`` as .gltf text with buffer 0 (if it has no uri) embedded as a base64 data URI."""
    doc = copy.deepcopy(doc)
    if doc.get("buffers") and "uri" not in doc["buffers"][0]:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    return (json.dumps(doc, indent=1) + "\n").encode("utf-8")


def as_glb(doc: dict[str, Any], data: bytes | None = BIN) -> bytes:
    """``doc`` and ``data`` (None: no BIN chunk) as a GLB container, chunks padded to 4 bytes."""
    text = json.dumps(doc).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text
    if data is not None:
        data += b"\0" * (-len(data) % 4)
        body += struct.pack("<I4s", len(data), b"BIN\0") + data
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def _edit(change: Callable[[dict[str, Any]], object]) -> dict[str, Any]:
    doc = base()
    change(doc)
    return doc


def _set(path: str, value: object) -> Callable[[dict[str, Any]], None]:
    """An edit setting the JSON-pointer ``path`` of the document to ``value``."""

    def change(doc: dict[str, Any]) -> None:
        *parents, last = path.strip("/").split("/")
        target: Any = doc
        for key in parents:
            target = target[int(key)] if isinstance(target, list) else target[key]
        target[int(last) if isinstance(target, list) else last] = value

    return change


def _uri(uri: str) -> bytes:
    return as_gltf(_edit(_set("/buffers/0/uri", uri)))


def cases() -> dict[str, bytes]:
    """File name → bytes of every glTF case."""
    glb = as_glb(base())
    nan_rotations = struct.pack("<8f", 0.0, 0.0, 0.0, 1.0, float("nan"), 0.0, 0.0, 1.0)
    backwards = struct.pack("<2f", 1.0, 0.0) + ROTATIONS + TRANSLATIONS
    # Key times a billion seconds apart: 30 billion frames at 30 fps, which must be refused, not allocated.
    forever = struct.pack("<2f", 0.0, 1e9) + ROTATIONS + TRANSLATIONS
    return {
        "no_animation.gltf": as_gltf(_edit(lambda d: d.pop("animations"))),
        "skin_without_joints.gltf": as_gltf(_edit(_set("/skins/0/joints", []))),
        "only_morph_weights.gltf": as_gltf(
            _edit(lambda d: d["animations"][0].update(channels=[{"sampler": 0, "target": {"node": 1, "path": "weights"}}]))
        ),
        "accessor_overruns_view.gltf": as_gltf(_edit(_set("/accessors/1/count", 3))),
        "view_outside_buffer.gltf": as_gltf(_edit(_set("/bufferViews/2/byteLength", 4096))),
        "bad_component_type.gltf": as_gltf(_edit(_set("/accessors/1/componentType", 5130))),
        "bad_accessor_type.gltf": as_gltf(_edit(_set("/accessors/2/type", "VEC7"))),
        "normalized_float.gltf": as_gltf(_edit(_set("/accessors/1/normalized", True))),
        "count_is_a_string.gltf": as_gltf(_edit(_set("/accessors/0/count", "two"))),
        "buffer_shorter_than_declared.gltf": as_gltf(_edit(_set("/buffers/0/byteLength", 10_000))),
        "uri_absolute_etc_passwd.gltf": _uri("/etc/passwd"),
        "uri_escapes_folder.gltf": _uri("../secret.bin"),
        "uri_http.gltf": _uri("http://example.com/walk.bin"),
        "uri_file_scheme.gltf": _uri("file:///etc/passwd"),
        "uri_missing_file.gltf": _uri("walk_missing.bin"),
        "data_uri_bad_base64.gltf": _uri("data:application/octet-stream;base64,@@not base64@@"),
        "times_decreasing.gltf": as_gltf(base(), backwards),
        "nan_rotation.gltf": as_gltf(base(), TIMES + nan_rotations + TRANSLATIONS),
        "key_times_a_billion_seconds.gltf": as_gltf(base(), forever),
        "node_is_its_own_child.gltf": as_gltf(_edit(_set("/nodes/1/children", [1]))),
        "node_two_parents.gltf": as_gltf(_edit(lambda d: d["nodes"].append({"name": "Other", "children": [1]}))),
        "channel_node_missing.gltf": as_gltf(_edit(_set("/animations/0/channels/0/target/node", 42))),
        "sampler_missing.gltf": as_gltf(_edit(_set("/animations/0/channels/1/sampler", 7))),
        "unknown_interpolation.gltf": as_gltf(_edit(_set("/animations/0/samplers/0/interpolation", "BEZIER"))),
        "zero_quaternion.gltf": as_gltf(_edit(_set("/nodes/0/rotation", [0.0, 0.0, 0.0, 0.0]))),
        "gltf_version_1.gltf": as_gltf(_edit(_set("/asset/version", "1.0"))),
        "not_json.gltf": b'{"asset": {"version": "2.0"},\n  "nodes": [\n',
        "json_array.gltf": b"[1, 2, 3]\n",
        "glb_truncated_header.glb": glb[:14],
        "glb_chunk_overruns_file.glb": glb[:12] + struct.pack("<I4s", 10**6, b"JSON") + glb[20:],
        "glb_container_version_1.glb": glb[:4] + struct.pack("<I", 1) + glb[8:],
        "glb_length_past_end.glb": glb[:8] + struct.pack("<I", len(glb) + 100) + glb[12:],
        "glb_no_binary_chunk.glb": as_glb(base(), None),
    }


def main() -> None:
    FOLDER.mkdir(exist_ok=True)
    for name, data in cases().items():
        (FOLDER / name).write_bytes(data)


if __name__ == "__main__":
    main()
