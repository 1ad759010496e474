"""``gaitwalk synth``: walk a clip along a trajectory and export the motion; ``--batch`` runs many.

A batch runs its jobs in a pool of worker processes. A job whose input is bad, or that crashes,
is recorded as failed and the others go on. A worker process that dies (killed, out of memory,
``os._exit``) breaks the whole pool; the jobs it had not started are rerun in a fresh pool, and
those already running are rerun one at a time, each in a pool of its own, so the job that kills
its worker is found and fails alone. Ctrl-C stops every worker (a worker unwinds its write, so no
temporary file is left) and prints what was done.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from gaitwalk.cli.common import EXIT_BAD_INPUT, console, err_console, fail, guarded

if TYPE_CHECKING:
    from concurrent.futures import Future

    from gaitwalk.io.batch_file import SynthJob

# Exit code when a batch had failed jobs (bad input of the whole manifest is EXIT_BAD_INPUT).
EXIT_JOBS_FAILED = 1
# Exit code when the Dask scheduler went away mid-batch (finished outputs are kept; --resume goes on).
EXIT_SCHEDULER_LOST = 3
EXIT_INTERRUPTED = 130
# How often the batch loop wakes to read worker events and refresh the progress bar, in seconds.
_POLL_S = 0.1
# How long stopped workers get to unwind before they are killed, in seconds.
_STOP_GRACE_S = 10.0


@guarded
def synth_command(
    ctx: typer.Context,
    clip: Path | None = typer.Option(
        None, "--clip", help="Canonical clip from [bold]prepare[/] (.npz) or any walk clip (.bvh, .glb, .gltf). Default: the bundled walk."
    ),
    anim: str | None = typer.Option(None, "--anim", help="glTF animation to use, by name or index."),
    character: Path | None = typer.Option(
        None,
        "--character",
        help="Walk this character with the clip: a skinned glTF/GLB, a USD with UsdSkel or a BVH skeleton. The output is the"
        " character (its nodes, meshes, skin and rest pose). Default: the clip's own skeleton.",
    ),
    rig: Path | None = typer.Option(
        None, "--rig", help="YAML map of the clip's joints (legs, spine, neck, head, arms); wins over detection."
    ),
    character_rig: Path | None = typer.Option(None, "--character-rig", help="YAML map of the character's joints, as --rig."),
    character_scale: str | None = typer.Option(
        None, "--character-scale", help="The character file's metres per unit, or m, cm, mm, in, cmu; inferred from its legs if omitted."
    ),
    character_up: str | None = typer.Option(
        None, "--character-up", help="The character file's up axis (y, z, -z...); inferred from its body if omitted."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print what was written (and the joint mapping of --character) as JSON."),
    profile: Path | None = typer.Option(None, "--profile", help="Gait profile YAML. Default: the bundled default profile."),
    trajectory: Path | None = typer.Option(
        None,
        "--trajectory",
        help="Trajectory: CSV (t,x,z or t,vx,vz) or YAML/JSON segments. Default: stand, straight, a turn, faster, stand.",
    ),
    terrain: Path | None = typer.Option(
        None,
        "--terrain",
        help="The ground to walk on: a mesh (.glb, .gltf, .usd, .usda, .usdc, .usdz) or a height map (.yaml). Default: flat, y = 0.",
    ),
    output: Path = typer.Option(Path("walk.glb"), "-o", "--output", help="Output file: .glb, .usda, .usdc, .usdz or .bvh."),
    fps: float = typer.Option(30.0, "--fps", min=1.0, max=1000.0, help="Frames per second of the output."),
    in_place: bool = typer.Option(False, "--in-place", help="Write the motion without its travel (root motion off)."),
    root_motion: str = typer.Option(
        "root",
        "--root-motion",
        help="Which joint carries the travel: 'root', the joint above the pelvis when the skeleton has one (as UE and Unity expect),"
        " or 'pelvis'.",
    ),
    start_standing: bool = typer.Option(
        True, "--start-standing/--no-start-standing", help="Start from standing (default), or already walking at the path's first speed."
    ),
    stop: bool = typer.Option(
        True, "--stop/--no-stop", help="Stop to standing where the path ends (default), or finish the last step walking."
    ),
    batch: Path | None = typer.Option(
        None, "--batch", help="Run every job of a JOBS.yaml manifest (clip × profile × trajectory → output) in parallel."
    ),
    jobs: int | None = typer.Option(None, "--jobs", "-j", min=1, help="Worker processes for --batch. Default: one per core."),
    scheduler: str | None = typer.Option(
        None,
        "--scheduler",
        help="Run --batch on a Dask cluster: tcp://HOST:PORT of a running scheduler, or local:N for N local worker processes. "
        "Needs pip install 'gaitwalk[cluster]'. A scheduler of your own: see README to keep its memory flat (local:N is set so).",
    ),
    ship_inputs: bool = typer.Option(
        False,
        "--ship-inputs",
        help="With --scheduler: send each job's clip, character, profile, trajectory and rig maps with it (no shared file system).",
    ),
    resume: bool = typer.Option(
        False, "--resume", help="With --batch: skip jobs whose output exists and was written by the same inputs and version."
    ),
    dry_run: bool = typer.Option(False, "--dry-run", help="With --batch: print how many jobs the manifest makes, and the first few."),
    force: bool = typer.Option(False, "--force", help="With --batch: run a sweep beyond the limit of 10,000,000 jobs."),
) -> None:
    """Walk a clip along a trajectory and write the animation.

    With no arguments: the bundled walk, the default profile and a default path
    (standing, straight, a turn, faster, standing), written to walk.glb; the walker starts from standing and
    stops to standing where the path ends (--no-start-standing, --no-stop: already walking, and
    finishing its last step walking), and stands wherever the path stays put. A glTF character (.glb, .gltf)
    is written back as itself, mesh and skin included, walking the new path (GLB), or with its
    skinned mesh (USD). With --character the clip drives another character: its joints are
    mapped onto the clip's (a table says which), its legs walk the clip's steps scaled to their
    length, and the output is that character.

    Examples:

      gaitwalk synth

      gaitwalk synth --clip take.bvh --character hero.glb -o hero_walk.glb

      gaitwalk synth --clip walk.npz --trajectory path.csv -o walk.usdc --fps 60

      gaitwalk synth --clip character.glb --anim Walk --trajectory configs/trajectories/circle.yaml -o circle.glb

      gaitwalk synth --terrain examples/terrain/strip.glb --trajectory path.yaml -o stairs.glb

      gaitwalk synth --batch jobs.yaml --jobs 4

      gaitwalk synth --batch sweep.yaml --scheduler tcp://scheduler:8786 --resume
    """

    def given(names: tuple[str, ...]) -> list[str]:
        # By name: typer may bring its own copy of click's ParameterSource enum.
        return [f"--{n.replace('_', '-')}" for n in names if getattr(ctx.get_parameter_source(n), "name", None) == "COMMANDLINE"]

    if batch is not None:
        single = given(
            (
                "clip", "anim", "profile", "trajectory", "terrain", "output", "fps", "in_place", "root_motion", "character", "rig",
                "character_rig", "character_scale", "character_up", "json_out", "start_standing", "stop",
            )
        )  # fmt: skip
        if single:
            raise fail(f"--batch takes every job from the manifest; drop {', '.join(single)}")
        if scheduler is not None and jobs is not None:
            raise fail("--jobs sizes the local pool; with --scheduler the cluster's workers run the jobs (local:N for N of them)")
        if ship_inputs and scheduler is None:
            raise fail("--ship-inputs is for --scheduler (the local pool reads the files itself)")
        options = BatchOptions(jobs, scheduler, ship_inputs, resume, dry_run, force)
        raise typer.Exit(run_batch(batch, options))
    batch_only = given(("jobs", "scheduler", "ship_inputs", "resume", "dry_run", "force"))
    if batch_only:
        raise fail(f"{', '.join(batch_only)} {'is' if len(batch_only) == 1 else 'are'} for --batch")

    from rich.markup import escape

    from gaitwalk.gaitlib.rootmotion import ROOT_MOTION
    from gaitwalk.io.batch_file import SynthJob
    from gaitwalk.io.export import check_export_path

    check_export_path(output)
    from gaitwalk.io.clips import animation_key

    anim_key = animation_key(anim)
    if root_motion not in ROOT_MOTION:
        raise fail(f"--root-motion: expected one of {', '.join(ROOT_MOTION)}, got {root_motion!r}")
    if character is None:
        character_only = given(("character_rig", "character_scale", "character_up"))
        if character_only:
            raise fail(f"{', '.join(character_only)} {'is' if len(character_only) == 1 else 'are'} for --character")
    else:
        from gaitwalk.io.character import check_character_path

        check_character_path(character)
    job = SynthJob(
        output=output,
        clip=clip,
        anim=anim_key,
        profile=profile,
        trajectory=trajectory,
        terrain=terrain,
        fps=fps,
        in_place=in_place,
        root_motion=root_motion,
        character=character,
        rig=rig,
        character_rig=character_rig,
        character_scale=checked_option(character_scale, "--character-scale"),
        character_up=checked_option(character_up, "--character-up"),
        start_standing=start_standing,
        stop=stop,
    )
    report = run_job(job)
    for note in report.notes:
        err_console.print(f"[cyan]note:[/] {escape(note)}", soft_wrap=True)
    for warning in report.warnings:
        err_console.print(f"[yellow]warning:[/] {escape(warning)}", soft_wrap=True)
    if report.clamped_frames:
        err_console.print(f"[yellow]warning:[/] {report.clamped_message()}")
    if json_out:
        import json

        typer.echo(json.dumps({"output": str(output), **report.to_dict()}, indent=2))
        return
    if report.mapping is not None:
        print_mapping(report.mapping, clip, character)
    console.print(f"wrote [bold]{escape(str(output))}[/]: {report.summary()}", soft_wrap=True)


def checked_option(text: str | None, option: str) -> str | None:
    """``--character-scale`` / ``--character-up`` as typed, once its parser accepts it (one line otherwise)."""
    if text is None:
        return None
    from gaitwalk.gaitlib.prep.axes import parse_axis, parse_scale

    try:
        (parse_axis if option.endswith("-up") else parse_scale)(text)
    except ValueError as e:
        raise fail(f"{option}: {e}") from None
    return text


def print_mapping(mapping: dict[str, Any], clip: Path | None, character: Path | None) -> None:
    """The joint mapping of a retarget as a table: each character joint, its role, what drives it."""
    from rich.markup import escape
    from rich.table import Table

    found = mapping["character"]
    title = f"{escape(character.name if character else 'character')}: joints driven by {escape(clip.name if clip else 'the bundled walk')}"
    table = Table(title=title, title_justify="left", show_edge=False)
    for column in ("role", "character joint", "clip joint"):
        table.add_column(column)
    for row in mapping["joints"]:
        sources = row["from"]
        driven = sources[0] if len(sources) == 1 else " + ".join(f"{w:.2f} {s}" for s, w in zip(sources, row["weights"], strict=True))
        table.add_row(escape(row["role"]), escape(row["joint"]), escape(driven))
    rest = mapping["rest"]
    table.caption = (
        f"leg ratio {mapping['leg_ratio']:.3f}; character read as {found['up_axis']} up, {found['unit']}"
        f" (legs by {found['legs']}, upper body by {found['upper_body']})"
        + (f"; {len(rest)} joint(s) keep their rest pose: {', '.join(rest[:6])}{' …' if len(rest) > 6 else ''}" if rest else "")
        + (f"; virtual: {', '.join(mapping['virtual'])}" if mapping["virtual"] else "")
    )
    console.print(table, soft_wrap=True)


# --- one job ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class JobReport:
    """What one synthesis made: frames at fps, steps taken, metres walked, the speed range (m/s),
    frames whose asked-for speed was clamped to the walking range (the profile's, for the character's legs), and the seconds it took;
    warnings: what the user should know about the result (a path leaving the ground).
    A batch job also reads its output back and measures it as ``gaitwalk check`` does (``check``:
    the report's numbers by name), and hashes it (``output_sha256``, ``output_bytes``). mapping:
    what a retarget onto a character did (:func:`~gaitwalk.gaitlib.retarget.mapping_report`)."""

    frames: int
    fps: float
    steps: int
    travel: float
    speeds: tuple[float, float]
    speed_range: tuple[float, float]
    clamped_frames: int
    seconds: float
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    check: dict[str, Any] | None = None
    output_sha256: str | None = None
    output_bytes: int | None = None
    mapping: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        return asdict(self)

    def summary(self) -> str:
        return (
            f"{self.frames} frames at {self.fps:g} fps ({(self.frames - 1) / self.fps:.1f} s), {self.steps} steps, "
            f"{self.travel:.1f} m walked at {self.speeds[0]:.2f}–{self.speeds[1]:.2f} m/s"
        )

    def clamped_message(self) -> str:
        lo, hi = self.speed_range
        return (
            f"{self.clamped_frames} frame(s) asked for speeds outside this character's walking range {lo:.2f}–{hi:.2f} m/s"
            " (the profile's, for its legs) and were clamped"
        )


def _stride_notes(model: Any, speeds: tuple[float, float]) -> tuple[str, ...]:
    """A note when the path is faster than this character's legs can stride: it takes quicker steps."""
    if speeds[1] <= model.stride_speed:
        return ()
    return (
        f"above {model.stride_speed:.2f} m/s this character's steps are as long as its legs take; "
        f"up to {speeds[1]:.2f} m/s it takes quicker steps instead of crouching",
    )


class JobCancelled(Exception):
    """The batch was cancelled while this job synthesised: it writes nothing."""


def run_job(job: SynthJob, measure: bool = False, cancelled: Callable[[], bool] | None = None, keep_identical: bool = False) -> JobReport:
    """Synthesise ``job`` and write its output (atomically); InputError for bad input files.
    ``measure``: read the output back and add the ``check`` metrics and its hash to the report.
    ``cancelled``: asked once synthesis is done; True skips the write (JobCancelled).
    ``keep_identical``: an output that already holds the bytes this job makes is not written again."""
    import numpy as np

    from gaitwalk.api import default_trajectory_path, drive, load_character, load_source, load_trajectory, synthesize_trajectory
    from gaitwalk.gaitlib.model import build_model
    from gaitwalk.gaitlib.synthesize import character_motion
    from gaitwalk.io.atomic import staged_path
    from gaitwalk.io.errors import InputError
    from gaitwalk.io.export import Character, write_clip
    from gaitwalk.io.profile_file import load_profile
    from gaitwalk.io.terrain_file import load_terrain

    start = time.perf_counter()
    source = load_source(job.clip, job.anim, job.rig)
    mapping = None
    if job.character is not None:
        from gaitwalk.gaitlib.retarget import mapping_report

        target = load_character(job.character, job.character_rig, job.character_scale, job.character_up)
        source = drive(source, target)
        assert source.retargeted is not None
        mapping = mapping_report(source.retargeted, target.placed)
    gait = load_profile(job.profile)
    ground = load_terrain(job.terrain) if job.terrain is not None else None
    model = build_model(source.canonical, gait, ground)
    path = job.path.trajectory() if job.path is not None else load_trajectory(job.trajectory)
    if path.duration * job.fps < 1.0:
        where = job.trajectory or default_trajectory_path()
        raise InputError(where, None, f"lasts {path.duration:.3g} s, less than one frame at {job.fps:g} fps")
    result = synthesize_trajectory(model, path, job.fps, start_standing=job.start_standing, stop=job.stop)
    has_character = source.asset is not None or source.mesh is not None
    character = Character(source.asset, source.placement, source.mesh) if has_character and source.placement is not None else None
    # The USD prim is named after the character's file (the clip's, when it is its own character).
    named = job.character if job.character is not None else job.clip if character is not None else None
    name = named.stem if named is not None else "Character"
    motion = character_motion(model, result, job.root_motion)
    travel = float(np.sum(np.linalg.norm(np.diff(result.root[:, [0, 2]], axis=0), axis=1)))
    # The speeds the path walks at (its standing frames left out), as asked of the walker.
    asked = np.linalg.norm(path.frame_velocities(job.fps), axis=1)
    moving = asked[asked >= model.stand_speed]
    speeds = moving if moving.size else np.zeros(1)
    report = JobReport(
        frames=result.clip.num_frames,
        fps=job.fps,
        steps=result.steps,
        travel=travel,
        speeds=(float(speeds.min()), float(speeds.max())),
        speed_range=(float(model.profile.speed_range[0]), float(model.profile.speed_range[1])),
        clamped_frames=result.clamped_frames,
        seconds=0.0,
        notes=(*source.notes, *_stride_notes(model, (float(speeds.min()), float(speeds.max()))), *(ground.notes if ground else ())),
        warnings=() if ground is None else off_ground_warnings(ground, result.ideal, job.fps, job.terrain),
        mapping=mapping,
    )
    # Written, measured and hashed before it takes the output's name: what appears is finished.
    with staged_path(job.output, keep_identical) as staged:
        write_clip(motion, staged, in_place=job.in_place, name=name, character=character)
        if measure:
            from gaitwalk.io.batch_index import file_sha256

            ideal = None if job.in_place else path.positions_at(path.frame_times(job.fps))[: report.frames]
            check = check_metrics(staged, job.fps, ideal, ground)
            report = replace(report, check=check, output_sha256=file_sha256(staged), output_bytes=staged.stat().st_size)
        if cancelled is not None and cancelled():
            raise JobCancelled
    return replace(report, seconds=time.perf_counter() - start)


def off_ground_warnings(ground: Any, ideal: Any, fps: float, source: Path | None) -> tuple[str, ...]:
    """One warning when the path (``ideal`` (F, 2) per frame) leaves the ground ``ground``, naming where."""
    import numpy as np

    off = ~ground.covers(ideal[:, 0], ideal[:, 1])
    if not off.any():
        return ()
    f = int(np.argmax(off))
    x, z = (float(v) for v in ideal[f])
    return (
        f"{source}: the path leaves the ground at (x, z) = ({x:.2f}, {z:.2f}) m, {f / fps:.2f} s in; "
        "it walks on at the ground's edge height",
    )


def check_metrics(output: Path, fps: float, ideal: Any, ground: Any = None) -> dict[str, Any]:
    """``gaitwalk check``'s numbers for ``output`` as that command measures them (read back from
    the file; above ``ground``, a Terrain, when it walked on one), flat: ``path_rms_m`` for the
    report's ``path.rms_m`` (None without a path); per-joint drift left out."""
    from dataclasses import fields

    from gaitwalk.cli.check import load_motion
    from gaitwalk.gaitlib.quality import PathError, measure

    motion = load_motion(output, None, fps, None, None)
    if ground is not None:
        motion = replace(motion, ground=ground.height)
    report = measure(motion, ideal).to_dict()
    report.pop("per_joint")
    path = report.pop("path") or {}
    return {**report, **{f"path_{f.name}": path.get(f.name) for f in fields(PathError)}}


# --- a batch ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class JobOutcome:
    """How job ``index`` ended: its report, or the one-line error that failed it, or ``cancelled``
    (the batch was interrupted while it ran: it wrote nothing and counts as not run)."""

    index: int
    report: JobReport | None = None
    error: str | None = None
    cancelled: bool = False


class _Terminated(BaseException):
    """Raised in a worker by SIGTERM while it runs a job, so the job's writes unwind (a
    BaseException, so the job's own error handling does not catch it)."""


_worker_events: Any = None
_worker_stop: Any = None
_in_job = False


def _init_worker(events: Any, stop: Any) -> None:
    """Worker set-up: Ctrl-C is the parent's to handle; SIGTERM unwinds a running job, then exits."""
    global _worker_events, _worker_stop
    _worker_events, _worker_stop = events, stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    events.put(("worker", os.getpid()))


def _on_sigterm(signum: int, frame: object) -> None:
    if _in_job:
        raise _Terminated
    os._exit(128 + signum)


def job_outcome(index: int, job: SynthJob, cancelled: Callable[[], bool] | None = None, keep_identical: bool = False) -> JobOutcome:
    """Run job ``index`` of a batch (measured, for the index): its report, or the one line that
    failed it (``cancelled``, ``keep_identical``: as :func:`run_job`)."""
    from gaitwalk.io.errors import InputError

    try:
        return JobOutcome(index, report=run_job(job, measure=True, cancelled=cancelled, keep_identical=keep_identical))
    except InputError as e:
        return JobOutcome(index, error=e.line())
    except JobCancelled:
        return JobOutcome(index, cancelled=True)
    except Exception as e:  # a crash fails this job alone; the batch goes on
        return JobOutcome(index, error=f"crashed: {type(e).__name__}: {e}")


def _batch_worker(index: int, job: SynthJob) -> JobOutcome | None:
    """Run job ``index`` in a worker; None when the batch was stopped before it began."""
    global _in_job

    if _worker_stop.is_set():
        return None
    # A synchronous queue: the start is on record even if this process dies the next instant.
    _worker_events.put(("start", index, os.getpid()))
    _in_job = True
    try:
        return job_outcome(index, job)
    except _Terminated:
        os._exit(128 + signal.SIGTERM)
    finally:
        _in_job = False


class _Batch:
    """Runs jobs in process pools, reruns the jobs of a pool a dying worker broke, and can be stopped."""

    def __init__(self, jobs: list[SynthJob], workers: int, on_event: Any) -> None:
        import multiprocessing

        self.jobs, self.workers, self.on_event = jobs, workers, on_event
        # Spawned workers start clean: no inherited threads (the progress bar's) or locks.
        self.context = multiprocessing.get_context("spawn")
        self.events = self.context.SimpleQueue()
        self.stop_flag = self.context.Event()
        self.outcomes: dict[int, JobOutcome] = {}
        self.running: dict[int, int] = {}  # job index → worker pid, for jobs begun in this pool
        self.worker_pids: set[int] = set()

    def run(self, indices: list[int]) -> None:
        todo = list(indices)
        while todo:
            begun, waiting = self._pool(todo, self.workers)
            # A job that was running when a worker died may be the killer: run each alone.
            for index in begun:
                again, _ = self._pool([index], 1)
                if again:
                    self._finish(JobOutcome(index, error="its worker process died (killed, out of memory or exited)"))
            if waiting and not begun and len(waiting) == len(todo):
                for index in waiting:  # the pool broke before any job began: nothing will get further
                    self._finish(JobOutcome(index, error="the worker processes died before starting"))
                waiting = []
            todo = waiting

    def _pool(self, indices: list[int], workers: int) -> tuple[list[int], list[int]]:
        """Run ``indices`` in a fresh pool; returns the jobs a broken pool lost, begun and not begun."""
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        from gaitwalk.io.atomic import remove_temporaries

        self.running = {}
        self.worker_pids = set()
        lost: list[int] = []
        with ProcessPoolExecutor(
            workers, mp_context=self.context, initializer=_init_worker, initargs=(self.events, self.stop_flag)
        ) as pool:
            futures: dict[Future[JobOutcome | None], int] = {pool.submit(_batch_worker, i, self.jobs[i]): i for i in indices}
            pending = set(futures)
            try:
                while pending:
                    done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
                    self._drain()
                    for future in done:
                        try:
                            outcome = future.result()
                        except BrokenProcessPool:
                            lost.append(futures[future])
                            continue
                        if outcome is not None:
                            self._finish(outcome)
            except KeyboardInterrupt:
                self._stop(pool)
                raise
        self._drain()
        begun = [i for i in lost if i in self.running]
        for i in begun:
            remove_temporaries(self.jobs[i].output)
        return begun, [i for i in lost if i not in self.running]

    def _stop(self, pool: Any) -> None:
        """Cancel what has not begun and stop every worker; a running job unwinds its write."""
        from gaitwalk.io.atomic import remove_temporaries

        self.stop_flag.set()
        # Cancelled by the pool's own thread, which then drops them: a future cancelled from here
        # could not take the BrokenProcessPool the dying workers give it (Python < 3.12 raises).
        pool.shutdown(wait=False, cancel_futures=True)
        self._drain()
        for pid in self.worker_pids:
            _signal(pid, signal.SIGTERM)
        deadline = time.monotonic() + _STOP_GRACE_S
        while time.monotonic() < deadline and any(_alive(pid) for pid in self.worker_pids):
            time.sleep(0.05)
        for pid in self.worker_pids:
            if _alive(pid):
                _signal(pid, signal.SIGKILL)
        pool.shutdown(wait=True)
        for i in self.running:
            if i not in self.outcomes:
                remove_temporaries(self.jobs[i].output)

    def _drain(self) -> None:
        while not self.events.empty():
            event = self.events.get()
            if event[0] == "worker":
                self.worker_pids.add(event[1])
            else:
                self.running[event[1]] = event[2]
                self.on_event("start", event[1])

    def _finish(self, outcome: JobOutcome) -> None:
        self.outcomes[outcome.index] = outcome
        self.on_event("done", outcome.index, outcome)


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _alive(pid: int) -> bool:
    """Whether worker ``pid`` still runs (a finished child the pool has not reaped yet counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True


# Jobs the summary table lists one by one; a bigger batch lists its failed and unfinished jobs.
_TABLE_ROWS = 200
_DRY_RUN_JOBS = 10


@dataclass(frozen=True)
class BatchOptions:
    """How ``synth --batch`` runs: ``workers`` for the local pool, or a Dask ``scheduler`` address
    (``tcp://host:port`` or ``local:N``) with ``ship_inputs``; ``resume`` skips current outputs;
    ``dry_run`` only lists the jobs; ``force`` lifts the sweep limit."""

    workers: int | None = None
    scheduler: str | None = None
    ship_inputs: bool = False
    resume: bool = False
    dry_run: bool = False
    force: bool = False


def run_batch(manifest: Path, options: BatchOptions | None = None) -> int:
    """Run every job of ``manifest``; print a summary table; return the exit code."""
    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from gaitwalk import __version__
    from gaitwalk.io.batch_file import MAX_JOBS, ManifestError, describe, read_manifest
    from gaitwalk.io.batch_index import IndexWriter, InputHasher, is_current, output_key, read_rows

    options = options or BatchOptions()
    cluster = None
    if options.scheduler is not None:
        from gaitwalk.cli.cluster import check_address

        check_address(options.scheduler)
    try:
        plan = read_manifest(manifest)
        if options.dry_run:
            console.print(f"{plan.count:,} jobs")
            for job in plan.first(_DRY_RUN_JOBS):
                console.print(f"  {escape(describe(job))} → {escape(str(job.output))}", soft_wrap=True)
            if plan.count > _DRY_RUN_JOBS:
                console.print(f"  … and {plan.count - _DRY_RUN_JOBS:,} more")
        jobs = plan.jobs(None if options.force else MAX_JOBS)
    except ManifestError as e:
        for problem in e.problems:
            err_console.print(f"[bold red]error:[/] {escape(problem.line())}", soft_wrap=True)
        return EXIT_BAD_INPUT
    if options.dry_run:
        return 0
    if options.ship_inputs:
        from gaitwalk.cli.cluster import Shipper

        unshippable = next(((job, why) for job in jobs if (why := Shipper.check(job)) is not None), None)
        if unshippable is not None:
            err_console.print(f"[bold red]error:[/] {escape(f'{manifest}: {unshippable[0].label} {unshippable[1]}')}", soft_wrap=True)
            return EXIT_BAD_INPUT
    hasher = InputHasher()
    keys = [output_key(plan.index, job.output) for job in jobs]
    digests = [hasher.digest(job, __version__) for job in jobs]
    index = IndexWriter(plan.index)
    skipped: set[int] = set()
    if options.resume:
        rows = read_rows(plan.index)
        for i, job in enumerate(jobs):
            if is_current(rows.get(keys[i]), digests[i], job.output):
                skipped.add(i)
                index.rows[keys[i]] = rows[keys[i]]
    todo = [i for i in range(len(jobs)) if i not in skipped]
    if options.scheduler is not None and todo:
        from gaitwalk.cli.cluster import connect

        cluster = connect(options.scheduler, __version__)
    started = time.perf_counter()
    progress = Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
    )
    where = cluster.describe() if cluster is not None else f"{min(len(todo), options.workers or os.cpu_count() or 1)} worker(s)"
    task = progress.add_task(f"{len(todo)} jobs on {where}", total=len(todo))
    running: set[int] = set()
    failed = 0
    outcomes: dict[int, JobOutcome] = {}

    def on_event(kind: str, i: int, outcome: JobOutcome | None = None) -> None:
        nonlocal failed
        if kind == "start":
            running.add(i)
        elif outcome is not None:
            running.discard(i)
            outcomes[i] = outcome
            failed += outcome.error is not None
            if outcome.report is not None:
                index.add(index_row(jobs[i], keys[i], digests[i], hasher, outcome.report, __version__))
            progress.advance(task)
        shown = sorted(running)[:8]
        names = escape(", ".join(jobs[i].label for i in shown) + (" …" if len(running) > len(shown) else ""))
        progress.update(task, description=f"{failed} failed" + (f" · running {names}" if running else ""))

    interrupted = False
    lost: str | None = None
    with progress:
        try:
            if cluster is not None:
                lost = cluster.run(jobs, todo, on_event, ship_inputs=options.ship_inputs)
            elif todo:
                batch = _Batch(jobs, min(len(todo), options.workers or os.cpu_count() or 1), on_event)
                batch.run(todo)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if cluster is not None:
                cluster.close(jobs)
    index.finish(keys)
    _print_summary(manifest, jobs, outcomes, skipped, "scheduler lost" if lost is not None else "interrupted")
    done = sum(o.report is not None for o in outcomes.values())
    skipped_note = f", {len(skipped)} already current (skipped)" if options.resume else ""
    console.print(f"{done} of {len(jobs)} jobs written, {failed} failed{skipped_note}, in {time.perf_counter() - started:.1f} s")
    if cluster is not None and cluster.requeued:
        console.print(f"Dask gave {cluster.requeued} job(s) to another worker after theirs was lost")
    if interrupted:
        err_console.print("[bold red]interrupted:[/] stopped every worker; jobs not finished wrote nothing")
        return EXIT_INTERRUPTED
    if lost is not None:
        err_console.print(
            f"[bold red]error:[/] {escape(lost)}; {len(outcomes)} of {len(todo)} jobs finished and their outputs are kept: "
            "run again with --resume for the rest",
            soft_wrap=True,
        )
        return EXIT_SCHEDULER_LOST
    return EXIT_JOBS_FAILED if failed else 0


def index_row(job: SynthJob, key: str, digest: str, hasher: Any, report: JobReport, version: str) -> dict[str, Any]:
    """The index row of a job that wrote its output (see :mod:`gaitwalk.io.batch_index`)."""
    inputs = hasher.inputs(job)
    return {
        "output": key,
        "job": job.label,
        "digest": digest,
        "version": version,
        "clip": str(job.clip) if job.clip is not None else None,
        "clip_sha256": inputs["clip"],
        "anim": None if job.anim is None else str(job.anim),
        "profile": str(job.profile) if job.profile is not None else None,
        "profile_sha256": inputs["profile"],
        "trajectory": str(job.trajectory) if job.trajectory is not None else None,
        "generated_path": job.path.key() if job.path is not None else None,
        "trajectory_sha256": inputs["trajectory"],
        "terrain": str(job.terrain) if job.terrain is not None else None,
        "terrain_sha256": inputs.get("terrain"),
        "character": str(job.character) if job.character is not None else None,
        "character_sha256": inputs["character"],
        "fps": job.fps,
        "in_place": job.in_place,
        "root_motion": job.root_motion,
        "frames": report.frames,
        "duration_s": (report.frames - 1) / report.fps,
        "distance_m": report.travel,
        "speed_min": report.speeds[0],
        "speed_max": report.speeds[1],
        "steps": report.steps,
        "clamped_frames": report.clamped_frames,
        "seconds": report.seconds,
        "output_bytes": report.output_bytes,
        "output_sha256": report.output_sha256,
        **{f"check_{k}": v for k, v in (report.check or {}).items()},
    }


def _print_summary(manifest: Path, jobs: list[SynthJob], outcomes: dict[int, JobOutcome], skipped: set[int], unfinished: str) -> None:
    """The summary table (every job, or for a big batch those that did not succeed), then each
    failure again in full, one line each, for logs and copying (the table may wrap it)."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=f"gaitwalk synth --batch {manifest}", title_justify="left")
    for column in ("job", "output", "frames", "seconds", "status"):
        table.add_column(column, justify="right" if column in ("frames", "seconds") else "left", overflow="fold")

    def unsuccessful(i: int) -> bool:
        outcome = outcomes.get(i)
        return i not in skipped and (outcome is None or outcome.error is not None)

    listed = range(len(jobs)) if len(jobs) <= _TABLE_ROWS else (i for i in range(len(jobs)) if unsuccessful(i))
    shown = 0
    for i in listed:
        if shown == _TABLE_ROWS:
            break
        shown += 1
        job, outcome = jobs[i], outcomes.get(i)
        label, output = escape(job.label), escape(str(job.output))
        if i in skipped:
            table.add_row(label, output, "", "", "[dim]current (skipped)[/]")
        elif outcome is None:
            table.add_row(label, output, "", "", f"[yellow]not run ({unfinished})[/]")
        elif outcome.report is not None:
            table.add_row(label, output, str(outcome.report.frames), f"{outcome.report.seconds:.1f}", "[green]ok[/]")
        else:
            table.add_row(label, output, "", "", f"[red]failed:[/] {escape(outcome.error or '')}")
    if len(jobs) > _TABLE_ROWS:
        table.caption = f"{len(jobs):,} jobs: listed are the first {shown} that did not succeed"
    console.print(table)
    for i, outcome in sorted(outcomes.items()):
        if outcome.error is not None:
            err_console.print(f"[red]failed[/] {escape(jobs[i].label)}: {escape(outcome.error)}", soft_wrap=True)
