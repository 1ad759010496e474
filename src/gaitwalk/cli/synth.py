"""``gaitwalk synth``: walk a clip along a trajectory and export the motion."""

from __future__ import annotations

from pathlib import Path

import typer

from gaitwalk.cli.common import console, err_console, guarded


@guarded
def synth_command(
    clip: Path | None = typer.Option(
        None, "--clip", help="Canonical clip from [bold]prepare[/] (.npz) or any walk clip (.bvh, .glb, .gltf). Default: the bundled walk."
    ),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation to use, by name or index."),
    profile: Path | None = typer.Option(None, "--profile", help="Gait profile YAML. Default: the bundled default profile."),
    trajectory: Path | None = typer.Option(
        None, "--trajectory", help="Trajectory: CSV (t,x,z or t,vx,vz) or YAML/JSON segments. Default: straight, a turn, then faster."
    ),
    output: Path = typer.Option(Path("walk.glb"), "-o", "--output", help="Output file: .glb, .usda, .usdc, .usdz or .bvh."),
    fps: float = typer.Option(30.0, "--fps", min=1.0, max=1000.0, help="Frames per second of the output."),
    in_place: bool = typer.Option(False, "--in-place", help="Write the motion without its travel (root motion off)."),
) -> None:
    """Walk a clip along a trajectory and write the animation.

    With no arguments: the bundled walk, the default profile and a default path
    (straight, then a turn, then faster), written to walk.glb.

    Examples:

      gaitwalk synth

      gaitwalk synth --clip walk.npz --trajectory path.csv -o walk.usdc --fps 60

      gaitwalk synth --profile configs/brisk.yaml --trajectory configs/trajectories/circle.yaml -o brisk.glb
    """
    import numpy as np

    from gaitwalk.api import load_canonical_clip, load_trajectory, synthesize_trajectory
    from gaitwalk.gaitlib.walker import build_model
    from gaitwalk.io.export import check_export_path, write_clip
    from gaitwalk.io.profile_file import load_profile

    check_export_path(output)
    anim_key: str | int | None = int(anim) if anim is not None and anim.strip().isdigit() else anim
    canon, _asset = load_canonical_clip(clip, anim_key)
    gait = load_profile(profile)
    model = build_model(canon, gait)
    path = load_trajectory(trajectory)
    result = synthesize_trajectory(model, path, fps)
    if result.clamped_frames:
        lo, hi = gait.speed_range
        err_console.print(
            f"[yellow]warning:[/] {result.clamped_frames} frame(s) asked for speeds outside the profile's range "
            f"{lo:g}–{hi:g} m/s and were clamped"
        )
    write_clip(result.clip, output, in_place=in_place)
    travel = float(np.sum(np.linalg.norm(np.diff(result.root[:, [0, 2]], axis=0), axis=1)))
    speeds = np.linalg.norm(np.diff(result.ideal, axis=0), axis=1) * fps
    console.print(
        f"wrote [bold]{output}[/]: {result.clip.num_frames} frames at {fps:g} fps ({result.clip.duration:.1f} s), "
        f"{result.steps} steps, {travel:.1f} m walked at {speeds.min():.2f}–{speeds.max():.2f} m/s",
        soft_wrap=True,
    )
