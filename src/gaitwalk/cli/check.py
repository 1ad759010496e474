"""``gaitwalk check``: motion-quality numbers for exports and input clips, with CI thresholds."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from gaitwalk.cli.common import console, err_console, fail, guarded

if TYPE_CHECKING:
    from rich.console import Console

    from gaitwalk.gaitlib.quality import Motion, ReferenceWalk
    from gaitwalk.gaitlib.skeleton import Clip
    from gaitwalk.gaitlib.terrain import Terrain
    from gaitwalk.io.clips import LoadedClip

EXIT_THRESHOLD = 1


def read_any(path: Path, anim: str | None = None, fps: float | None = None) -> LoadedClip:
    """Any file gaitwalk reads (BVH, glTF/GLB, USD) as read, with ``--anim`` as typed."""
    from gaitwalk.io.clips import animation_key, read_clip
    from gaitwalk.io.errors import InputError

    if not path.is_file():
        raise InputError(path, None, "no such file")
    return read_clip(path, animation=animation_key(anim), fps=fps)


def read_any_clip(path: Path, anim: str | None = None, fps: float | None = None) -> Clip:
    """The clip of :func:`read_any`."""
    return read_any(path, anim, fps).clip


def end_sites(path: Path) -> dict[str, Any]:
    """A BVH's End Site offsets by joint name (a toe's is its tip); none for other formats."""
    if path.suffix.lower() != ".bvh":
        return {}
    from gaitwalk.io.bvh import read_bvh

    bvh = read_bvh(path)
    return {bvh.clip.skeleton.names[j]: offset for j, offset in bvh.end_sites}


def load_motion(
    path: Path, anim: str | None, fps: float | None, up: str | None, scale: str | None, reference: ReferenceWalk | None = None
) -> Motion:
    """``path`` read and put in Y-up metres (bad ``--up``/``--scale`` or no feet: a one-line error).
    reference: the walk it was synthesised from, whose End Sites (metres) stand in where the file
    has none of its own (a walk synthesised from a BVH), and whose virtual feet it is measured at."""
    from gaitwalk.gaitlib.quality import ANALYSIS_FPS, motion_from_clip
    from gaitwalk.io.errors import InputError

    # A glTF is measured at the rate walks are measured at, read there from its keys (not at a
    # 24 fps key rate, which the analysis would resample along chords).
    clip = read_any_clip(path, anim, ANALYSIS_FPS if fps is None else fps)
    try:
        tips_m, feet_m = (None, None) if reference is None else (reference.tips_m, reference.feet_m)
        return motion_from_clip(clip, up=up, scale=_scale(scale), end_sites=end_sites(path), tips_m=tips_m, feet_m=feet_m)
    except ValueError as exc:
        raise InputError(path, None, str(exc)) from None


def load_reference(path: Path, anim: str | None, fps: float | None) -> ReferenceWalk:
    """The walk ``path`` holds, as ``synth --clip`` would prepare it, with the take's other
    sub-frame phases for its swing apex (see :func:`gaitwalk.gaitlib.quality.reference_walk`)."""
    from gaitwalk.gaitlib.prep import PrepareError
    from gaitwalk.gaitlib.quality import reference_walk
    from gaitwalk.io.clips import animation_key, reference_phases
    from gaitwalk.io.errors import InputError

    loaded = read_any(path, anim, fps)
    try:
        phases, keyed = reference_phases(loaded, animation_key(anim), fps)
        return reference_walk(loaded.clip, end_sites=end_sites(path), phases=phases, keyed_phases=keyed)
    except PrepareError as exc:
        raise InputError(path, None, f"no walk to compare with ({exc})") from None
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


@dataclass(frozen=True)
class Limit:
    """A ``--max-...`` threshold: the report value it bounds (``key``, or ``reference_key`` when
    checked against --reference), its unit, and whether it only means something with --reference."""

    option: str
    key: str | None
    unit: str
    help: str
    reference_key: str | None = None

    @property
    def needs_reference(self) -> bool:
        return self.key is None

    def value_key(self, with_reference: bool) -> str:
        return self.reference_key if with_reference and self.reference_key else self.key or ""


LIMITS: tuple[Limit, ...] = (
    Limit("--max-drift-mm", "drift_max_mm", "mm", "Fail (exit 1) if a planted foot slides more than this in a stance."),
    Limit("--max-median-drift-mm", "drift_median_mm", "mm", "Fail if the median stance drift exceeds this."),
    Limit("--max-skate", "foot_skate", "m/s", "Fail if the height-weighted foot skate exceeds this (m/s)."),
    Limit("--max-skating-ratio", "skating_ratio", "(share of frames)", "Fail if the skating ratio exceeds this (0-1)."),
    Limit("--max-pop-mm", "pop_mm", "mm", "Fail if a joint pops by more than this on one frame."),
    Limit("--max-jerk", "jerk", "m/s³", "Fail if the mean jerk exceeds this (m/s³)."),
    Limit("--max-path-error-m", "path.max_m", "m", "Fail if the pelvis strays further than this from --trajectory."),
    Limit(
        "--max-planted-drift-mm",
        "fidelity.planted_drift_mm",
        "mm",
        "Fail if an ankle or toe drifts more than this over the interior frames of a contact.",
    ),
    Limit(
        "--max-penetration-mm",
        "fidelity.penetration_mm",
        "mm",
        "Fail if a foot joint dips more than this below where it stands (with --reference: more than the reference's does).",
        reference_key="reference.penetration_excess_mm",
    ),
    Limit(
        "--max-pop-ratio", "fidelity.pop_ratio", "", "Fail if the largest second difference exceeds this multiple of their 99th percentile."
    ),
    Limit(
        "--max-knee-accel-ratio",
        None,
        "",
        "Fail if the knee's peak acceleration exceeds this multiple of the reference's (x (v/v_ref)² when faster).",
        "reference.knee_accel_ratio",
    ),
    Limit(
        "--max-pelvis-drop-cm",
        None,
        "cm",
        "Fail if the pelvis gets lower than the reference's lowest by more than this.",
        "reference.pelvis_drop_cm",
    ),
    Limit(
        "--max-knee-overextension-deg",
        None,
        "°",
        "Fail if a knee straightens past the reference's least flexion by more than this.",
        "reference.knee_overextension_deg",
    ),
    Limit(
        "--max-knee-pinned-share",
        None,
        "(share of frames)",
        "Fail if a knee sits at full extension on more than this share of frames where the reference's never does.",
        "reference.knee_pinned_share",
    ),
    Limit(
        "--max-toe-clearance-deficit-mm",
        None,
        "mm",
        "Fail if the swing toe clears the floor by this much less than the reference's at mid-swing.",
        "reference.toe_clearance_deficit_mm",
    ),
    Limit(
        "--max-swing-height-deficit-mm",
        None,
        "mm",
        "Fail if the swing toe peaks this much lower than the reference's, on a leg whose reference swing has no mid-swing trough.",
        "reference.swing_height_deficit_mm",
    ),
)


def _value(report: dict[str, Any], key: str) -> float | None:
    head, _, tail = key.partition(".")
    value = report.get(head)
    if tail:
        value = None if value is None else value.get(tail)
    return None if value is None else float(value)


def _positive(option: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise fail(f"{option}: expected a positive number, got {text!r}")
    return value


def _threshold_option(limit: Limit) -> Any:
    return typer.Option(None, limit.option, help=limit.help, metavar="NUMBER", show_default=False)


@guarded
def check_command(
    files: list[Path] = typer.Argument(..., help="Exports (.glb, .usda/.usdc/.usdz, .bvh) or input clips; several compare side by side."),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation to check, by name or index."),
    fps: float | None = typer.Option(
        None, "--fps", help="Sampling rate for glTF animations (default 30; a --reference clip is read as synth --clip reads it)."
    ),
    up: str | None = typer.Option(None, "--up", help="The files' up axis (y, z, -z...); inferred from the body if omitted."),
    scale: str | None = typer.Option(
        None, "--scale", help="Metres per file unit, or m, cm, mm, in, cmu; inferred from the legs if omitted."
    ),
    trajectory: Path | None = typer.Option(
        None, "--trajectory", help="The trajectory the motion should follow: adds path, heading and speed errors."
    ),
    reference: Path | None = typer.Option(
        None, "--reference", help="The clip the files were synthesised from: compares them with its walk (prepare's window)."
    ),
    reference_anim: str | None = typer.Option(None, "--reference-anim", help="glTF animation of --reference, by name or index."),
    terrain: Path | None = typer.Option(
        None, "--terrain", help="The ground the motion walks on (as synth --terrain): foot heights and contacts are measured above it."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a JSON list of reports (one per file) instead of tables."),
    max_drift_mm: str | None = _threshold_option(LIMITS[0]),
    max_median_drift_mm: str | None = _threshold_option(LIMITS[1]),
    max_skate: str | None = _threshold_option(LIMITS[2]),
    max_skating_ratio: str | None = _threshold_option(LIMITS[3]),
    max_pop_mm: str | None = _threshold_option(LIMITS[4]),
    max_jerk: str | None = _threshold_option(LIMITS[5]),
    max_path_error_m: str | None = _threshold_option(LIMITS[6]),
    max_planted_drift_mm: str | None = _threshold_option(LIMITS[7]),
    max_penetration_mm: str | None = _threshold_option(LIMITS[8]),
    max_pop_ratio: str | None = _threshold_option(LIMITS[9]),
    max_knee_accel_ratio: str | None = _threshold_option(LIMITS[10]),
    max_pelvis_drop_cm: str | None = _threshold_option(LIMITS[11]),
    max_knee_overextension_deg: str | None = _threshold_option(LIMITS[12]),
    max_knee_pinned_share: str | None = _threshold_option(LIMITS[13]),
    max_toe_clearance_deficit_mm: str | None = _threshold_option(LIMITS[14]),
    max_swing_height_deficit_mm: str | None = _threshold_option(LIMITS[15]),
) -> None:
    """Measure foot drift, skate, penetration, knee lock, knee acceleration, pelvis height, pops,
    jerk, stands, starts and stops, and (with --trajectory) path and stop error; with --reference,
    against the clip a walk came from; with --terrain, above the ground it walked on.

    Planted drift is how far a foot joint slides on the ground while planted, per stance; interior
    drift counts only the frames a joint and its neighbours stand within 3 mm of the height it
    stands at. Penetration is how far a foot joint dips below that height. Knee flexion is the
    angle between thigh and shin (0 = straight). Accelerations and pop ratios (the largest
    per-frame second difference over their 99th percentile) are read at 30 fps samples. A stand is
    half a second or more with the pelvis and the feet slower than 2 cm/s; steps to stop count the landings
    from the last frame at 80 % of the walking speed; stop error is from the nearest point where
    the trajectory rests. Exit code 1
    when a --max-... threshold is exceeded, 2 on bad input.

    Examples:

      gaitwalk check walk.glb

      gaitwalk check walk.glb ../shared/data/bvh/bandai1_walk_normal_001.bvh

      gaitwalk check walk.glb --reference clip.bvh --max-penetration-mm 1 --max-knee-accel-ratio 1.5 --max-pelvis-drop-cm 3

      gaitwalk check walk.usdc --trajectory path.yaml --max-drift-mm 1 --max-pop-ratio 3 --json

      gaitwalk check stairs.glb --terrain examples/terrain/strip.glb --max-penetration-mm 5
    """
    from rich.progress import Progress

    from gaitwalk.io.errors import InputError

    given = (
        max_drift_mm, max_median_drift_mm, max_skate, max_skating_ratio, max_pop_mm, max_jerk, max_path_error_m, max_planted_drift_mm,
        max_penetration_mm, max_pop_ratio, max_knee_accel_ratio, max_pelvis_drop_cm, max_knee_overextension_deg, max_knee_pinned_share,
        max_toe_clearance_deficit_mm, max_swing_height_deficit_mm,
    )  # fmt: skip
    limits = {limit.option: _positive(limit.option, text) for limit, text in zip(LIMITS, given, strict=True) if text is not None}
    if "--max-path-error-m" in limits and trajectory is None:
        raise fail("--max-path-error-m: needs --trajectory")
    for limit in LIMITS:
        if limit.needs_reference and limit.option in limits and reference is None:
            raise fail(f"{limit.option}: needs --reference")
    ref = load_reference(reference, reference_anim, fps) if reference is not None else None
    ground = None
    if terrain is not None:
        from gaitwalk.io.terrain_file import load_terrain

        ground = load_terrain(terrain)
    if ref is not None and reference is not None:
        for warning in ref.motion.warnings:
            err_console.print(f"[yellow]warning:[/] {reference.name}: {warning}", soft_wrap=True)
    reports: list[dict[str, Any]] = []
    problem: InputError | None = None
    # A bad file ends the run after the progress bar is gone, and off a terminal there is none: the error is the one line printed.
    with Progress(console=err_console, transient=True, disable=not err_console.is_terminal) as progress:
        task = progress.add_task("checking", total=len(files))
        for path in files:
            progress.update(task, description=f"checking {path.name}")
            try:
                reports.append(_report(path, anim, fps, up, scale, trajectory, reference, ref, ground))
            except InputError as exc:
                problem = exc
                break
            progress.advance(task)
    if problem is not None:
        raise problem

    failures = []
    for report in reports:
        for limit in LIMITS:
            bound = limits.get(limit.option)
            key = limit.value_key(ref is not None)
            value = _value(report, key)
            if bound is not None and value is not None and value > bound:
                unit = f" {limit.unit}" if limit.unit else ""
                failures.append(f"{report['file']}: {key} = {value:.4g}{unit} is above {limit.option} {bound:g}")

    if json_out:
        typer.echo(json.dumps(reports, indent=2))
    else:
        print_reports(reports, console)
    for line in failures:
        err_console.print(f"[bold red]fail:[/] {line}", soft_wrap=True)
    if failures:
        raise typer.Exit(EXIT_THRESHOLD)


def _report(
    path: Path,
    anim: str | None,
    fps: float | None,
    up: str | None,
    scale: str | None,
    trajectory: Path | None,
    reference: Path | None,
    ref: ReferenceWalk | None,
    ground: Terrain | None = None,
) -> dict[str, Any]:
    from dataclasses import replace

    from gaitwalk.gaitlib.quality import measure, same_skeleton
    from gaitwalk.io.errors import InputError

    motion = load_motion(path, anim, fps, up, scale, ref)
    if ground is not None:
        motion = replace(motion, ground=ground.height)
    if ref is not None and reference is not None and (problem := same_skeleton(motion, ref.motion, path.name)) is not None:
        raise InputError(reference, None, problem)
    ideal = None if trajectory is None else ideal_positions(trajectory, len(motion.positions), motion.fps)
    measured = measure(motion, ideal, reference=ref)
    return {"file": str(path), "up_axis": motion.up_axis, "unit": motion.unit, "legs": motion.method, **measured.to_dict()}


# --- tables that fit an 80-column terminal ---------------------------------------------------------


def _fmt(value: float | None, digits: int = 1) -> str:
    # + 0.0 turns the -0.0 of a rounded tiny negative into 0.0.
    return "-" if value is None else f"{round(value, digits) + 0.0:.{digits}f}"


def _per_leg(values: list[Any], digits: int = 1) -> str:
    return " / ".join(_fmt(v, digits) for v in values) if values else "-"


# (metric, unit, the value of a report as text); the reference's own values come from its Fidelity.
_Row = tuple[str, str, Callable[[dict[str, Any]], str]]

_SUMMARY_ROWS: tuple[_Row, ...] = (
    ("frames", "", lambda r: f"{r['frames']} @ {r['fps']:g} fps"),
    ("read as", "", lambda r: f"{r['up_axis']} up, {r['unit']}"),
    ("stances", "", lambda r: str(r["stances"])),
    ("drift median", "mm", lambda r: f"{r['drift_median_mm']:.2f}"),
    ("drift max", "mm", lambda r: f"{r['drift_max_mm']:.2f}"),
    ("foot skate", "m/s", lambda r: f"{r['foot_skate']:.4f}"),
    ("skating ratio", "", lambda r: f"{r['skating_ratio']:.3f}"),
    ("pop (steady)", "mm", lambda r: f"{r['pop_mm']:.1f} ({r['pop_steady_mm']:.1f})"),
    ("pop at", "", lambda r: f"{r['pop_joint']} @ {r['pop_frame']}"),
    ("jerk", "m/s³", lambda r: f"{r['jerk']:.0f}"),
)
_FIDELITY_ROWS: tuple[_Row, ...] = (
    ("walking speed", "m/s", lambda f: f"{f['speed']:.2f}"),
    ("planted drift (interior)", "mm", lambda f: f"{f['planted_drift_mm']:.2f}"),
    ("penetration", "mm", lambda f: f"{f['penetration_mm']:.1f}"),
    ("toe clearance L / R", "mm", lambda f: _per_leg(f["toe_clearance_mm"])),
    ("swing height L / R", "mm", lambda f: _per_leg(f["swing_height_mm"])),
    ("knee min L / R", "°", lambda f: _per_leg([k["min_deg"] for k in f["knees"]])),
    ("knee max L / R", "°", lambda f: _per_leg([k["max_deg"] for k in f["knees"]])),
    ("knee at its min L / R", "share", lambda f: _per_leg([k["at_min_share"] for k in f["knees"]], 2)),
    ("knee straight L / R", "share", lambda f: _per_leg([k["straight_share"] for k in f["knees"]], 2)),
    ("knee peak accel", "m/s²", lambda f: f"{f['knee_accel']:.0f}"),
    ("pop ratio", "", lambda f: f"{f['pop_ratio']:.2f}"),
    ("pelvis lowest / mean", "cm", lambda f: f"{f['pelvis_lowest_m'] * 100:.1f} / {f['pelvis_mean_m'] * 100:.1f}"),
)
_COMPARISON_ROWS: tuple[_Row, ...] = (
    ("speed / reference's", "", lambda c: f"{c['speed_ratio']:.2f}"),
    ("penetration beyond ref.", "mm", lambda c: _fmt(c["penetration_excess_mm"])),
    ("toe clearance deficit", "mm", lambda c: _fmt(c["toe_clearance_deficit_mm"])),
    ("swing height deficit", "mm", lambda c: _fmt(c["swing_height_deficit_mm"])),
    ("knee past ref.'s min", "°", lambda c: _fmt(c["knee_overextension_deg"])),
    ("knee pinned straight", "share", lambda c: f"{c['knee_pinned_share']:.2f}"),
    ("knee curve RMS / max", "°", lambda c: f"{_fmt(c['knee_curve_rms_deg'])} / {_fmt(c['knee_curve_max_deg'])} ({c['cycles']} cycles)"),
    ("knee accel / ref.'s", "", lambda c: f"{c['knee_accel_ratio']:.2f} (raw {c['knee_accel_raw_ratio']:.2f})"),
    ("pelvis drop below ref.", "cm", lambda c: _fmt(c["pelvis_drop_cm"])),
)


def _swing_deficits(comparison: dict[str, Any]) -> str:
    """The toe clearance deficit and, where a leg is compared by its swing apex instead, that one marked so."""
    trough, apex = comparison["toe_clearance_deficit_mm"], comparison["swing_height_deficit_mm"]
    shown = [_fmt(trough)] if trough is not None else []
    shown += [f"{_fmt(apex)} apex"] if apex is not None else []
    return ", ".join(shown) or _fmt(None)


_PATH_ROWS: tuple[_Row, ...] = (
    ("path RMS / max", "m", lambda p: f"{p['rms_m']:.3f} / {p['max_m']:.3f}"),
    ("heading err mean / max", "°", lambda p: f"{p['heading_mean_deg']:.1f} / {p['heading_max_deg']:.1f}"),
    ("speed err mean / max", "m/s", lambda p: f"{p['speed_mean']:.3f} / {p['speed_max']:.3f}"),
)


_STANDING_ROWS: tuple[_Row, ...] = (
    ("stands / starts / stops", "", lambda t: f"{t['stands']} / {t['starts']} / {t['stops']}"),
    ("steps to stop", "", lambda t: ", ".join(str(n) for n in t["steps_to_stop"]) or "-"),
    ("stop error", "m", lambda t: "-" if not t["stop_error_m"] else ", ".join(f"{e:.3f}" for e in t["stop_error_m"])),
    ("standing: feet move", "mm", lambda t: f"{t['feet_still_mm']:.2f}" if t["stands"] else "-"),
    ("standing: pelvis / s", "cm", lambda t: f"{t['pelvis_still_cm']:.2f}" if t["stands"] else "-"),
)


def print_reports(reports: list[dict[str, Any]], out: Console) -> None:
    """One file: metric / value / unit rows (and the reference's own values beside). Several: a
    compact table per topic, a row per file. Both fit 80 columns."""
    if len(reports) == 1:
        _print_vertical(reports[0], out)
    else:
        _print_compact(reports, out)
    for r in reports:
        for warning in r["warnings"]:
            err_console.print(f"[yellow]warning:[/] {Path(r['file']).name}: {warning}", soft_wrap=True)


def _table(title: str) -> Any:
    from rich import box
    from rich.table import Table

    return Table(title=title, title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)


def _print_vertical(r: dict[str, Any], out: Console) -> None:
    compared = r["reference"]
    table = _table(f"{Path(r['file']).name}: motion quality")
    table.add_column("metric", overflow="fold")
    table.add_column("value", justify="right", overflow="fold")
    if compared is not None:
        table.add_column("reference", justify="right", overflow="fold")
    table.add_column("unit", overflow="fold")

    def add(rows: tuple[_Row, ...], values: dict[str, Any], own: dict[str, Any] | None = None) -> None:
        for label, unit, text in rows:
            cells = [label, text(values)] + ([text(own) if own is not None else ""] if compared is not None else [])
            table.add_row(*cells, unit)

    add(_SUMMARY_ROWS, r)
    table.add_section()
    add(_FIDELITY_ROWS, r["fidelity"], None if compared is None else compared["reference"])
    if r["path"] is not None:
        table.add_section()
        add(_PATH_ROWS, r["path"])
    table.add_section()
    add(_STANDING_ROWS, r["standing"])
    if compared is not None:
        table.add_section()
        add(_COMPARISON_ROWS, compared)
    out.print(table)
    joints = _table("foot joints: stances, drift median / max, interior drift, dip")
    joints.add_column("joint", overflow="fold")
    for header in ("stances", "drift mm", "interior mm", "dip mm", "stands at cm"):
        joints.add_column(header, justify="right", overflow="fold")
    interior = {j["label"]: j for j in r["fidelity"]["feet"]}
    for j in r["per_joint"]:
        f = interior[j["label"]]
        joints.add_row(
            j["label"],
            str(j["stances"]),
            f"{j['median_mm']:.2f} / {j['max_mm']:.2f}",
            f"{f['drift_mm']:.2f}",
            f"{f['penetration_mm']:.1f}",
            f"{f['standing_m'] * 100:.1f}",
        )
    for label, f in interior.items():
        if label.endswith("tip"):
            joints.add_row(label, "", "", f"{f['drift_mm']:.2f}", f"{f['penetration_mm']:.1f}", f"{f['standing_m'] * 100:.1f}")
    out.print(joints)


def _print_compact(reports: list[dict[str, Any]], out: Console) -> None:
    summary = _table("motion quality (drift: planted ankle or toe per stance)")
    summary.add_column("file", overflow="fold")
    headers = ("frames", "drift\nmax mm", "skate\nm/s", "dip\nmm", "pop\nratio", "knee\nmin °", "knee acc\nm/s²", "pelvis\nlow cm")
    for header in headers:
        summary.add_column(header, justify="right", overflow="fold")
    for r in reports:
        f = r["fidelity"]
        summary.add_row(
            Path(r["file"]).name,
            str(r["frames"]),
            f"{r['drift_max_mm']:.2f}",
            f"{r['foot_skate']:.3f}",
            f"{f['penetration_mm']:.1f}",
            f"{f['pop_ratio']:.2f}",
            _fmt(min((k["min_deg"] for k in f["knees"]), default=None)),
            f"{f['knee_accel']:.0f}",
            f"{f['pelvis_lowest_m'] * 100:.1f}",
        )
    out.print(summary)
    if any(r["path"] is not None for r in reports):
        paths = _table("path against --trajectory (pelvis on the ground)")
        paths.add_column("file", overflow="fold")
        for header in ("RMS m", "max m", "heading err\nmean/max °", "speed err\nmean/max m/s"):
            paths.add_column(header, justify="right", overflow="fold")
        for r in reports:
            if (p := r["path"]) is not None:
                paths.add_row(
                    Path(r["file"]).name,
                    f"{p['rms_m']:.3f}",
                    f"{p['max_m']:.3f}",
                    f"{p['heading_mean_deg']:.1f}/{p['heading_max_deg']:.1f}",
                    f"{p['speed_mean']:.2f}/{p['speed_max']:.2f}",
                )
        out.print(paths)
    if any(r["reference"] is not None for r in reports):
        against = _table("against --reference (clearance deficit: its apex's where the reference's swing has no trough)")
        against.add_column("file", overflow="fold")
        for header in (
            "dip beyond\nmm",
            "clearance\ndeficit mm",
            "knee past\nmin °",
            "knee\npinned",
            "knee acc\nratio",
            "pelvis\ndrop cm",
        ):
            against.add_column(header, justify="right", overflow="fold")
        for r in reports:
            c = r["reference"]
            against.add_row(
                Path(r["file"]).name,
                _fmt(c["penetration_excess_mm"]),
                _swing_deficits(c),
                _fmt(c["knee_overextension_deg"]),
                _fmt(c["knee_pinned_share"], 2),
                _fmt(c["knee_accel_ratio"], 2),
                _fmt(c["pelvis_drop_cm"]),
            )
        out.print(against)
    joints = _table("foot joints: stances: drift median / max mm")
    joints.add_column("file", overflow="fold")
    for j in reports[0]["per_joint"]:
        joints.add_column(j["label"], justify="right", overflow="fold")
    for r in reports:
        joints.add_row(Path(r["file"]).name, *(f"{j['stances']}: {j['median_mm']:.1f}/{j['max_mm']:.1f}" for j in r["per_joint"]))
    out.print(joints)
