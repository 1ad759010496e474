"""``synth --batch --scheduler``: a batch's jobs on a Dask cluster.

``ADDRESS`` is ``tcp://host:port`` of a running scheduler (``dask scheduler``, dask-jobqueue's
SLURM/PBS clusters, dask-kubernetes...) or ``local:N``, a LocalCluster of N worker processes here.
Workers need gaitwalk installed, the same version as this command: they are asked before any job
is sent, and every task checks again (a worker may join later). Jobs go to the workers in tasks of
a few consecutive jobs (:func:`chunks`: a task costs a few milliseconds and a scheduler round trip,
a job some hundreds), submitted a window at a time, so the scheduler holds a few dozen tasks
however large the batch.

Faults: a job's bad input or crash is its result (an error line), so Dask never retries it; a
worker that dies mid-task makes the scheduler run the task elsewhere (Dask's ``allowed-failures``
bounds how often; a task of several jobs that fails so is split into one task per job, so the
killer fails alone). A job whose output already holds the bytes it makes leaves it be, so the
jobs a dead worker had finished are not written twice by the rerun. Outputs are written
atomically, so a killed job leaves no partial file (its staging folder is removed here). Ctrl-C
tells every worker the batch is cancelled (a worker plugin), which a job checks before it starts
and before it writes; the tasks running are waited for and what they finished is reported. A
lost scheduler ends the batch with the finished jobs kept.

A local cluster is set up for throughput (benchmarks/bench_batch.py compares it with the process
pool): its workers are forked by a fork server that has imported Dask and the job's modules once
(spawned, each imported them, for over a second of CPU), no statistical profiler sampling
every running job's stack for a dashboard, no work stealing, an event-loop health check once a
second rather than 50 times, memory and system monitors once a second and every 2 s rather than
10 and 2 times a second (they kept an idle cluster's processes busy for 29 ms of CPU a second,
now 13), and none of Dask's ``MALLOC_TRIM_THRESHOLD_`` in its workers' environment, which makes
every large array a fresh mapping to fault in (twice the page faults of a pool worker).

Only this module, :mod:`gaitwalk.cli.cluster_events` and :mod:`gaitwalk.cli.cluster_worker` (which
runs on the workers) import Dask (the ``cluster`` extra).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import logging
import queue
import re
import tempfile
import time
import uuid
import warnings
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from gaitwalk.io.batch_file import SynthJob
from gaitwalk.io.clips import USD_SUFFIXES
from gaitwalk.io.errors import InputError

INSTALL = "pip install 'gaitwalk[cluster]'"
CONNECT_TIMEOUT_S = 5.0
MAX_LOCAL_WORKERS = 512
_POLL_S = 0.05
MAX_CHUNK = 8
# How often a job is run again after its finished result died with its worker, before it fails.
LOST_RESULT_TRIES = 3
# How many of its recent transitions, events (per topic) and messages (per connection) a Dask
# process keeps for debugging (distributed.admin.low-level-log-length), in this process and a local
# cluster's. A task's message holds its jobs (with --ship-inputs, their files too), and Dask's 1,000
# messages a worker's connection kept every task of a 2,000-job sweep on two workers: the scheduler
# grew 2.4 MB per 1,000 jobs throughout.
LOW_LEVEL_LOG_LENGTH = 32
# How many samples of its CPU, memory, network and disk use a Dask process keeps for the dashboard's
# plots (distributed.admin.system-monitor.log-length). Dask's 7,200 (an hour at its 0.5 s, 276 bytes
# a sample) grow a scheduler by 2 MB over its first hour, 0.3 MB per 1,000 jobs of a sweep.
SYSTEM_MONITOR_SAMPLES = 120
# Both, as set for this process and so for a local cluster's scheduler and workers.
HISTORY_LENGTHS = {
    "distributed.admin.low-level-log-length": LOW_LEVEL_LOG_LENGTH,
    "distributed.admin.system-monitor.log-length": SYSTEM_MONITOR_SAMPLES,
}
# How long Ctrl-C waits for the running tasks to end (their running jobs to reach their check), in seconds.
_STOP_WAIT_S = 10.0
_TCP = re.compile(r"tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")
_LOCAL = re.compile(r"local:(\d+)")


def check_address(address: str) -> None:
    """InputError (one line) when ``address`` is neither ``tcp://host:port`` nor ``local:N``, or Dask is not installed."""
    tcp, local = _TCP.fullmatch(address), _LOCAL.fullmatch(address)
    if tcp is not None and not 0 < int(tcp.group(2)) < 65536:
        tcp = None
    if local is not None and not 0 < int(local.group(1)) <= MAX_LOCAL_WORKERS:
        raise InputError(None, "--scheduler", f"local:N takes 1 to {MAX_LOCAL_WORKERS} worker processes, got {address!r}")
    if tcp is None and local is None:
        raise InputError(None, "--scheduler", f"expected tcp://HOST:PORT of a Dask scheduler or local:N, got {address!r}")
    if importlib.util.find_spec("distributed") is None:
        raise InputError(None, "--scheduler", f"running on a Dask cluster needs Dask: {INSTALL}")


def chunks(todo: list[int], threads: int) -> Iterator[list[int]]:
    """The jobs ``todo`` in Dask tasks of consecutive jobs: each task up to :data:`MAX_CHUNK` jobs,
    and an eighth of the jobs left per worker thread (so the last tasks are single jobs, and no
    worker is left idle while another works through a long task at the end). A task costs its
    worker and this process a few milliseconds each, and a round trip to the scheduler between
    two tasks; a few jobs in one spread that."""
    start = 0
    while start < len(todo):
        size = max(1, min(MAX_CHUNK, (len(todo) - start) // (8 * max(1, threads))))
        yield todo[start : start + size]
        start += size


def worker_version() -> str:
    """The gaitwalk version a worker runs (sent to every worker before the batch)."""
    import gaitwalk

    return gaitwalk.__version__


def connect(address: str, version: str) -> Cluster:
    """A client of the cluster at ``address`` whose workers all run gaitwalk ``version``;
    InputError (one line) when it cannot be reached in :data:`CONNECT_TIMEOUT_S` or a worker runs
    another version."""
    import dask
    from distributed import Client, LocalCluster

    # The batch reports what happens to its jobs itself; Dask's own log lines and warnings (its
    # loggers have levels of their own) would break the one-line errors and the progress bar.
    for name in ["distributed", *logging.Logger.manager.loggerDict]:
        if name.startswith("distributed"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
    dask.config.set(HISTORY_LENGTHS)
    local = None
    if address.startswith("local:"):
        environ = dask.config.get("distributed.nanny.pre-spawn-environ")
        dask.config.set(
            {
                # One job per worker at a time: what the scheduler says is processing is what runs,
                # and a worker's death counts against the job it ran alone (Dask counts it against
                # every task processing there, towards allowed-failures), so none is prefetched.
                "distributed.scheduler.worker-saturation": 1.0,
                # Set for throughput (see the module's docstring). With no job waiting on a worker,
                # none can be stolen; the event-loop health check only ever logs; a job's memory is
                # small, and a runaway one is still stopped within a second.
                "distributed.worker.profile.enabled": False,
                "distributed.scheduler.work-stealing": False,
                "distributed.admin.tick.interval": "1s",
                "distributed.worker.memory.monitor-interval": "1s",
                "distributed.admin.system-monitor.interval": "2s",
                "distributed.nanny.pre-spawn-environ": {k: v for k, v in environ.items() if k != "MALLOC_TRIM_THRESHOLD_"},
                "distributed.worker.multiprocessing-method": "forkserver",
            }
        )
        _preload_fork_server()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            local = LocalCluster(
                n_workers=int(address.split(":")[1]),
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.CRITICAL,
                preload=["gaitwalk.cli.cluster_worker"],
            )
        client = Client(local, set_as_default=False)
    else:
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError) as e:
            raise InputError(None, f"--scheduler {address}", f"cannot reach the scheduler in {CONNECT_TIMEOUT_S:g} s ({e})") from None
    cluster = Cluster(client, local, address, version)
    try:
        cluster.check_versions()
    except InputError:
        cluster.close([])
        raise
    return cluster


# What a job imports (lazily, in gaitwalk.cli.synth.run_job): a local cluster's fork server imports
# them once, and the workers it forks start with them rather than each importing them again.
JOB_MODULES = (
    "gaitwalk.api", "gaitwalk.cli.check", "gaitwalk.cli.cluster", "gaitwalk.cli.synth", "gaitwalk.gaitlib.model",
    "gaitwalk.gaitlib.quality", "gaitwalk.gaitlib.retarget", "gaitwalk.gaitlib.synthesize", "gaitwalk.io.batch_index",
    "gaitwalk.io.export", "gaitwalk.io.profile_file", "gaitwalk.io.terrain_file",
)  # fmt: skip


def _preload_fork_server() -> None:
    """A local cluster's workers are forked by a fork server (a process started clean, as spawn
    starts one) that has imported Dask and :data:`JOB_MODULES`, rather than spawned one by one,
    each importing them again (over a second of CPU a worker)."""
    import multiprocessing

    from distributed.utils import get_mp_context

    get_mp_context()  # Dask sets its own preloads once, the first time; these replace them
    multiprocessing.get_context("forkserver").set_forkserver_preload(["distributed", "gaitwalk.cli.cluster_worker", *JOB_MODULES])


def _stop_fork_server() -> None:
    """End the fork server once its workers are gone, and reap it, so the CPU time it and its
    workers spent is this process's children's (as a pool's workers' is); it would otherwise end
    only when this process does, unreaped. Python has no public call for it."""
    import multiprocessing.forkserver

    with contextlib.suppress(Exception):
        multiprocessing.forkserver._forkserver._stop()  # type: ignore[attr-defined]


class Cluster:
    """The batch's side of a Dask cluster: runs jobs, reports their events, cancels, closes."""

    def __init__(self, client: Any, local: Any, address: str, version: str) -> None:
        self.client, self.local, self.address, self.version = client, local, address, version
        self.prefix = f"gaitwalk-{uuid.uuid4().hex[:12]}"
        self.events: queue.SimpleQueue[dict[str, Any]] = queue.SimpleQueue()
        self.requeued = 0
        self.lost_attempts: set[int] = set()  # jobs a worker died running (they may have left temporaries)
        self.lost_results: dict[int, int] = {}  # jobs whose results died with their workers, and how often
        self.started: set[int] = set()
        self.reported: set[int] = set()
        self.futures: dict[Any, int] = {}  # submitted and not yet reported → task
        self.tasks: list[list[int]] = []  # task → the indices of the jobs it runs, in order
        self.cancelled = False
        self.jobs: list[SynthJob] = []
        self.shipper: Shipper | None = None
        self.completed: Any = None

    def check_versions(self) -> None:
        try:
            versions: dict[str, str] = self.client.run(worker_version)
        except Exception as e:
            problem = f"cannot ask the workers their gaitwalk version ({type(e).__name__}: {e})"
            raise InputError(None, f"--scheduler {self.address}", problem) from None
        other = sorted((v, w) for w, v in versions.items() if v != self.version)
        if other:
            workers = ", ".join(f"{w} runs gaitwalk {v}" for v, w in other[:3]) + (f" and {len(other) - 3} more" if len(other) > 3 else "")
            raise InputError(
                None, f"--scheduler {self.address}", f"{workers}; this is gaitwalk {self.version}: install the same version everywhere"
            )

    def describe(self) -> str:
        workers = self.client.scheduler_info(n_workers=-1)["workers"]
        threads = sum(w.get("nthreads", 1) for w in workers.values())
        return f"{len(workers)} Dask worker(s), {threads} thread(s) at {self.address if self.local is None else 'local'}"

    def run(self, jobs: list[SynthJob], todo: list[int], on_event: Callable[..., None], ship_inputs: bool = False) -> str | None:
        """Run jobs ``todo`` of ``jobs``, calling ``on_event("start", i)`` and ``on_event("done",
        i, outcome)``; returns why the batch stopped early (the scheduler was lost), or None."""
        import cloudpickle
        from distributed import as_completed

        from gaitwalk.cli import cluster_events

        # The plugin goes to the scheduler by value: the scheduler needs no gaitwalk.
        cloudpickle.register_pickle_by_value(cluster_events)
        self.client.register_plugin(cluster_events.BatchEvents(self.prefix))
        self.client.subscribe_topic(self.prefix, lambda event: self.events.put(event[1]))
        threads = sum(w.get("nthreads", 1) for w in self.client.scheduler_info(n_workers=-1)["workers"].values())
        window = max(16, 4 * threads)
        self.shipper = Shipper() if ship_inputs else None
        self.jobs = jobs
        pending = chunks(todo, threads)
        self.completed = as_completed(loop=self.client.loop)

        def top_up() -> None:
            while len(self.futures) < window and (chunk := next(pending, None)) is not None:
                self._submit(chunk)

        try:
            return self._loop(top_up, on_event)
        except KeyboardInterrupt:
            self._interrupt(on_event)
            raise

    def _submit(self, chunk: list[int]) -> None:
        task = len(self.tasks)
        self.tasks.append(chunk)
        chunk_jobs = [self.jobs[i] for i in chunk]
        shipped = self.shipper.bundle(chunk_jobs) if self.shipper is not None else None
        future = self.client.submit(
            run_on_worker, chunk, chunk_jobs, self.version, shipped, self.prefix, key=f"{self.prefix}-{task}", pure=False, retries=0
        )
        self.futures[future] = task
        self.completed.add(future)

    def _loop(self, top_up: Callable[[], None], on_event: Callable[..., None]) -> str | None:
        from gaitwalk.cli.synth import JobOutcome
        from gaitwalk.io.atomic import remove_temporaries

        top_up()
        while self.futures:
            self._drain(on_event)
            done = self.completed.next_batch(block=False)
            if not done:
                if self.client.status not in ("running", "connecting"):
                    return "lost the Dask scheduler"
                time.sleep(_POLL_S)
                continue
            for future in done:
                task = self.futures[future]
                chunk = self.tasks[task]
                try:
                    outcomes = self._outcomes(future, chunk)
                except OSError:  # the result could not be fetched from where it was kept
                    outcomes = None
                if outcomes is None:
                    if future.status == "cancelled" or self.client.status != "running":
                        return "lost the Dask scheduler"
                    # The scheduler is there but the result is not: the task finished on a worker
                    # that died before its result was fetched. The scheduler runs it again while
                    # this client holds the future (its jobs find their outputs already written,
                    # byte for byte, and leave them); wait for that run, a few times at most.
                    self.lost_results[task] = self.lost_results.get(task, 0) + 1
                    self.lost_attempts.update(chunk)
                    if self.lost_results[task] <= LOST_RESULT_TRIES:
                        self.completed.add(future)
                        continue
                    error = f"its result was lost with its worker on each of {LOST_RESULT_TRIES} tries"
                    outcomes = [JobOutcome(i, error=error) for i in chunk]
                del self.futures[future]
                future.release()
                if not outcomes:  # its worker died on each try: its jobs are run again one task each
                    for i in chunk:
                        self._submit([i])
                    continue
                self._drain(on_event)
                for outcome in outcomes:
                    if outcome.index in self.lost_attempts:
                        # A worker killed mid-write left its staging folder; no attempt runs any more.
                        remove_temporaries(self.jobs[outcome.index].output)
                    self._report(on_event, outcome.index, outcome)
            top_up()
        self._drain(on_event)
        return None

    @staticmethod
    def _outcomes(future: Any, chunk: list[int]) -> list[Any] | None:
        """The JobOutcomes of a completed future's jobs; None when it was cancelled; [] when its
        worker died on every try and it holds several jobs (so the killer is found alone)."""
        from distributed.scheduler import KilledWorker

        from gaitwalk.cli.synth import JobOutcome

        if future.status == "finished":
            outcomes: list[Any] = future.result()
            return outcomes
        if future.status == "error":
            error = future.exception()
            if isinstance(error, KilledWorker):
                if len(chunk) > 1:
                    return []
                tries = error.allowed_failures + 1
                return [JobOutcome(chunk[0], error=f"its worker process died (killed, out of memory or exited) on each of {tries} tries")]
            return [JobOutcome(i, error=f"failed on the cluster: {type(error).__name__}: {error}") for i in chunk]
        return None

    def _report(self, on_event: Callable[..., None], i: int, outcome: Any) -> None:
        if i in self.reported:
            return
        self.reported.add(i)
        on_event("done", i, outcome)

    def _drain(self, on_event: Callable[..., None]) -> None:
        while not self.events.empty():
            event = self.events.get()
            chunk = self.tasks[event["task"]]
            if event["event"] == "start":
                self.started.update(chunk)
                for i in chunk:
                    on_event("start", i)
            elif event["event"] == "requeue":
                self.requeued += len(chunk)
                self.lost_attempts.update(chunk)

    def _interrupt(self, on_event: Callable[..., None]) -> None:
        """Ctrl-C: no job starts or writes from now on (each checks its worker's cancelled batches
        before it starts and before it writes); the tasks running are waited for (each ends once
        its running job reaches its check, or finishes writing) and the jobs they finished are
        reported; what is left after :data:`_STOP_WAIT_S` is cancelled."""
        from distributed import wait

        from gaitwalk.cli.cluster_worker import CancelBatch

        self.cancelled = True
        # Returns once every worker has it; the scheduler gives it to workers that join later too.
        with contextlib.suppress(Exception):
            self.client.register_plugin(CancelBatch(self.prefix), name=self._cancel_plugin)
        with contextlib.suppress(Exception):
            wait(list(self.futures), timeout=_STOP_WAIT_S)
        self._drain(on_event)
        for future in list(self.futures):
            if future.status == "finished":
                for outcome in future.result():
                    if not outcome.cancelled:
                        self._report(on_event, outcome.index, outcome)
        with contextlib.suppress(Exception):
            self.client.cancel(list(self.futures), force=True)

    @property
    def _cancel_plugin(self) -> str:
        return f"{self.prefix}-cancel"

    def close(self, jobs: list[SynthJob]) -> None:
        """Disconnect (and stop a local cluster), then remove the temporary files of jobs that were
        killed mid-write on a local cluster: those that started and did not finish, or lost a
        worker on the way (a directory listing per such job, not per job of the batch)."""
        from gaitwalk.io.atomic import remove_temporaries

        with contextlib.suppress(Exception):
            self.client.unregister_scheduler_plugin(self.prefix)
        if self.cancelled:
            with contextlib.suppress(Exception):
                self.client.unregister_worker_plugin(self._cancel_plugin)
        with contextlib.suppress(Exception):
            self.client.close(timeout=CONNECT_TIMEOUT_S)
        if self.local is not None:
            with contextlib.suppress(Exception):
                self.local.close(timeout=CONNECT_TIMEOUT_S)
            _stop_fork_server()
            for i in (self.started - self.reported) | self.lost_attempts:
                remove_temporaries(jobs[i].output)


# --- on the worker --------------------------------------------------------------------------------


class Shipper:
    """The input files of a batch's jobs, to send with them to workers that cannot read them: each
    file a job names (clip, character, profile, trajectory, rig maps) with the files those name in
    turn (a glTF's buffers and images, a USD stage's layers and assets), each read once."""

    def __init__(self) -> None:
        self.files: dict[Path, dict[str, bytes]] = {}

    @staticmethod
    def check(job: SynthJob) -> str | None:
        """Why ``job``'s inputs cannot be shipped (one line), or None."""
        if job.terrain is not None:
            return f"walks on {job.terrain}, but --ship-inputs ships no ground: give the workers the ground on a shared file system"
        outside = _outside_dependency(job.character) if job.character is not None else None
        if outside is not None:
            return f"its character {job.character} uses {outside}, outside the character's folder, which --ship-inputs does not ship"
        return None

    def bundle(self, jobs: list[SynthJob]) -> dict[str, dict[str, bytes]]:
        """``{input path: {path relative to its folder: bytes}}`` for every input of ``jobs``."""
        bundle = {}
        for job in jobs:
            for role in SHIPPED:
                path = getattr(job, role)
                if path is not None:
                    if path not in self.files:
                        self.files[path] = _with_dependencies(path)
                    bundle[str(path)] = self.files[path]
        return bundle


# The job's fields that name input files --ship-inputs sends (a ground is not sent).
SHIPPED = ("clip", "character", "profile", "trajectory", "rig", "character_rig")


def _with_dependencies(path: Path) -> dict[str, bytes]:
    """``path``'s bytes under its own name and those of the files it names inside its folder
    (other references fail on the worker as they would here)."""
    from gaitwalk.io.gltf import gltf_dependencies

    folder = path.resolve().parent
    files = {path.name: path.read_bytes()}
    suffix = path.suffix.lower()
    named = gltf_dependencies(path) if suffix in (".gltf", ".glb") else _usd_dependencies(path) if suffix in USD_SUFFIXES else []
    for relative in named:
        target = (folder / relative).resolve()
        if target.is_relative_to(folder) and target.is_file():
            files[target.relative_to(folder).as_posix()] = target.read_bytes()
    return files


@functools.cache
def _outside_dependency(path: Path) -> str | None:
    """A file outside its folder a USD stage uses (the first), or None (always None for other files)."""
    if path.suffix.lower() not in USD_SUFFIXES or not path.is_file():
        return None
    return next((f for f in _usd_dependencies(path) if f.startswith("../") or Path(f).is_absolute()), None)


def _usd_dependencies(path: Path) -> list[str]:
    """The layers and assets a USD stage uses beside its own, relative to its folder (a path
    that leaves it starts with ``../``, or is absolute on another drive)."""
    import os

    from pxr import Sdf, UsdUtils

    layers, assets, _ = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(path)))
    folder, root = path.resolve().parent, path.resolve()
    found = []
    for real in [layer.realPath for layer in layers] + [str(asset) for asset in assets]:
        if not real or "[" in real or Path(real).resolve() == root:  # itself, or a layer inside its package
            continue
        try:
            found.append(Path(os.path.relpath(Path(real).resolve(), folder)).as_posix())
        except ValueError:  # another drive
            found.append(real)
    return found


@contextlib.contextmanager
def _unpacked(jobs: list[SynthJob], shipped: dict[str, dict[str, bytes]] | None) -> Iterator[tuple[list[SynthJob], Callable[[str], str]]]:
    """The jobs reading their shipped inputs from a temporary folder (each input in a folder of
    its own, with the files it names beside it), and how to say their messages with the original paths."""
    if not shipped:
        yield jobs, lambda line: line
        return
    with tempfile.TemporaryDirectory(prefix="gaitwalk-inputs-") as folder:
        local: dict[str, Path] = {}
        for n, (original, files) in enumerate(shipped.items()):
            for relative, data in files.items():
                path = Path(folder, str(n), relative)
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
            local[original] = Path(folder, str(n), Path(original).name)

        def originals(line: str) -> str:
            for original, path in local.items():
                line = line.replace(str(path), original)
            return line

        def unpacked(job: SynthJob) -> SynthJob:
            inputs: dict[str, Any] = {role: local[str(path)] for role in SHIPPED if (path := getattr(job, role)) is not None}
            return replace(job, **inputs)

        yield [unpacked(job) for job in jobs], originals


def run_on_worker(
    indices: list[int], jobs: list[SynthJob], version: str, shipped: dict[str, dict[str, bytes]] | None, prefix: str
) -> list[Any]:
    """Jobs ``indices`` (``jobs``) one after the other on a Dask worker: their JobOutcomes, never
    an exception (a bad input or crash is a job's result, so Dask does not retry it; only the
    worker's death does). A job whose output already holds the bytes it makes leaves it as it is,
    so a task run again after its worker died writes nothing twice. Once the batch is cancelled,
    the jobs not started yet are cancelled outcomes."""
    import gaitwalk
    from gaitwalk.cli.synth import JobOutcome, job_outcome

    if gaitwalk.__version__ != version:
        from distributed import get_worker

        mine = gaitwalk.__version__
        error = f"worker {get_worker().address} runs gaitwalk {mine}; this batch is gaitwalk {version}"
        return [JobOutcome(i, error=error) for i in indices]
    from gaitwalk.cli.cluster_worker import cancelled_batches

    def cancelled() -> bool:
        return prefix in cancelled_batches

    outcomes = []
    with _unpacked(jobs, shipped) as (local, originals):
        for i, job in zip(indices, local, strict=True):
            outcome = JobOutcome(i, cancelled=True) if cancelled() else job_outcome(i, job, cancelled=cancelled, keep_identical=True)
            outcomes.append(replace(outcome, error=originals(outcome.error)) if outcome.error is not None else outcome)
    return outcomes
