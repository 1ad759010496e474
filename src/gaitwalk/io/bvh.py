"""BVH (Biovision hierarchy) reader and writer.

A BVH file is a joint hierarchy (``OFFSET`` and ``CHANNELS`` per joint, ``End Site`` leaves) and a
``MOTION`` table with one line per frame and one column per channel, in hierarchy order.

Reading keeps the file's own numbers (units, axes) and maps them onto our data model:

- joints in file order (depth-first, so parents come before children); rest rotations are
  identity (BVH has none) and rest offsets are the ``OFFSET`` lines;
- local rotations are xyzw quaternions decoded from each joint's own Euler channel order:
  channels ``Zrotation Xrotation Yrotation`` with values (z, x, y) mean R = Rz·Rx·Ry, which is
  :func:`~gaitwalk.gaitlib.quat.from_euler` ("ZXY", intrinsic) and scipy's
  ``Rotation.from_euler("ZXY", [z, x, y], degrees=True)``;
- position channels replace the ``OFFSET`` on the axes they name: the root's become
  ``root_translation`` (a root without them stays at its ``OFFSET``), any other joint's go into
  ``joint_translations``;
- ``End Site`` blocks are not joints; they are kept in :attr:`BvhFile.end_sites`.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Clip, Skeleton
from gaitwalk.io.atomic import write_text_atomic
from gaitwalk.io.errors import InputError
from gaitwalk.io.files import read_limited

# Limits checked before anything is allocated, so a corrupt or hostile header cannot exhaust memory.
MAX_FILE_BYTES = 512 * 2**20
MAX_JOINTS = 1000
MAX_MOTION_VALUES = 10_000_000

# Channel names compared case-insensitively (some exporters write ``xrotation``), stored canonical.
CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CANONICAL = {c.lower(): c for c in CHANNEL_NAMES}
_AXIS = {"X": 0, "Y": 1, "Z": 2}

# A frame rate within this relative distance of an integer is that integer: ``.0083333`` is 120 fps.
_FPS_SNAP = 1e-4

DEFAULT_ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
DEFAULT_JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")


@dataclass(frozen=True, eq=False)
class BvhFile:
    """A parsed BVH file.

    clip: the animation in our data model (see the module docstring for the mapping).
    end_sites: ``(parent joint index, offset (3,))`` for every ``End Site`` block, in file order;
    the offset is in the parent joint's local frame.
    channels: per joint, its channel names in file order (canonical capitalisation), so a writer
    can reproduce the file's layout.
    """

    clip: Clip
    end_sites: tuple[tuple[int, NDArray[np.float64]], ...]
    channels: tuple[tuple[str, ...], ...]


def read_bvh(path: str | Path) -> BvhFile:
    """Read a BVH file; bad input raises :class:`InputError` naming the file and line."""
    path = Path(path)
    data = read_limited(path, MAX_FILE_BYTES)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        # Old exporters write joint names in a legacy 8-bit code page; latin-1 decodes any byte.
        text = data.decode("latin-1")
    return parse_bvh(text, source=str(path))


@dataclass(eq=False)
class _Node:
    """A joint or End Site while its block is being parsed."""

    name: str  # "" for an End Site
    index: int  # joint index, -1 for an End Site
    parent: int  # joint index of the parent, -1 for the root
    line: int  # line of its ROOT/JOINT/End keyword
    offset: NDArray[np.float64] | None = None
    channels: tuple[str, ...] | None = None

    @property
    def is_end(self) -> bool:
        return not self.name

    def describe(self) -> str:
        return f"End Site (line {self.line})" if self.is_end else f"joint {self.name!r} (line {self.line})"


class _Parser:
    def __init__(self, text: str, source: str) -> None:
        self.source = source
        # Split on every line-ending convention (CRLF, LF, lone CR; real files mix them) so that
        # line numbers match what an editor shows.
        self.lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
        self.pos = 0  # index of the next unread line

    def error(self, line: int, problem: str) -> InputError:
        return InputError(self.source, f"line {line}", problem)

    def next_tokens(self) -> tuple[int, list[str]] | None:
        """(1-based line number, tokens) of the next non-blank line, or None at end of text."""
        while self.pos < len(self.lines):
            self.pos += 1
            tokens = self.lines[self.pos - 1].split()
            if tokens:
                return self.pos, tokens
        return None

    def last_line(self) -> int:
        """Number of the file's last line (text after a final newline is not a line)."""
        return max(len(self.lines) - (self.lines[-1] == ""), 1)

    def floats(self, line: int, tokens: list[str], what: str) -> NDArray[np.float64]:
        try:
            values = np.array([float(t) for t in tokens])
        except ValueError:
            raise self.error(line, f"{what}: non-numeric value in {' '.join(tokens)!r}") from None
        if not np.all(np.isfinite(values)):
            raise self.error(line, f"{what}: NaN or infinite value")
        return values

    def parse(self) -> BvhFile:
        first = self.next_tokens()
        if first is None or first[1] != ["HIERARCHY"]:
            raise self.error(first[0] if first else 1, "missing HIERARCHY: a BVH file starts with the line 'HIERARCHY'")
        joints, end_sites = self.hierarchy()
        channels = tuple(j.channels or () for j in joints)
        fps, motion = self.motion(sum(len(c) for c in channels))
        return _build(self.source, joints, end_sites, channels, fps, motion)

    def hierarchy(self) -> tuple[list[_Node], list[_Node]]:
        joints: list[_Node] = []
        end_sites: list[_Node] = []
        first_line: dict[str, int] = {}
        stack: list[_Node] = []  # open blocks
        pending: _Node | None = None  # a block whose '{' is the next line
        while True:
            nxt = self.next_tokens()
            if nxt is None:
                open_block = pending or (stack[-1] if stack else None)
                if open_block is None:
                    raise self.error(self.last_line(), "truncated file: no ROOT joint in the HIERARCHY section")
                raise self.error(self.last_line(), f"truncated file: ends inside {open_block.describe()}")
            line, tokens = nxt
            key = tokens[0]
            if pending is not None:
                if tokens != ["{"]:
                    raise self.error(line, f"expected '{{' to open {pending.describe()}, got {' '.join(tokens)!r}")
                stack.append(pending)
                pending = None
            elif key in ("ROOT", "JOINT"):
                if key == "ROOT" and joints:
                    raise self.error(line, "a second ROOT: files with several hierarchies are not supported")
                if key == "JOINT" and not stack:
                    raise self.error(line, "JOINT outside the ROOT block (missing ROOT or unbalanced braces)")
                if stack and stack[-1].is_end:
                    raise self.error(line, f"JOINT inside {stack[-1].describe()}")
                # The name is the rest of the line: names may contain ':' or spaces.
                name = self.lines[line - 1].strip()[len(key) :].strip()
                if not name:
                    raise self.error(line, f"{key} without a joint name")
                if name in first_line:
                    raise self.error(line, f"duplicate joint name {name!r} (first defined on line {first_line[name]})")
                if len(joints) >= MAX_JOINTS:
                    raise self.error(line, f"more than {MAX_JOINTS} joints; refusing an absurd hierarchy")
                first_line[name] = line
                pending = _Node(name, len(joints), stack[-1].index if stack else -1, line)
                joints.append(pending)
            elif key == "End":
                if not stack or stack[-1].is_end:
                    raise self.error(line, "End Site outside a joint block")
                pending = _Node("", -1, stack[-1].index, line)
                end_sites.append(pending)
            elif key == "OFFSET":
                node = self._current(stack, line, key)
                if node.offset is not None:
                    raise self.error(line, f"second OFFSET in {node.describe()}")
                if len(tokens) != 4:
                    raise self.error(line, f"OFFSET needs 3 values, got {len(tokens) - 1}")
                node.offset = self.floats(line, tokens[1:], "OFFSET")
            elif key == "CHANNELS":
                node = self._current(stack, line, key)
                if node.is_end:
                    raise self.error(line, f"CHANNELS in {node.describe()}: End Sites have no channels")
                if node.channels is not None:
                    raise self.error(line, f"second CHANNELS in {node.describe()}")
                node.channels = self._channels(line, tokens)
            elif key == "}":
                node = self._current(stack, line, "'}'")
                if node.offset is None:
                    raise self.error(line, f"{node.describe()} has no OFFSET")
                if not node.is_end and node.channels is None:
                    raise self.error(line, f"{node.describe()} has no CHANNELS line")
                stack.pop()
                if not stack:
                    return joints, end_sites
            elif key == "MOTION":
                raise self.error(line, f"MOTION before {stack[-1].describe()} is closed: unbalanced braces" if stack else "no ROOT joint")
            else:
                raise self.error(line, f"unexpected {' '.join(tokens)!r} in the HIERARCHY section")

    def _current(self, stack: list[_Node], line: int, what: str) -> _Node:
        if not stack:
            raise self.error(line, f"{what} outside any joint block (unbalanced braces?)")
        return stack[-1]

    def _channels(self, line: int, tokens: list[str]) -> tuple[str, ...]:
        try:
            count = int(tokens[1]) if len(tokens) > 1 else -1
        except ValueError:
            count = -1
        if count < 0:
            raise self.error(line, "CHANNELS needs a count: 'CHANNELS <n> <name> ...'")
        names = tokens[2:]
        if len(names) != count:
            raise self.error(line, f"CHANNELS declares {count} channels but names {len(names)}")
        unknown = [n for n in names if n.lower() not in _CANONICAL]
        if unknown:
            raise self.error(line, f"unknown channel name {unknown[0]!r} (expected one of {', '.join(CHANNEL_NAMES)})")
        canonical = tuple(_CANONICAL[n.lower()] for n in names)
        if len(set(canonical)) != len(canonical):
            raise self.error(line, f"repeated channel in {' '.join(names)!r}")
        return canonical

    def header(self, key: str, example: str) -> tuple[int, str]:
        nxt = self.next_tokens()
        if nxt is None:
            raise self.error(self.last_line(), f"truncated file: missing '{example}' line")
        line = nxt[0]
        name, colon, value = self.lines[line - 1].partition(":")
        if not colon or name.split() != key.split():
            raise self.error(line, f"expected '{example}', got {self.lines[line - 1].strip()!r}")
        return line, value.strip()

    def motion(self, num_channels: int) -> tuple[float, NDArray[np.float64]]:
        nxt = self.next_tokens()
        if nxt is None:
            raise self.error(self.last_line(), "missing MOTION section (truncated file?)")
        line, tokens = nxt
        if tokens != ["MOTION"]:
            problem = {
                "}": "unbalanced braces: '}' after the ROOT block is closed",
                "ROOT": "a second ROOT: files with several hierarchies are not supported",
            }.get(tokens[0], f"expected MOTION, got {' '.join(tokens)!r}")
            raise self.error(line, problem)
        if num_channels == 0:
            raise self.error(line, "the hierarchy declares no channels: there is no motion to read")

        frames_line, value = self.header("Frames", "Frames: <count>")
        try:
            frames = int(value)
        except ValueError:
            raise self.error(frames_line, f"frame count {value!r} is not an integer") from None
        if frames <= 0:
            raise self.error(frames_line, f"Frames: {frames}: a clip needs at least one frame")
        if frames * num_channels > MAX_MOTION_VALUES:
            raise self.error(
                frames_line,
                f"{frames} frames x {num_channels} channels = {frames * num_channels} values; refusing more than {MAX_MOTION_VALUES}",
            )

        time_line, value = self.header("Frame Time", "Frame Time: <seconds>")
        try:
            frame_time = float(value)
        except ValueError:
            raise self.error(time_line, f"frame time {value!r} is not a number") from None
        if not np.isfinite(frame_time) or frame_time <= 0.0:
            raise self.error(time_line, f"frame time must be a positive number of seconds, got {value!r}")
        fps = 1.0 / frame_time
        if abs(fps - round(fps)) <= _FPS_SNAP * fps:
            fps = float(round(fps))

        numbers = [n + 1 for n in range(self.pos, len(self.lines)) if self.lines[n].strip()]
        if len(numbers) != frames:
            where = numbers[-1] if len(numbers) > frames else frames_line
            raise self.error(where, f"Frames: {frames} declared on line {frames_line} but {len(numbers)} frame lines follow")
        rows = [self.lines[n - 1].split() for n in numbers]
        for n, row in zip(numbers, rows, strict=True):
            if len(row) != num_channels:
                raise self.error(n, f"frame line has {len(row)} values; the hierarchy declares {num_channels} channels")
        try:
            motion = np.array(list(itertools.chain.from_iterable(rows)), dtype=np.float64).reshape(frames, num_channels)
        except ValueError:
            # Slow path only on error: find the line to name.
            for n, row in zip(numbers, rows, strict=True):
                self.floats(n, row, "frame line")
            raise self.error(frames_line, "the frame lines hold a non-numeric value") from None
        bad = np.nonzero(~np.all(np.isfinite(motion), axis=1))[0]
        if bad.size:
            raise self.error(numbers[int(bad[0])], "frame line holds NaN or infinite values")
        return fps, motion


def parse_bvh(text: str, source: str = "<string>") -> BvhFile:
    """Parse BVH text; ``source`` names it in :class:`InputError` messages."""
    return _Parser(text, source).parse()


def _build(
    source: str,
    joints: list[_Node],
    end_sites: list[_Node],
    channels: tuple[tuple[str, ...], ...],
    fps: float,
    motion: NDArray[np.float64],
) -> BvhFile:
    frames = motion.shape[0]
    offsets = np.array([j.offset for j in joints])
    rotations = np.zeros((frames, len(joints), 4))
    rotations[..., 3] = 1.0
    translations = np.broadcast_to(offsets, (frames, len(joints), 3)).copy()
    animated = False  # does any non-root joint have position channels?
    column = 0
    for j, names in enumerate(channels):
        cols = column + np.arange(len(names))
        column += len(names)
        rot = [k for k, c in enumerate(names) if c.endswith("rotation")]
        if rot:
            order = "".join(names[k][0] for k in rot)
            rotations[:, j] = quat.from_euler(order, np.deg2rad(motion[:, cols[rot]]))
        for k, c in enumerate(names):
            if c.endswith("position"):
                translations[:, j, _AXIS[c[0]]] = motion[:, cols[k]]
                animated = animated or j > 0
    try:
        skeleton = Skeleton(
            names=tuple(j.name for j in joints),
            parents=np.array([j.parent for j in joints]),
            rest_offsets=offsets,
            rest_rotations=np.tile([0.0, 0.0, 0.0, 1.0], (len(joints), 1)),
        )
        clip = Clip(skeleton, fps, rotations, translations[:, 0], translations if animated else None)
    except ValueError as e:
        raise InputError(source, None, str(e)) from None
    sites = []
    for s in end_sites:
        assert s.offset is not None  # the parser refuses an End Site without OFFSET
        s.offset.setflags(write=False)
        sites.append((s.parent, s.offset))
    return BvhFile(clip=clip, end_sites=tuple(sites), channels=channels)


def write_bvh(
    clip: Clip,
    path: str | Path,
    *,
    end_sites: tuple[tuple[int, NDArray[np.float64]], ...] | None = None,
    channels: tuple[tuple[str, ...], ...] | None = None,
    decimals: int = 6,
) -> None:
    """Write ``clip`` as a BVH file, atomically (see :func:`format_bvh` for the options)."""
    write_text_atomic(path, format_bvh(clip, end_sites=end_sites, channels=channels, decimals=decimals))


def format_bvh(
    clip: Clip,
    *,
    end_sites: tuple[tuple[int, NDArray[np.float64]], ...] | None = None,
    channels: tuple[tuple[str, ...], ...] | None = None,
    decimals: int = 6,
) -> str:
    """BVH text for ``clip``; deterministic for the same input.

    Joint 0 must be the only root. Joints are written depth-first from it (children in index
    order), which is the clip's own order whenever that is already depth-first. OFFSET is each
    joint's rest offset; rest rotations are not written (BVH has none) — the local rotations are,
    so the animated pose is exact while the file's rest pose is the identity-rotation pose.

    channels: per joint (clip order), the channel names to write, e.g. :attr:`BvhFile.channels`
    to reproduce a file's layout; ``ValueError`` when they cannot hold the joint's motion (a
    translation that differs from the rest offset without position channels, a rotation about an
    axis that has no channel). Default: the root gets ``Xposition Yposition Zposition Zrotation
    Xrotation Yrotation``; other joints ``Zrotation Xrotation Yrotation``, preceded by position
    channels when their translation differs from the rest offset.

    end_sites: ``(parent joint index, offset)`` pairs, e.g. :attr:`BvhFile.end_sites`. Default:
    one per leaf joint, a quarter of the nearest non-zero bone (its own offset or an ancestor's)
    further along that bone's direction, zero-length when every offset up the chain is zero.

    decimals: digits after the point for every number written.
    """
    if not isinstance(decimals, int) or not 0 <= decimals <= 15:
        raise ValueError(f"decimals: expected an integer in 0..15, got {decimals!r}")
    skeleton = clip.skeleton
    parents = [int(p) for p in skeleton.parents]
    if [j for j, p in enumerate(parents) if p < 0] != [0]:
        raise ValueError("skeleton: a BVH file holds one hierarchy; joint 0 must be the only root")
    for name in skeleton.names:
        if not name.strip() or name != name.strip() or "\n" in name or "\r" in name:
            raise ValueError(f"names: {name!r} cannot be written to BVH (empty, padded or multi-line)")
    children: list[list[int]] = [[] for _ in parents]
    depth = [0] * len(parents)
    for j, p in enumerate(parents[1:], start=1):
        children[p].append(j)
        depth[j] = depth[p] + 1  # parents come before children

    tolerance = 0.5 * 10.0**-decimals  # differences that would not survive printing
    local_t = clip.local_translations()
    rest = skeleton.rest_offsets
    moved = np.max(np.abs(local_t - rest), axis=0).max(axis=-1) > tolerance
    chans = _resolve_channels(channels, moved, skeleton.names)
    if not any(chans):
        raise ValueError("channels: a BVH file needs at least one channel")
    sites = _default_end_sites(rest, parents, children) if end_sites is None else _check_end_sites(end_sites, len(parents))

    number = f"%.{decimals}f"

    def rounded(values: NDArray[np.float64]) -> list[Any]:
        # Round before printing so tiny negatives print as 0, not -0.000000.
        return (np.round(values, decimals) + 0.0).tolist()

    def vector(values: NDArray[np.float64]) -> str:
        return " ".join(number % v for v in rounded(values))

    out = ["HIERARCHY"]
    order: list[int] = []
    # Iterative depth-first walk: a long chain must not hit Python's recursion limit.
    todo: list[tuple[int, bool]] = [(0, False)]
    while todo:
        j, closing = todo.pop()
        indent = "\t" * depth[j]
        if closing:
            for offset in (o for p, o in sites if p == j):
                out += [
                    f"{indent}\tEnd Site",
                    f"{indent}\t{{",
                    f"{indent}\t\tOFFSET " + vector(offset),
                    f"{indent}\t}}",
                ]
            out.append(f"{indent}}}")
            continue
        order.append(j)
        out += [
            f"{indent}{'ROOT' if j == 0 else 'JOINT'} {skeleton.names[j]}",
            f"{indent}{{",
            f"{indent}\tOFFSET " + vector(rest[j]),
            f"{indent}\tCHANNELS {len(chans[j])}" + "".join(f" {c}" for c in chans[j]),
        ]
        todo.append((j, True))
        todo.extend((c, False) for c in reversed(children[j]))

    columns = [_channel_columns(clip, local_t, j, chans[j], tolerance) for j in order]
    motion = np.concatenate(columns, axis=1)
    row = " ".join([number] * motion.shape[1])
    out += ["MOTION", f"Frames: {clip.num_frames}", f"Frame Time: {1.0 / clip.fps!r}"]
    out += [row % tuple(r) for r in rounded(motion)]
    return "\n".join(out) + "\n"


def _resolve_channels(
    channels: tuple[tuple[str, ...], ...] | None, moved: NDArray[np.bool_], names: tuple[str, ...]
) -> list[tuple[str, ...]]:
    if channels is None:
        return [DEFAULT_ROOT_CHANNELS if j == 0 or moved[j] else DEFAULT_JOINT_CHANNELS for j in range(len(names))]
    if len(channels) != len(names):
        raise ValueError(f"channels: expected one entry per joint ({len(names)}), got {len(channels)}")
    resolved = []
    for j, chan in enumerate(channels):
        bad = [c for c in chan if c.lower() not in _CANONICAL]
        if bad:
            raise ValueError(f"channels[{j}] ({names[j]!r}): unknown channel name {bad[0]!r}")
        canonical = tuple(_CANONICAL[c.lower()] for c in chan)
        if len(set(canonical)) != len(canonical):
            raise ValueError(f"channels[{j}] ({names[j]!r}): repeated channel in {chan}")
        resolved.append(canonical)
    return resolved


def _channel_columns(clip: Clip, local_t: NDArray[np.float64], j: int, names: tuple[str, ...], tolerance: float) -> NDArray[np.float64]:
    """(F, len(names)) values of joint ``j``'s channels; ``ValueError`` when they cannot hold its motion."""
    joint = clip.skeleton.names[j]
    rot_axes = "".join(c[0] for c in names if c.endswith("rotation"))
    # Decompose in the channel order completed with the missing axes; those angles must be zero.
    order = rot_axes + "".join(a for a in "ZXY" if a not in rot_axes)
    # Imported here: scipy.spatial takes longer to import than reading a clip, and only writing needs it.
    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():
        # Gimbal lock is harmless here: scipy still returns angles that reproduce the rotation.
        warnings.simplefilter("ignore", UserWarning)
        angles = Rotation.from_quat(clip.rotations[:, j]).as_euler(order, degrees=True)
    missing = np.abs(angles[:, len(rot_axes) :])
    if missing.size and missing.max() > tolerance:
        raise ValueError(f"channels for joint {joint!r}: its rotation needs {order[len(rot_axes) :]} rotation channels")
    pos_axes = {_AXIS[c[0]] for c in names if c.endswith("position")}
    drift = np.abs(local_t[:, j] - clip.skeleton.rest_offsets[j]).max(axis=0)
    lost = [a for a in range(3) if a not in pos_axes and drift[a] > tolerance]
    if lost:
        axis = "XYZ"[lost[0]]
        raise ValueError(f"channels for joint {joint!r}: its translation moves along {axis} but has no {axis}position channel")
    cols = [local_t[:, j, _AXIS[c[0]]] if c.endswith("position") else angles[:, rot_axes.index(c[0])] for c in names]
    return np.stack(cols, axis=1) if cols else np.zeros((clip.num_frames, 0))


def _default_end_sites(rest: NDArray[np.float64], parents: list[int], children: list[list[int]]) -> list[tuple[int, NDArray[np.float64]]]:
    sites = []
    for j, kids in enumerate(children):
        if kids:
            continue
        k = j
        while k >= 0 and not np.any(rest[k]):
            k = parents[k]
        sites.append((j, 0.25 * rest[k] if k >= 0 else np.zeros(3)))
    return sites


def _check_end_sites(end_sites: tuple[tuple[int, NDArray[np.float64]], ...], num_joints: int) -> list[tuple[int, NDArray[np.float64]]]:
    checked = []
    for i, (parent, offset) in enumerate(end_sites):
        o = np.asarray(offset, dtype=np.float64)
        if not 0 <= int(parent) < num_joints or o.shape != (3,) or not np.all(np.isfinite(o)):
            raise ValueError(
                f"end_sites[{i}]: expected (joint index in 0..{num_joints - 1}, finite offset (3,)), got ({parent}, shape {o.shape})"
            )
        checked.append((int(parent), o))
    return checked
