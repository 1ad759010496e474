"""``gaitwalk crowd``: walk one clip along every agent's path of a crowd simulation."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.markup import escape

from gaitwalk.cli.common import console, err_console, fail, guarded

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from gaitwalk.gaitlib.skeleton import Clip

_USD_SUFFIXES = (".usda", ".usdc", ".usd", ".usdz")
# Agents synthesised per batch: each batch runs over the cores and advances the progress bar.
_BATCH = 64


@guarded
def crowd_command(
    agents: Path = typer.Argument(..., help="Agents CSV: columns agent,t,x,z (an optional y is ignored), rows in any order."),
    output: Path = typer.Option(
        Path("crowd.usdc"), "-o", "--output", help="One USD stage (.usda, .usdc, .usd, .usdz) or a folder for one GLB per agent."
    ),
    clip: Path | None = typer.Option(
        None, "--clip", help="Canonical clip from [bold]prepare[/] (.npz) or any walk clip (.bvh, .glb, .gltf). Default: the bundled walk."
    ),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation to use, by name or index."),
    character: Path | None = typer.Option(
        None,
        "--character",
        help="Walk this character with the clip (glTF, USD or BVH): each agent is the character, its mesh and skin included.",
    ),
    rig: Path | None = typer.Option(None, "--rig", help="YAML map of the clip's joints; wins over detection."),
    character_rig: Path | None = typer.Option(None, "--character-rig", help="YAML map of the character's joints, as --rig."),
    character_scale: str | None = typer.Option(None, "--character-scale", help="The character file's metres per unit (or m, cm, ...)."),
    character_up: str | None = typer.Option(None, "--character-up", help="The character file's up axis (y, z, -z...)."),
    profile: Path | None = typer.Option(None, "--profile", help="Gait profile YAML. Default: the bundled default profile."),
    terrain: Path | None = typer.Option(
        None, "--terrain", help="The ground every agent walks on: a mesh (.glb, .gltf, .usd*) or a height map (.yaml). Default: flat."
    ),
    fps: float = typer.Option(30.0, "--fps", min=1.0, max=1000.0, help="Frames per second of the output."),
    in_place: bool = typer.Option(False, "--in-place", help="Write the motion without its travel (root motion off)."),
    root_motion: str = typer.Option(
        "root", "--root-motion", help="Which joint carries the travel: 'root' (the joint above the pelvis, when there is one) or 'pelvis'."
    ),
) -> None:
    """Walk a clip along every agent's path of a crowd simulator's export, in one command.

    Each agent starts at its first position facing its first direction of travel; agents that
    start later than the first hold their starting pose until then, so all share one timeline.
    A USD output holds one SkelRoot per agent (sharing one skeleton prototype); a folder output
    gets one GLB per agent, named after the agent.

    Examples:

      gaitwalk crowd agents.csv -o crowd.usdc

      gaitwalk crowd agents.csv -o agents/ --fps 60 --profile configs/brisk.yaml

      gaitwalk crowd agents.csv -o crowd.usdc --terrain examples/terrain/hill.yaml

      gaitwalk crowd agents.csv --clip take.bvh --character hero.glb -o crowd.usdc
    """
    import numpy as np
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from gaitwalk.api import drive, load_character, load_source
    from gaitwalk.cli.synth import checked_option, off_ground_warnings
    from gaitwalk.gaitlib.model import build_model
    from gaitwalk.gaitlib.rootmotion import ROOT_MOTION
    from gaitwalk.gaitlib.synthesize import character_motion, synthesize
    from gaitwalk.io.agents_file import load_agents
    from gaitwalk.io.errors import InputError
    from gaitwalk.io.profile_file import load_profile
    from gaitwalk.io.terrain_file import load_terrain

    if root_motion not in ROOT_MOTION:
        raise fail(f"--root-motion: expected one of {', '.join(ROOT_MOTION)}, got {root_motion!r}")
    to_usd = output.suffix.lower() in _USD_SUFFIXES
    if not to_usd and (output.suffix or (output.exists() and not output.is_dir())):
        raise InputError(output, None, f"expected a USD file ({', '.join(_USD_SUFFIXES)}) or a folder for one GLB per agent")
    if character is None and (character_rig or character_scale or character_up):
        raise fail("--character-rig, --character-scale and --character-up are for --character")
    if character is not None:
        from gaitwalk.io.character import check_character_path

        check_character_path(character)
    scale, up = checked_option(character_scale, "--character-scale"), checked_option(character_up, "--character-up")
    crowd = load_agents(agents)
    from gaitwalk.io.clips import animation_key

    anim_key = animation_key(anim)
    gait = load_profile(profile)
    ground = load_terrain(terrain) if terrain is not None else None
    source = load_source(clip, anim_key, rig)
    if character is not None:
        source = drive(source, load_character(character, character_rig, scale, up))
        for note in source.notes:
            err_console.print(f"[cyan]note:[/] {escape(note)}", soft_wrap=True)
    model = build_model(source.canonical, gait, ground)
    actor = None
    if character is not None and source.placement is not None and (source.asset is not None or source.mesh is not None):
        from gaitwalk.io.export import Character

        actor = Character(source.asset, source.placement, source.mesh)

    velocities = [a.trajectory.frame_velocities(fps) for a in crowd]
    for agent, v in zip(crowd, velocities, strict=True):
        if v.shape[0] == 0:
            raise InputError(
                agents,
                None,
                f"agent {agent.name!r}: its path lasts {agent.trajectory.duration:g} s, less than one frame at {fps:g} fps",
            )
    start = min(float(a.trajectory.times[0]) for a in crowd)
    clips, steps, clamped = [], 0, 0
    off_ground: list[str] = []
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=err_console, transient=True) as progress:
        task = progress.add_task("walking", total=len(crowd) + (0 if to_usd else len(crowd)))
        for lo in range(0, len(crowd), _BATCH):
            batch = range(lo, min(lo + _BATCH, len(crowd)))
            frames = np.array([velocities[i].shape[0] for i in batch])
            padded = np.zeros((len(batch), int(frames.max()), 2))
            for row, i in enumerate(batch):
                padded[row, : frames[row]] = velocities[i]
            starts = np.array([crowd[i].trajectory.start for i in batch])
            headings = np.array([crowd[i].trajectory.start_heading for i in batch])
            for i, result in zip(batch, synthesize(model, padded, fps, starts, headings, frames), strict=True):
                delay = round((float(crowd[i].trajectory.times[0]) - start) * fps)
                clips.append(_delayed(character_motion(model, result, root_motion), delay))
                if ground is not None and not off_ground:
                    off_ground = [f"agent {crowd[i].name!r}: {w}" for w in off_ground_warnings(ground, result.ideal, fps, terrain)]
                steps += result.steps
                clamped += result.clamped_frames
            progress.advance(task, len(batch))
        if to_usd:
            from gaitwalk.io.export import skinned_mesh
            from gaitwalk.io.usd import write_usd_crowd

            progress.update(task, description=f"writing {output.name}")
            mesh = None if actor is None else skinned_mesh(actor)
            write_usd_crowd(clips, [a.name for a in crowd], output, in_place=in_place, mesh=mesh)
        else:
            from gaitwalk.io.export import write_clip

            output.mkdir(parents=True, exist_ok=True)
            progress.update(task, description="writing")
            for name, motion in zip(_file_names([a.name for a in crowd]), clips, strict=True):
                write_clip(motion, output / f"{name}.glb", in_place=in_place, character=actor)
                progress.advance(task)
    for note in () if ground is None else ground.notes:
        err_console.print(f"[cyan]note:[/] {escape(note)}", soft_wrap=True)
    for warning in off_ground:
        err_console.print(f"[yellow]warning:[/] {escape(warning)}", soft_wrap=True)
    if clamped:
        lo, hi = model.profile.speed_range
        err_console.print(
            f"[yellow]warning:[/] {clamped} agent frame(s) asked for speeds outside this character's walking range {lo:.2f}–{hi:.2f} m/s"
            " (the profile's, for its legs) and were clamped"
        )
    longest = max(c.num_frames for c in clips)
    where = output if to_usd else f"{len(clips)} GLB files in {output}"
    console.print(
        f"wrote [bold]{where}[/]: {len(clips)} agents, {longest} frames at {fps:g} fps ({(longest - 1) / fps:.1f} s), {steps} steps",
        soft_wrap=True,
    )


def _delayed(clip: Clip, frames: int) -> Clip:
    """``clip`` starting ``frames`` later, holding its first pose until then."""
    if frames <= 0:
        return clip
    import numpy as np

    from gaitwalk.gaitlib.skeleton import Clip

    def hold(a: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.concatenate((np.repeat(a[:1], frames, axis=0), a), axis=0)

    joints = None if clip.joint_translations is None else hold(clip.joint_translations)
    return Clip(clip.skeleton, clip.fps, hold(clip.rotations), hold(clip.root_translation), joints)


def _file_names(names: list[str]) -> list[str]:
    """File-system-safe, distinct file stems for agent ids (characters outside [A-Za-z0-9._-] become '_')."""
    import re

    out: list[str] = []
    taken: set[str] = set()
    for name in names:
        stem = re.sub(r"[^A-Za-z0-9._-]", "_", name).strip(".") or "agent"
        candidate, n = stem, 1
        while candidate.lower() in taken:
            n += 1
            candidate = f"{stem}-{n}"
        taken.add(candidate.lower())
        out.append(candidate)
    return out
