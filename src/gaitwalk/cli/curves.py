"""``gaitwalk curves`` and ``gaitwalk diff``: animation curves as diff-friendly text, and
tolerance-aware comparison of two exports, for regression checks in CI.

The CSV export is long form, one value per line::

    # gaitwalk curves 1
    # source,walk.glb
    # fps,30.0
    # frames,120
    # joint,Hips,-1,0.00000,0.90000,0.00000        (name, parent index, offset; one line per joint)
    joint,channel,frame,value
    Hips,tx,0,0.00000
    ...

Why long form: every line names its joint, channel and frame, so a ``git diff`` hunk says exactly
what changed, and rows are ordered joint, frame, channel, so one changed pose of one joint is one
contiguous hunk of a few lines (a wide row per frame would change a whole 2 kB line for one
value). Time is not repeated on every line: it is ``frame / fps``. Channels and their fixed
decimals are those of :mod:`gaitwalk.gaitlib.curves`. JSON holds the same data, one channel per
line. Both are deterministic and name the source file without its folder, so two exports of the
same clip are byte-identical wherever they were made. ``diff`` reads these exports back too, so a
committed golden ``.csv`` can be compared with a new ``.glb`` within tolerances.
"""

from __future__ import annotations

import enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from gaitwalk.cli.common import console, guarded

if TYPE_CHECKING:
    from gaitwalk.gaitlib.curves import Comparison, Curves

FORMAT_HEADER = "gaitwalk curves 1"
_GLTF_SUFFIXES = (".glb", ".gltf")
_CURVES_SUFFIXES = (".csv", ".json")
_HEADER_CHANNELS = "joint,channel,frame,value"

EXIT_DIFFERENT = 1


class CurvesFormat(str, enum.Enum):
    csv = "csv"
    json = "json"


@guarded
def curves_command(
    file: Path = typer.Argument(..., help="Clip to export: .bvh, .glb, .gltf, .usd, .usda, .usdc or .usdz.", show_default=False),
    output: Path | None = typer.Option(None, "-o", "--output", help="File to write (.csv or .json). Default: CSV on stdout."),
    format: CurvesFormat | None = typer.Option(None, "--format", help="csv or json. Default: from the output suffix, csv on stdout."),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation (name or index), or USD Skeleton prim path."),
    fps: float | None = typer.Option(
        None, "--fps", min=0.001, help="Sampling rate for glTF animations (default 30); BVH and USD have their own."
    ),
) -> None:
    """Write every animated channel of a clip as stable, diff-friendly text.

    Per joint: local translation tx ty tz (root and joints whose translation moves), local
    rotation as quaternion qx qy qz qw and as rotation vector rx ry rz in degrees; one value per
    line, fixed decimals, deterministic. Commit the output and let git show what a change did.

    Examples:

      gaitwalk curves walk.glb -o walk.curves.csv

      gaitwalk curves crowd.usdc --anim /World/Agent_3/Skeleton --format json

      gaitwalk curves walk.bvh | grep '^LeftKnee,qx,'
    """
    from gaitwalk.io.atomic import write_text_atomic
    from gaitwalk.io.errors import InputError

    if format is None:
        suffix = output.suffix.lower() if output is not None else ".csv"
        if suffix not in _CURVES_SUFFIXES:
            raise InputError(
                output, None, f"cannot tell the format from {suffix or 'no suffix'!r}; name it .csv or .json, or pass --format"
            )
        format = CurvesFormat(suffix[1:])
    curves = load_curves(file, anim=anim, fps=fps)
    text = format_json(curves) if format is CurvesFormat.json else format_csv(curves)
    if output is None:
        typer.echo(text, nl=False)
    else:
        write_text_atomic(output, text)
        typer.echo(f"wrote {output}: {curves.num_joints} joints, {curves.num_frames} frames at {curves.fps:g} fps", err=True)


@guarded
def diff_command(
    a: Path = typer.Argument(..., help="First clip or curves export (.bvh .glb .gltf .usd* .csv .json).", show_default=False),
    b: Path = typer.Argument(..., help="Second clip or curves export.", show_default=False),
    abs_tol: float = typer.Option(1e-5, "--abs-tol", min=0.0, help="Tolerance for translations and positions, in metres (file units)."),
    angle_tol: float = typer.Option(1e-3, "--angle-tol", min=0.0, help="Tolerance for rotations, in degrees."),
    world: bool = typer.Option(False, "--world", help="Compare world positions and orientations instead of local channels."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON instead of a table."),
    top: int = typer.Option(20, "--top", min=0, help="How many of the largest differences to list (0: all)."),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation (name or index), or USD Skeleton prim path, for both files."),
    fps: float | None = typer.Option(
        None, "--fps", min=0.001, help="Sampling rate for glTF files. Default: the other file's rate, else 30."
    ),
) -> None:
    """Compare two exports channel by channel; exit 1 when they differ beyond tolerance.

    Local mode compares each joint's full local transform (translation distance, rotation angle;
    q and -q are the same rotation), which is the same in every format. --world compares world
    positions and orientations, for files whose hierarchies differ. Joints are matched by name.
    Exit codes: 0 equal within tolerance, 1 different (values, frame counts, frame rates or
    joints), 2 unreadable input.

    Examples:

      gaitwalk diff walk.glb walk.usdc

      gaitwalk diff golden.curves.csv walk.glb --angle-tol 0.01

      gaitwalk diff walk.bvh walk.glb --world --json
    """
    from gaitwalk.gaitlib.curves import compare

    # Files with their own frame rate first, so a glTF can be sampled at the other file's rate.
    first, second = sorted((a, b), key=lambda p: p.suffix.lower() in _GLTF_SUFFIXES)
    loaded = {first: load_curves(first, anim=anim, fps=fps)}
    loaded[second] = load_curves(second, anim=anim, fps=fps if fps is not None else _own_rate(loaded[first], first))
    curves_a, curves_b = loaded[a], loaded[b]
    result = compare(curves_a, curves_b, abs_tol=abs_tol, angle_tol_deg=angle_tol, world=world)
    shown = result.channels if top == 0 else result.channels[:top]
    if json_out:
        import json

        typer.echo(json.dumps(_report(result, (a, curves_a), (b, curves_b), shown), indent=2))
    else:
        _print_table(result, a, b, shown)
    if not result.equal:
        raise typer.Exit(EXIT_DIFFERENT)


def _own_rate(curves: Curves, path: Path) -> float | None:
    return None if path.suffix.lower() in _GLTF_SUFFIXES else curves.fps


def load_curves(path: Path, *, anim: str | None = None, fps: float | None = None) -> Curves:
    """The curves of a clip file, or of a curves export (.csv / .json) read back.

    anim: glTF animation name or index (digits mean an index), or the USD Skeleton prim path.
    fps: the glTF sampling rate; BVH, USD and curves files carry their own.
    """
    from gaitwalk.gaitlib.curves import channel_table
    from gaitwalk.io.errors import InputError

    suffix = path.suffix.lower()
    if suffix in _CURVES_SUFFIXES:
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(path, None, f"cannot read file: {getattr(e, 'strerror', None) or e}") from None
        return parse_json(text, path) if suffix == ".json" else parse_csv(text, path)
    from gaitwalk.io.clips import animation_key, read_clip

    return channel_table(read_clip(path, animation=animation_key(anim), fps=fps).clip, source=path.name)


# --- text formats ----------------------------------------------------------------------------


def _numbers(values: Any, decimals: int) -> list[str]:
    import numpy as np

    # Rounding first and adding 0.0 turns -0.0 into 0.0, so tiny negatives never print as -0.000.
    return [f"{v:.{decimals}f}" for v in (np.round(values, decimals) + 0.0).tolist()]


def _csv_line(fields: list[str]) -> str:
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(fields)
    return buf.getvalue()


def _joint_fields(curves: Curves) -> list[list[str]]:
    """Per joint: name, parent index and its offset with translation decimals."""
    from gaitwalk.gaitlib.curves import TRANSLATION_DECIMALS

    return [
        [name, str(int(curves.parents[j])), *_numbers(curves.rest_offsets[j], TRANSLATION_DECIMALS)] for j, name in enumerate(curves.names)
    ]


def format_csv(curves: Curves) -> str:
    """The long-form CSV export of ``curves`` (see the module docstring)."""
    lines = [f"# {FORMAT_HEADER}\n"]
    lines += ["# " + _csv_line(row) for row in (["source", curves.source], ["fps", repr(curves.fps)], ["frames", str(curves.num_frames)])]
    lines += ["# " + _csv_line(["joint", *fields]) for fields in _joint_fields(curves)]
    lines.append(_HEADER_CHANNELS + "\n")
    by_joint: dict[int, list[tuple[str, list[str]]]] = {}
    for j, channel, decimals, values in curves.columns():
        by_joint.setdefault(j, []).append((channel, _numbers(values, decimals)))
    for j, channels in by_joint.items():
        name = _csv_line([curves.names[j]])[:-1]  # quoted when the name holds a comma or a quote
        for f in range(curves.num_frames):
            lines += [f"{name},{channel},{f},{values[f]}\n" for channel, values in channels]
    return "".join(lines)


def format_json(curves: Curves) -> str:
    """The JSON export of ``curves``: the CSV's data, one joint or channel per line."""
    import json

    joints = [
        f'{{"name": {json.dumps(name)}, "parent": {parent}, "offset": [{", ".join(offset)}]}}'
        for name, parent, *offset in _joint_fields(curves)
    ]
    channels = [
        f'{{"joint": {json.dumps(curves.names[j])}, "channel": "{channel}", "values": [{", ".join(_numbers(values, decimals))}]}}'
        for j, channel, decimals, values in curves.columns()
    ]
    head = [
        f'"format": "{FORMAT_HEADER}"',
        f'"source": {json.dumps(curves.source)}',
        f'"fps": {curves.fps!r}',
        f'"frames": {curves.num_frames}',
    ]
    return "{\n" + ",\n".join(head) + ',\n"joints": [\n' + ",\n".join(joints) + '\n],\n"channels": [\n' + ",\n".join(channels) + "\n]\n}\n"


def _assemble(
    path: Path, where: str, fps: float, frames: int, joints: list[tuple[str, int, list[float]]], values: dict[tuple[int, str], Any]
) -> Curves:
    """Curves from a parsed export; ``values`` maps (joint index, channel) to (frames,) arrays."""
    import numpy as np

    from gaitwalk.gaitlib.curves import QUATERNION_CHANNELS, TRANSLATION_CHANNELS, Curves, canonical_rotations
    from gaitwalk.io.errors import InputError

    if not (np.isfinite(fps) and fps > 0) or frames < 1:
        raise InputError(path, where, f"fps must be positive and frames at least 1, got fps {fps!r}, frames {frames!r}")
    if not joints:
        raise InputError(path, where, "no joints listed")
    names = [j[0] for j in joints]
    offsets = np.array([j[2] for j in joints], dtype=np.float64)
    translations = np.broadcast_to(offsets, (frames, len(joints), 3)).copy()
    rotations = np.empty((frames, len(joints), 4))
    translated = np.zeros(len(joints), dtype=bool)
    for j, name in enumerate(names):
        have_t = [(j, c) in values for c in TRANSLATION_CHANNELS]
        if any(have_t) and not all(have_t):
            raise InputError(path, where, f"joint {name!r} has only some of the channels tx ty tz")
        missing = [c for c in QUATERNION_CHANNELS if (j, c) not in values]
        if missing:
            raise InputError(path, where, f"joint {name!r} has no {missing[0]} channel")
        translated[j] = all(have_t)
        if translated[j]:
            translations[:, j] = np.stack([values[j, c] for c in TRANSLATION_CHANNELS], axis=-1)
        rotations[:, j] = np.stack([values[j, c] for c in QUATERNION_CHANNELS], axis=-1)
    norms = np.linalg.norm(rotations, axis=-1)
    if not (np.all(np.isfinite(rotations)) and np.all(np.isfinite(translations))) or np.any(np.abs(norms - 1.0) > 1e-3):
        raise InputError(path, where, "quaternions must be finite and unit length, translations finite")
    parents = np.array([j[1] for j in joints], dtype=np.int64)
    if np.any((parents >= np.arange(len(joints))) | (parents < -1)):
        raise InputError(path, where, "every joint's parent index must be -1 or an earlier joint")
    try:
        return Curves(tuple(names), parents, fps, translations, canonical_rotations(rotations), offsets, translated, path.name)
    except ValueError as e:
        raise InputError(path, where, str(e)) from None


def parse_csv(text: str, path: Path) -> Curves:
    """Read back :func:`format_csv` output; bad input raises InputError naming the line."""
    import csv

    import numpy as np

    from gaitwalk.io.errors import InputError

    lines = text.splitlines()
    if not lines or lines[0] != f"# {FORMAT_HEADER}":
        raise InputError(path, "line 1", f"not a gaitwalk curves file (expected '# {FORMAT_HEADER}')")
    try:
        start = lines.index(_HEADER_CHANNELS) + 1
    except ValueError:
        raise InputError(path, None, f"no '{_HEADER_CHANNELS}' line") from None
    meta: dict[str, str] = {}
    joints: list[tuple[str, int, list[float]]] = []
    # Header lines are '# ' plus a CSV row; after the column line every line is data, so a joint
    # whose name starts with '#' cannot be mistaken for a comment.
    for number, line in enumerate(lines[1 : start - 1], start=2):
        if not line.startswith("# "):
            raise InputError(path, f"line {number}", "header lines start with '# '")
        row = next(csv.reader([line[2:]]), [])
        try:
            if row and row[0] == "joint":
                if len(row) != 6:
                    raise ValueError("expected joint, name, parent, ox, oy, oz")
                joints.append((row[1], int(row[2]), [float(v) for v in row[3:6]]))
            elif row and row[0] in ("source", "fps", "frames"):
                meta[row[0]] = row[1]
        except (ValueError, IndexError) as e:
            raise InputError(path, f"line {number}", f"malformed header line ({e})") from None
    rows = []
    for number, row in enumerate(csv.reader(lines[start:]), start=start + 1):
        if len(row) != 4:
            raise InputError(path, f"line {number}", f"expected 4 fields ({_HEADER_CHANNELS}), got {len(row)}")
        rows.append((number, row))
    try:
        fps, frames = float(meta["fps"]), int(meta["frames"])
    except (KeyError, ValueError) as e:
        raise InputError(path, "header", f"needs '# fps,<number>' and '# frames,<count>' lines ({e})") from None
    index = {name: j for j, (name, _, _) in enumerate(joints)}
    values: dict[tuple[int, str], Any] = {}
    seen: dict[tuple[int, str], Any] = {}
    for number, (name, channel, frame_text, value_text) in rows:
        where = f"line {number}"
        if name not in index:
            raise InputError(path, where, f"joint {name!r} is not listed in the header")
        try:
            frame, value = int(frame_text), float(value_text)
        except ValueError:
            raise InputError(path, where, f"frame and value must be numbers, got {frame_text!r}, {value_text!r}") from None
        if not 0 <= frame < frames:
            raise InputError(path, where, f"frame {frame} outside 0..{frames - 1}")
        key = (index[name], channel)
        if key not in values:
            values[key] = np.full(frames, np.nan)
            seen[key] = np.zeros(frames, dtype=bool)
        if seen[key][frame]:
            raise InputError(path, where, f"{name}.{channel} frame {frame} given twice")
        values[key][frame], seen[key][frame] = value, True
    for (j, channel), got in seen.items():
        if not got.all():
            raise InputError(path, None, f"{joints[j][0]}.{channel} has no value for frame {int(np.argmin(got))}")
    return _assemble(path, "header", fps, frames, joints, values)


def parse_json(text: str, path: Path) -> Curves:
    """Read back :func:`format_json` output; bad input raises InputError naming the JSON pointer."""
    import json

    import numpy as np

    from gaitwalk.io.errors import InputError

    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(path, f"line {e.lineno}", f"invalid JSON: {e.msg}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT_HEADER:
        raise InputError(path, "/format", f"not a gaitwalk curves file (expected format {FORMAT_HEADER!r})")
    where = "/"
    try:
        joints = []
        for k, joint in enumerate(doc["joints"]):
            where = f"/joints/{k}"
            joints.append((str(joint["name"]), int(joint["parent"]), [float(v) for v in joint["offset"]]))
        index = {name: j for j, (name, _, _) in enumerate(joints)}
        frames = int(doc["frames"])
        values: dict[tuple[int, str], Any] = {}
        for k, channel in enumerate(doc["channels"]):
            where = f"/channels/{k}"
            data = np.asarray(channel["values"], dtype=np.float64)
            if data.shape != (frames,):
                raise ValueError(f"expected {frames} values, got shape {data.shape}")
            values[index[channel["joint"]], str(channel["channel"])] = data
        where = "/fps"
        fps = float(doc["fps"])
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise InputError(path, where, f"malformed curves ({type(e).__name__}: {e})") from None
    return _assemble(path, "/", fps, frames, joints, values)


# --- diff output -----------------------------------------------------------------------------


def _delta_text(delta: float, unit: str) -> str:
    return f"{delta:.4g} {'°' if unit == 'deg' else unit}"


def _print_table(result: Comparison, a: Path, b: Path, shown: Any) -> None:
    from rich.table import Table

    mode = "world positions and orientations" if result.world else "local channels"
    for problem in result.problems:
        console.print(f"[yellow]{problem}[/]", soft_wrap=True)
    if shown:
        table = Table(title=f"{a.name} vs {b.name}: largest differences in {mode}", title_justify="left")
        for column in ("joint", "channel", "frame", "delta", "tolerance", "frames over"):
            table.add_column(column, overflow="fold", justify="left" if column in ("joint", "channel") else "right")
        for c in shown:
            style = "bold red" if c.over else None
            table.add_row(
                c.joint,
                c.channel,
                str(c.frame),
                _delta_text(c.delta, c.unit),
                _delta_text(c.tolerance, c.unit),
                str(c.frames_over),
                style=style,
            )
        console.print(table)
    largest = (
        f"largest {_delta_text(result.max_delta('m'), 'm')}, {_delta_text(result.max_delta('deg'), 'deg')} over {result.frames} frames"
    )
    if result.equal:
        console.print(f"[bold green]equal[/] within {result.abs_tol:g} m and {result.angle_tol_deg:g}° ({largest})")
    else:
        over = len(result.over)
        why = f"{over} channel(s) over tolerance" if over else "structure differs"
        console.print(f"[bold red]different[/]: {why}; {len(result.problems)} structural problem(s) ({largest})")


def _report(result: Comparison, a: tuple[Path, Curves], b: tuple[Path, Curves], shown: Any) -> dict[str, Any]:
    def side(path: Path, curves: Curves) -> dict[str, Any]:
        return {"file": str(path), "fps": curves.fps, "frames": curves.num_frames, "joints": curves.num_joints}

    return {
        "equal": result.equal,
        "mode": "world" if result.world else "local",
        "a": side(*a),
        "b": side(*b),
        "frames_compared": result.frames,
        "tolerances": {"abs_m": result.abs_tol, "angle_deg": result.angle_tol_deg},
        "max_delta": {"m": result.max_delta("m"), "deg": result.max_delta("deg")},
        "channels_over": len(result.over),
        "problems": list(result.problems),
        "channels": [
            {
                "joint": c.joint,
                "channel": c.channel,
                "frame": c.frame,
                "delta": c.delta,
                "unit": c.unit,
                "tolerance": c.tolerance,
                "frames_over": c.frames_over,
            }
            for c in shown
        ],
    }
