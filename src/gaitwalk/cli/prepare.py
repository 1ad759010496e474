"""``gaitwalk prepare``: a walking clip → a canonical two-step IK loop, with a report of what was found."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from gaitwalk.cli.common import console, err_console, fail, guarded


@guarded
def prepare_command(
    clip: Path = typer.Argument(..., help="Input clip: .bvh, .glb or .gltf.", show_default=False),
    output: Path = typer.Option(..., "-o", "--output", help="Canonical clip to write (.npz).", show_default=False),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation to use, by name or index (listed when ambiguous)."),
    rig: Path | None = typer.Option(None, "--rig", help="YAML mapping of the leg joints; always wins over detection."),
    up: str | None = typer.Option(None, "--up", help="The file's up axis (y, z, -z...); inferred from the body if omitted."),
    scale: str | None = typer.Option(
        None, "--scale", help="Metres per file unit, or m, cm, mm, in, cmu; inferred from the legs if omitted."
    ),
    window: str | None = typer.Option(
        None,
        "--window",
        help="START:END seconds of the take to look for the two steps in (either may be empty). Ignored for a short loop"
        " (under 3 s), which is tiled first: any two steps of a loop are the same two steps.",
    ),
    fps: float | None = typer.Option(
        None,
        "--fps",
        help="Sampling rate for glTF animations (default 30, but a loop that is no whole number of 30 fps frames is read at its own keys).",
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the report as JSON instead of a table."),
    plot: Path | None = typer.Option(
        None, "--plot", help="Also draw the contacts and gait events found, over the clip (.png, .svg, .pdf)."
    ),
) -> None:
    """Turn a walking clip into the canonical clip [bold]synth[/] walks with.

    Finds the legs, the up axis, the unit and the walking direction; picks the steadiest two steps;
    aligns them to +Z from an initial contact; closes the loop; pins the planted feet exactly.

    Examples:

      gaitwalk prepare walk.bvh -o walk.npz --plot contacts.png

      gaitwalk prepare robot.glb --anim Walking -o robot.npz --json

      gaitwalk prepare take.bvh --window 4:7 --scale cm --up y -o take.npz

      gaitwalk prepare odd_rig.bvh --rig legs.yaml -o odd.npz
    """
    import numpy as np

    from gaitwalk.gaitlib.prep import PrepareError, PrepareOptions, prepare
    from gaitwalk.io.canonical_file import save_canonical
    from gaitwalk.io.clips import animation_key, read_clip
    from gaitwalk.io.rig import check_rig, load_rig

    if output.suffix.lower() != ".npz":
        raise fail(f"{output}: a canonical clip is a .npz file (synth reads it by that suffix); got {output.suffix or 'no suffix'!r}")
    anim_key = animation_key(anim)
    loaded = read_clip(clip, animation=anim_key, fps=fps)
    for note in loaded.notes:
        err_console.print(f"[cyan]note:[/] {note}", soft_wrap=True)
    mapping = None
    if rig is not None:
        mapping = load_rig(rig)
        check_rig(mapping, loaded.clip.skeleton, rig, clip.name)
    try:
        options = PrepareOptions(rig=mapping, up=_checked(up, "--up"), scale=_checked(scale, "--scale"), window=_window(window))
        result = prepare(loaded.clip, options)
    except PrepareError as e:
        raise fail(f"{clip}: cannot prepare: {e}") from None
    report = result.report.to_dict()
    placement = result.placement
    extra = {
        "source": {"path": str(clip), "format": loaded.format, "animation": loaded.animation},
        "placement": {
            "rotation": placement.rotation,
            "scale": placement.scale,
            "translation": placement.translation,
            "in_place": report["in_place"],
        },
    }
    save_canonical(result.canonical, output, report, extra=extra)
    if plot is not None:
        from gaitwalk.cli.plot import plot_clip_contacts

        plot_clip_contacts(clip, plot, anim, up, scale, result.report)
    if json_out:
        typer.echo(json.dumps({"output": str(output), **report}, indent=2, default=lambda v: np.asarray(v).tolist()))
    else:
        _print_report(clip, output, report)


def _checked(text: str | None, option: str) -> str | None:
    """``--up`` / ``--scale`` as typed, once its parser accepts it (one clear line otherwise)."""
    if text is None:
        return None
    from gaitwalk.gaitlib.prep.axes import parse_axis, parse_scale

    try:
        (parse_axis if option == "--up" else parse_scale)(text)
    except ValueError as e:
        raise fail(f"{option}: {e}") from None
    return text


def _window(text: str | None) -> tuple[float | None, float | None] | None:
    if text is None:
        return None
    start, sep, end = text.partition(":")
    try:
        if not sep:
            raise ValueError
        lo = float(start) if start.strip() else None
        hi = float(end) if end.strip() else None
    except ValueError:
        raise fail(f"--window: expected START:END in seconds (e.g. 2.5:6), got {text!r}") from None
    if lo is not None and hi is not None and hi <= lo:
        raise fail(f"--window: END must come after START, got {text!r}")
    return lo, hi


def _print_report(clip: Path, output: Path, r: dict[str, Any]) -> None:
    from rich.table import Table

    def steps(values: list[float], fmt: str) -> str:
        return " / ".join(format(v, fmt) for v in values)

    legs = r["joints"]
    joints = Table(title=f"{clip.name}: joints ({r['method']})", title_justify="left", show_edge=False)
    joints.add_column("")
    for role in ("thigh", "knee", "ankle", "toe"):
        joints.add_column(role)
    for side in ("left", "right"):
        joints.add_row(side, *(legs[side][role] for role in ("thigh", "knee", "ankle", "toe")))
    joints.caption = f"pelvis: {legs['pelvis']}"
    console.print(joints)

    table = Table(title="what prepare found", title_justify="left", show_header=False, show_edge=False)
    table.add_column("quantity", style="bold")
    table.add_column("value")
    source = "inferred" if r["up_inferred"] else "given"
    table.add_row("take", f"{r['frames']} frames at {r['fps']:g} fps ({r['duration']:.2f} s)")
    table.add_row("up axis", f"{r['up_axis']} ({source})")
    table.add_row("unit", f"{r['unit']} = {r['scale']:g} m ({'inferred' if r['scale_inferred'] else 'given'}; leg {r['leg_length']:.3f} m)")
    d = r["direction"]
    table.add_row(
        "walking direction",
        f"({d[0]:+.2f}, {d[1]:+.2f}, {d[2]:+.2f}) in the file" + (", in place: travel rebuilt from the feet" if r["in_place"] else ""),
    )
    if r["tiled"]:
        table.add_row("loop", f"short loop tiled {r['tiled']} times")
    ws = r["window_seconds"]
    table.add_row(
        "window",
        f"{ws[0]:.3f}–{ws[1]:.3f} s (frames {r['window_frames'][0]}–{r['window_frames'][1]}), "
        f"best of {r['candidates']}; starts at {r['leg0']} IC",
    )
    table.add_row("speed", f"{r['speed']:.3f} m/s")
    table.add_row("step length", f"{steps(r['step_lengths'], '.3f')} m (stride {r['stride_length']:.3f} m)")
    table.add_row(
        "step duration", f"{steps(r['step_durations'], '.3f')} s ({r['step_frequency']:.2f} steps/s, {r['cadence']:.0f} steps/min)"
    )
    table.add_row("double support", steps(r["double_support"], ".1%"))
    for k, name in enumerate(("step 0", "step 1")):
        ev = r["events"][k]
        ex = r["pelvis_extremes"][k]
        table.add_row(
            f"events {name}",
            f"IC {ev[0]:.3f}  OT {ev[1]:.3f}  FA {ev[2]:.3f}  OC {ev[3]:.3f} s; pelvis nadir {ex[0]:.3f}, apex {ex[1]:.3f} s",
        )
    table.add_row("forward bias", f"swing {steps(r['forward_bias_swing'], '.2f')}, support {steps(r['forward_bias_support'], '.2f')}")
    fr = r["flexion_ratios"]
    table.add_row(
        "foot flexion",
        f"{steps(r['flexion_deg'], '.1f')}°; θIC {steps(fr['theta_IC'], '.2f')}, θOT {steps(fr['theta_OT'], '.2f')}, "
        f"ψOC {steps(fr['psi_OC'], '.2f')}, ψIC {steps(fr['psi_IC'], '.2f')}",
    )
    slides = ", ".join(f"{s['leg']} {s['ankle_mm']:.0f}/{s['toe_mm']:.0f}" for s in r["stance_slide_mm"])
    table.add_row("slide before cleaning", f"{slides} mm (ankle/toe per stance); now 0")
    if r["foot_off_shin_mm"]:
        off = ", ".join(f"{s['leg']} {s['mm']:.0f}" for s in r["foot_off_shin_mm"])
        table.add_row("IK feet off the shin", f"{off} mm at most; the feet follow the shins' tails (keys a rigid leg does not reach)")
    seam = f"{r['seam_residual_mm']:.1f} mm, {r['seam_residual_deg']:.1f}° cross-faded over the frames beside it"
    if r["seam_carried"]:
        seam += f"; the {'right' if r['leg0'] == 'left' else 'left'} leg keeps its stance across it and changes in its swing"
    table.add_row("loop seam", seam)
    table.add_row("IK check", f"{r['ik_position_error_mm']:.2g} mm, {r['ik_rotation_error_deg']:.2g}°")
    console.print(table)
    for w in r["warnings"]:
        console.print(f"[yellow]warning:[/] {w}")
    console.print(f"wrote [bold]{output}[/]")
