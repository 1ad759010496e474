"""``gaitwalk check``: motion-quality numbers for exports and input clips, with CI thresholds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from gaitwalk.cli.common import console, err_console, fail, guarded

if TYPE_CHECKING:
    from gaitwalk.gaitlib.quality import Motion
    from gaitwalk.gaitlib.skeleton import Clip

EXIT_THRESHOLD = 1


def read_any_clip(path: Path, anim: str | None = None, fps: float | None = None) -> Clip:
    """A clip from any file gaitwalk reads (BVH, glTF/GLB, USD), with ``--anim`` as typed."""
    from gaitwalk.io.clips import animation_key, read_clip
    from gaitwalk.io.errors import InputError

    if not path.is_file():
        raise InputError(path, None, "no such file")
    return read_clip(path, animation=animation_key(anim), fps=fps).clip


def load_motion(path: Path, anim: str | None, fps: float | None, up: str | None, scale: str | None) -> Motion:
    """``path`` read and put in Y-up metres (bad ``--up``/``--scale`` or no feet: a one-line error)."""
    from gaitwalk.gaitlib.quality import motion_from_clip
    from gaitwalk.io.errors import InputError

    clip = read_any_clip(path, anim, fps)
    try:
        return motion_from_clip(clip, up=up, scale=_scale(scale))
    except ValueError as exc:
        raise InputError(path, None, str(exc)) from None


def _scale(text: str | None) -> float | str | None:
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        return text


def ideal_positions(trajectory: Path, frames: int, fps: float) -> Any:
    """(F', 2) the trajectory's ground positions at the motion's frame times (F' <= frames)."""
    import numpy as np

    from gaitwalk.api import load_trajectory

    path = load_trajectory(trajectory)
    times = path.times[0] + np.arange(frames) / fps
    # Frames past the path's end would compare with a held end point: stop at the path's end.
    return path.positions_at(times[times <= path.times[-1] + 1e-9])


# (report key, option, unit): every threshold fails when the value is above it.
_LIMITS: tuple[tuple[str, str, str], ...] = (
    ("drift_max_mm", "--max-drift-mm", "mm"),
    ("drift_median_mm", "--max-median-drift-mm", "mm"),
    ("foot_skate", "--max-skate", "m/s"),
    ("skating_ratio", "--max-skating-ratio", "(share of frames)"),
    ("pop_mm", "--max-pop-mm", "mm"),
    ("jerk", "--max-jerk", "m/s³"),
    ("path.max_m", "--max-path-error-m", "m"),
)


def _value(report: dict[str, Any], key: str) -> float | None:
    head, _, tail = key.partition(".")
    value = report.get(head)
    if tail:
        value = None if value is None else value.get(tail)
    return None if value is None else float(value)


@guarded
def check_command(
    files: list[Path] = typer.Argument(..., help="Exports (.glb, .usda/.usdc/.usdz, .bvh) or input clips; several compare side by side."),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation to check, by name or index."),
    fps: float | None = typer.Option(None, "--fps", help="Sampling rate for glTF animations (default 30)."),
    up: str | None = typer.Option(None, "--up", help="The files' up axis (y, z, -z...); inferred from the body if omitted."),
    scale: str | None = typer.Option(
        None, "--scale", help="Metres per file unit, or m, cm, mm, in, cmu; inferred from the legs if omitted."
    ),
    trajectory: Path | None = typer.Option(
        None, "--trajectory", help="The trajectory the motion should follow: adds path, heading and speed errors."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a JSON list of reports (one per file) instead of tables."),
    max_drift_mm: float | None = typer.Option(
        None, "--max-drift-mm", help="Fail (exit 1) if a planted foot slides more than this in a stance."
    ),
    max_median_drift_mm: float | None = typer.Option(None, "--max-median-drift-mm", help="Fail if the median stance drift exceeds this."),
    max_skate: float | None = typer.Option(None, "--max-skate", help="Fail if the height-weighted foot skate exceeds this (m/s)."),
    max_skating_ratio: float | None = typer.Option(None, "--max-skating-ratio", help="Fail if the skating ratio exceeds this (0–1)."),
    max_pop_mm: float | None = typer.Option(None, "--max-pop-mm", help="Fail if a joint pops by more than this on one frame."),
    max_jerk: float | None = typer.Option(None, "--max-jerk", help="Fail if the mean jerk exceeds this (m/s³)."),
    max_path_error_m: float | None = typer.Option(
        None, "--max-path-error-m", help="Fail if the pelvis strays further than this from --trajectory."
    ),
) -> None:
    """Measure foot drift, foot skate, pops, jerk and (with --trajectory) path error.

    Planted drift is how far a foot joint slides on the ground while it is planted (near its floor
    and still), per stance. Foot skate is Zhang et al. 2018's height-weighted foot speed; the
    skating ratio is the share of frames where a foot below 5 cm moves faster than 0.5 m/s. A pop is
    the largest one-frame second difference of a joint above its steady level. Exit code 1 when a
    --max-... threshold is exceeded, 2 on bad input.

    Examples:

      gaitwalk check walk.glb

      gaitwalk check walk.glb ../shared/data/bvh/bandai1_walk_normal_001.bvh

      gaitwalk check walk.usdc --trajectory path.yaml --max-drift-mm 1 --max-pop-mm 50 --json
    """
    from rich.progress import Progress

    from gaitwalk.gaitlib.quality import measure

    if max_path_error_m is not None and trajectory is None:
        raise fail("--max-path-error-m needs --trajectory")
    reports: list[dict[str, Any]] = []
    with Progress(console=err_console, transient=True) as progress:
        task = progress.add_task("checking", total=len(files))
        for path in files:
            progress.update(task, description=f"checking {path.name}")
            motion = load_motion(path, anim, fps, up, scale)
            ideal = None if trajectory is None else ideal_positions(trajectory, len(motion.positions), motion.fps)
            measured = measure(motion, ideal)
            reports.append({"file": str(path), "up_axis": motion.up_axis, "unit": motion.unit, "legs": motion.method, **measured.to_dict()})
            progress.advance(task)

    limits = dict(
        zip(
            (k for k, _, _ in _LIMITS),
            (max_drift_mm, max_median_drift_mm, max_skate, max_skating_ratio, max_pop_mm, max_jerk, max_path_error_m),
            strict=True,
        )
    )
    failures = []
    for report in reports:
        for key, option, unit in _LIMITS:
            limit, value = limits[key], _value(report, key)
            if limit is not None and value is not None and value > limit:
                failures.append(f"{report['file']}: {key} = {value:.4g} {unit} is above {option} {limit:g}")

    if json_out:
        typer.echo(json.dumps(reports, indent=2))
    else:
        _print_tables(reports)
    for line in failures:
        err_console.print(f"[bold red]fail:[/] {line}", soft_wrap=True)
    if failures:
        raise typer.Exit(EXIT_THRESHOLD)


def _print_tables(reports: list[dict[str, Any]]) -> None:
    from rich.table import Table

    with_path = any(r["path"] is not None for r in reports)
    summary = Table(title="motion quality (drift per stance of a planted ankle or toe)", title_justify="left")
    summary.add_column("file", no_wrap=True)
    for header in ("frames", "read as", "stances", "drift median\nmm", "drift max\nmm", "skate\nm/s", "skating\nratio"):
        summary.add_column(header, justify="left" if header == "read as" else "right")
    for header in ("pop mm\n(steady)", "pop at", "jerk\nm/s³"):
        summary.add_column(header, justify="right")
    paths = Table(title="path against --trajectory (pelvis on the ground)", title_justify="left")
    paths.add_column("file", no_wrap=True)
    for header in ("RMS m", "max m", "heading err\nmean / max °", "speed err\nmean / max m/s"):
        paths.add_column(header, justify="right")
    for r in reports:
        cells = [
            Path(r["file"]).name,
            f"{r['frames']} @ {r['fps']:g}",
            f"{r['up_axis']} up, {r['unit']}",
            str(r["stances"]),
            f"{r['drift_median_mm']:.2f}",
            f"{r['drift_max_mm']:.2f}",
            f"{r['foot_skate']:.4f}",
            f"{r['skating_ratio']:.3f}",
            f"{r['pop_mm']:.1f} ({r['pop_steady_mm']:.1f})",
            f"{r['pop_joint']} @ {r['pop_frame']}",
            f"{r['jerk']:.0f}",
        ]
        summary.add_row(*cells)
        if (p := r["path"]) is not None:
            paths.add_row(
                Path(r["file"]).name,
                f"{p['rms_m']:.3f}",
                f"{p['max_m']:.3f}",
                f"{p['heading_mean_deg']:.1f} / {p['heading_max_deg']:.1f}",
                f"{p['speed_mean']:.3f} / {p['speed_max']:.3f}",
            )
    console.print(summary)
    if with_path:
        console.print(paths)

    joints = Table(title="drift per foot joint: stances, median / max mm", title_justify="left")
    joints.add_column("file", no_wrap=True)
    for j in reports[0]["per_joint"]:
        joints.add_column(j["label"], justify="right")
    for r in reports:
        joints.add_row(Path(r["file"]).name, *(f"{j['stances']}: {j['median_mm']:.2f} / {j['max_mm']:.2f}" for j in r["per_joint"]))
    console.print(joints)
    for r in reports:
        for warning in r["warnings"]:
            err_console.print(f"[yellow]warning:[/] {Path(r['file']).name}: {warning}", soft_wrap=True)
