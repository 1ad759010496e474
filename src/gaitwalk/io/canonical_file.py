"""The canonical-clip file (``.npz``): what ``gaitwalk prepare`` writes and ``gaitwalk synth`` reads.

A NumPy ``.npz`` archive (read with ``allow_pickle=False``: it holds plain arrays only) with a
JSON ``header`` entry, ``{"format": "gaitwalk-canonical", "version": 2, ...}``, and the arrays of
the skeleton, the motion and the gait events. Version 2 added the ``virtual`` array (virtual joints
of IK-style legs); version 1 files still load, with no virtual joints. docs/canonical-format.md documents every field.
Loading validates the header, every array's dtype and shape, and the clip's own invariants, and
raises :class:`InputError` naming the field.
"""

from __future__ import annotations

import json
import math
import reprlib
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from gaitwalk.gaitlib.canonical import CanonicalClip
from gaitwalk.gaitlib.skeleton import Clip, Skeleton
from gaitwalk.io.atomic import atomic_path
from gaitwalk.io.errors import InputError

FORMAT = "gaitwalk-canonical"
VERSION = 2
READABLE_VERSIONS = (1, 2)
MAX_UNPACKED_BYTES = 512 * 2**20
MAX_FPS = 100_000.0

# name: (dtype kind, shape with symbolic sizes F frames, J joints).
_ARRAYS: dict[str, tuple[str, tuple[str | int, ...]]] = {
    "names": ("U", ("J",)),
    "parents": ("i", ("J",)),
    "rest_offsets": ("f", ("J", 3)),
    "rest_rotations": ("f", ("J", 4)),
    "rotations": ("f", ("F", "J", 4)),
    "root_translation": ("f", ("F", 3)),
    "legs": ("i", (2, 4)),
    "events": ("f", (2, 4)),
    "pelvis_extremes": ("f", (2, 2)),
    "contacts": ("b", ("F", 2, 2)),
}
_OPTIONAL = {"joint_translations": ("f", ("F", "J", 3))}
# Arrays a version added: (version, name, kind, shape); older files go without them.
_SINCE: dict[str, tuple[int, str, tuple[str | int, ...]]] = {"virtual": (2, "i", ("V", 2))}


@dataclass(frozen=True)
class CanonicalFile:
    """A loaded file: the clip and the header (``source``, ``placement``, ``report``... as written)."""

    canonical: CanonicalClip
    header: dict[str, Any]


def save_canonical(
    canon: CanonicalClip, path: str | Path, report: dict[str, Any] | None = None, *, extra: dict[str, Any] | None = None
) -> None:
    """Write ``canon`` to ``path`` atomically. report: the prepare report (plain data) to keep with it;
    extra: more header entries (``source``, ``placement``)."""
    clip = canon.clip
    skel = clip.skeleton
    header: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "conventions": {"up": "+Y", "forward": "+Z", "units": "metres", "time": "seconds", "quaternions": "xyzw"},
        "fps": clip.fps,
        "frames": clip.num_frames,
        "joints": skel.num_joints,
        "pelvis": int(canon.pelvis),
        "joint_translations": clip.joint_translations is not None,
    }
    header.update(extra or {})
    if report is not None:
        header["report"] = report
    arrays: dict[str, np.ndarray] = {
        "header": np.array(json.dumps(header, default=_json_default)),
        "names": np.array(skel.names, dtype=str),
        "parents": skel.parents.astype(np.int64),
        "rest_offsets": skel.rest_offsets,
        "rest_rotations": skel.rest_rotations,
        "rotations": clip.rotations,
        "root_translation": clip.root_translation,
        "legs": np.asarray(canon.legs, dtype=np.int64),
        "events": canon.events,
        "pelvis_extremes": canon.pelvis_extremes,
        "contacts": canon.contacts,
        "virtual": np.asarray(canon.virtual, dtype=np.int64).reshape(-1, 2),
    }
    if clip.joint_translations is not None:
        arrays["joint_translations"] = clip.joint_translations
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle


def _json_default(value: object) -> object:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to a canonical-clip header")


def read_canonical(path: str | Path) -> CanonicalFile:
    """Read and validate a canonical-clip file; any problem raises :class:`InputError` naming the field."""
    path = Path(path)
    data = _load_arrays(path)
    header = _header(path, data)
    sizes: dict[str, int] = {}
    since = {name: (kind, shape) for name, (version, kind, shape) in _SINCE.items() if header["version"] >= version}
    for name, (kind, shape) in {**_ARRAYS, **(_OPTIONAL if header["joint_translations"] else {}), **since}.items():
        if name not in data:
            raise InputError(path, name, "missing array")
        _check_array(path, name, data[name], kind, shape, sizes)
    for name, expected in (("frames", sizes["F"]), ("joints", sizes["J"])):
        if header.get(name) != expected:
            raise InputError(path, f"header.{name}", f"says {header.get(name)!r} but the arrays hold {expected}")
    try:
        skel = Skeleton(tuple(str(n) for n in data["names"]), data["parents"], data["rest_offsets"], data["rest_rotations"])
        clip = Clip(skel, float(header["fps"]), data["rotations"], data["root_translation"], data.get("joint_translations"))
        virtual = data.get("virtual", np.zeros((0, 2), dtype=np.int64))
        canon = CanonicalClip(
            clip, int(header["pelvis"]), data["legs"], data["events"], data["pelvis_extremes"], data["contacts"], virtual.astype(np.int64)
        )
    except ValueError as e:
        field, _, problem = str(e).partition(": ")
        raise InputError(path, field if problem else None, problem or str(e)) from None
    return CanonicalFile(canon, header)


def _load_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` archive; each entry's declared shape is checked against the bytes
    it holds before anything is allocated (a corrupt header must not ask for terabytes)."""
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            total = sum(info.file_size for info in infos)
            if total > MAX_UNPACKED_BYTES:
                raise InputError(path, None, f"the archive unpacks to {total} bytes; the limit is {MAX_UNPACKED_BYTES}")
            data = {}
            for info in infos:
                name = info.filename.removesuffix(".npy")
                try:
                    with archive.open(info) as entry:
                        data[name] = _read_entry(path, name, entry, info.file_size)
                except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, NotImplementedError, RuntimeError) as e:
                    raise InputError(path, name, f"unreadable array: {e}") from None
            return data
    except OSError as e:
        raise InputError(path, None, f"cannot read file: {e.strerror or e}") from None
    except zipfile.BadZipFile as e:
        raise InputError(path, None, f"not a gaitwalk canonical-clip file (.npz): {e}") from None


def _read_entry(path: Path, name: str, entry: IO[bytes], size: int) -> np.ndarray:
    version = np.lib.format.read_magic(entry)
    if version not in ((1, 0), (2, 0)):
        raise InputError(path, name, f"unsupported .npy format version {version}")
    read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    shape, _, dtype = read_header(entry)
    if dtype.hasobject:
        raise InputError(path, name, "holds Python objects; a canonical clip holds plain arrays only")
    declared = math.prod(shape) * dtype.itemsize
    if declared > size:
        raise InputError(path, name, f"declares shape {shape} of {dtype} ({declared} bytes) but the entry holds {size} bytes")
    entry.seek(0)
    return np.lib.format.read_array(entry, allow_pickle=False)


def load_canonical(path: str | Path) -> CanonicalClip:
    """The :class:`CanonicalClip` of a canonical-clip file (see :func:`read_canonical`)."""
    return read_canonical(path).canonical


def _header(path: Path, data: dict[str, np.ndarray]) -> dict[str, Any]:
    raw = data.get("header")
    if raw is None or raw.dtype.kind != "U" or raw.shape != ():
        raise InputError(path, "header", "missing or not a JSON text entry; not a gaitwalk canonical-clip file")
    try:
        header = json.loads(str(raw))
    except json.JSONDecodeError as e:
        raise InputError(path, "header", f"invalid JSON: {e}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise InputError(
            path, "header.format", f"expected {FORMAT!r}, got {header.get('format') if isinstance(header, dict) else header!r}"
        )
    version = header.get("version")
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        readable = " and ".join(str(v) for v in READABLE_VERSIONS)
        raise InputError(path, "header.version", f"version {version!r} is not supported (this gaitwalk reads versions {readable})")
    fps = header.get("fps")
    # The range test comes first: math.isfinite raises on a JSON integer too large for a float.
    if not isinstance(fps, (int, float)) or isinstance(fps, bool) or not 0 < fps <= MAX_FPS or not math.isfinite(fps):
        raise InputError(path, "header.fps", f"must be a positive number up to {MAX_FPS:g}, got {reprlib.repr(fps)}")
    if not isinstance(header.get("pelvis"), int) or isinstance(header.get("pelvis"), bool):
        raise InputError(path, "header.pelvis", f"must be a joint index, got {header.get('pelvis')!r}")
    if not isinstance(header.get("joint_translations"), bool):
        raise InputError(path, "header.joint_translations", "must be true or false")
    return header


def _check_array(path: Path, name: str, a: np.ndarray, kind: str, shape: tuple[str | int, ...], sizes: dict[str, int]) -> None:
    if a.dtype.kind != kind and not (kind == "i" and a.dtype.kind == "u"):
        raise InputError(
            path, name, f"expected {'text' if kind == 'U' else np.dtype(kind + '8' if kind != 'b' else '?').name} values, got {a.dtype}"
        )
    if a.ndim != len(shape):
        raise InputError(path, name, f"expected {len(shape)} dimensions, got shape {a.shape}")
    for axis, (want, got) in enumerate(zip(shape, a.shape, strict=True)):
        if isinstance(want, str):
            want = sizes.setdefault(want, got)
        if want != got:
            raise InputError(path, name, f"axis {axis} has {got} entries, expected {want} (shape {a.shape})")
    if kind == "f" and not np.all(np.isfinite(a)):
        raise InputError(path, name, "contains NaN or infinite values")
