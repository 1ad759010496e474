"""``gaitwalk synth --batch --scheduler``: the batch on a real Dask cluster.

A scheduler and its workers are started as separate processes on 127.0.0.1 with the ``dask``
command line (the ``cluster`` extra), and killed as a real fault would: a worker with SIGKILL mid-run,
the scheduler likewise. ``local:N`` clusters run the same jobs in worker processes of the batch.
Walks are short (2-3 s at 30 fps) so the whole module takes well under a minute or two.
"""

from __future__ import annotations

import collections
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from gaitwalk import __version__
from gaitwalk.cli.app import app
from gaitwalk.io.gltf import read_gltf

distributed = pytest.importorskip("distributed", reason="the cluster extra (pip install '.[cluster]') is not installed")

runner = CliRunner()
DASK = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
JOBS = 40
SWEEP = f"""\
sweep:
  paths:
    - random_walk: {{duration: 2.5, speed: 1.3, seed: 1, count: {JOBS}}}
  fps: 30
  output: out/{{path}}_{{seed}}.glb
"""


def gaitwalk(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "gaitwalk", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
    )


def hooks(folder: Path, text: str) -> dict[str, str]:
    """An environment whose Python processes all run ``text`` first (a sitecustomize)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sitecustomize.py").write_text(text)
    return {"PYTHONPATH": os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")])}


# Hooks below act in worker processes only, told apart by their command lines: a dask worker's
# nanny spawns its worker process; a local cluster's workers are forked by a fork server (whose
# own imports the workers inherit, so a hook acts in the fork server too).


def hidden(folder: Path) -> list[Path]:
    """Temporary files or staging folders of atomic writes left anywhere under ``folder``."""
    return [p for p in folder.rglob(".*")]


class DaskProcesses:
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, each in a session of its own
    so it can be killed whole (a worker is a nanny and its worker process)."""

    def __init__(self, folder: Path, workers: int, env: dict[str, str] | None = None) -> None:
        assert DASK is not None, "the dask command is not installed"
        self.folder, self.env = folder, {**os.environ, **(env or {})}
        folder.mkdir(parents=True, exist_ok=True)
        self.file = folder / "scheduler.json"
        here = ("--host", "127.0.0.1", "--no-dashboard")
        self.scheduler = self._start("scheduler", *here, "--port", "0", "--scheduler-file", str(self.file))
        deadline = time.monotonic() + 60
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline and self.scheduler.poll() is None, "the scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written whole before the scheduler listens; let it settle
        self.address = json.loads(self.file.read_text())["address"]
        self.workers = [
            self._start("worker", self.address, *here, "--nthreads", "1", "--nworkers", "1", "--name", f"w{i}") for i in range(workers)
        ]
        with distributed.Client(self.address, timeout=30) as client:
            client.wait_for_workers(workers, timeout=60)

    def _start(self, *args: str) -> subprocess.Popen[bytes]:
        log = open(self.folder / f"{args[0]}-{time.monotonic_ns()}.log", "wb")  # the process keeps it open
        return subprocess.Popen([DASK, *args], stdout=log, stderr=subprocess.STDOUT, start_new_session=True, env=self.env)

    @staticmethod
    def kill(process: subprocess.Popen[bytes]) -> None:
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait(timeout=30)

    def close(self) -> None:
        for process in [*self.workers, self.scheduler]:
            self.kill(process)


# In worker processes: every output renamed into place (out of its staging folder) leaves a mark in MARKS,
# and the process that has just put DIE_AFTER in place kills itself (once in all: a "died" mark).
RECORD_REPLACES = """\
import os
import signal
import sys
import time
from pathlib import Path

if "spawn_main" in " ".join(sys.orig_argv) or "forkserver" in " ".join(sys.orig_argv):
    marks = Path(os.environ["MARKS"])
    replace = os.replace

    def recorded(src, dst, *args, **kwargs):
        replace(src, dst, *args, **kwargs)
        name = Path(dst).name
        if name.endswith(".glb") and not Path(dst).parent.name.endswith(".staging"):  # not the writer's own, inside staging
            (marks / f"{name}.{os.getpid()}.{time.monotonic_ns()}").touch()
            if name == os.environ.get("DIE_AFTER"):
                try:
                    os.close(os.open(marks / "died", os.O_CREAT | os.O_EXCL))
                except FileExistsError:
                    return
                os.kill(os.getpid(), signal.SIGKILL)

    os.replace = recorded
"""


def replaced(marks: Path) -> dict[str, int]:
    """How often each output was renamed into place (RECORD_REPLACES' marks)."""
    names = [p.name.rsplit(".", 2)[0] for p in marks.iterdir() if p.name != "died"]
    return {name: names.count(name) for name in set(names)}


@pytest.fixture
def dask_processes(tmp_path: Path) -> Iterator[DaskProcesses]:
    (tmp_path / "marks").mkdir()
    env = {**hooks(tmp_path / "hooks", RECORD_REPLACES), "MARKS": str(tmp_path / "marks")}
    processes = DaskProcesses(tmp_path / "dask", workers=2, env=env)
    yield processes
    processes.close()


@pytest.fixture(scope="module")
def pool_outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The 40-job sweep run by today's process pool: what every cluster run must reproduce."""
    folder = tmp_path_factory.mktemp("pool")
    (folder / "jobs.yaml").write_text(SWEEP)
    result = runner.invoke(app, ["synth", "--batch", str(folder / "jobs.yaml"), "--jobs", "2"])
    assert result.exit_code == 0, result.output
    return {p.name: p.read_bytes() for p in (folder / "out").iterdir()}


def test_a_killed_worker_loses_no_job_and_resume_skips_them_all(
    tmp_path: Path, dask_processes: DaskProcesses, pool_outputs: dict[str, bytes]
) -> None:
    (tmp_path / "jobs.yaml").write_text(SWEEP)
    out = tmp_path / "out"
    proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", dask_processes.address)
    deadline = time.monotonic() + 180
    while len(list(out.glob("*.glb")) if out.exists() else []) < 8:
        assert time.monotonic() < deadline and proc.poll() is None, "the batch never got going"
        time.sleep(0.05)
    dask_processes.kill(dask_processes.workers[0])
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    assert f"{JOBS} of {JOBS} jobs written, 0 failed" in stdout, stdout
    # The worker was killed with jobs of its own: the scheduler gave them to the other one.
    assert "to another worker after theirs was lost" in stdout, stdout
    assert sorted(p.name for p in out.iterdir()) == sorted(pool_outputs), "missing or stray outputs"
    assert not hidden(tmp_path / "out"), hidden(tmp_path / "out")
    for path in out.iterdir():
        assert read_gltf(path, fps=30).clip.num_frames >= 75
        assert path.read_bytes() == pool_outputs[path.name], f"{path.name} differs from the process pool's"
    rows = [json.loads(line) for line in (tmp_path / "index.jsonl").read_text().splitlines()]
    assert sorted(r["output"] for r in rows) == sorted(f"out/{name}" for name in pool_outputs)
    # Jobs the killed worker had finished (their results lost with it) were run again, and left
    # their outputs as the first run wrote them.
    assert replaced(tmp_path / "marks") == dict.fromkeys(pool_outputs, 1)

    written = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", dask_processes.address, "--resume")
    stdout, stderr = again.communicate(timeout=120)
    assert again.returncode == 0, stdout + stderr
    assert f"0 of {JOBS} jobs written, 0 failed, {JOBS} already current (skipped)" in stdout, stdout
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == written


def test_a_local_cluster_writes_the_bytes_of_the_process_pool(tmp_path: Path, pool_outputs: dict[str, bytes]) -> None:
    (tmp_path / "jobs.yaml").write_text(SWEEP)
    result = runner.invoke(app, ["synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", "local:2"])
    assert result.exit_code == 0, result.output
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == pool_outputs


def history(logs: dict[str, Any], monitor: Any) -> dict[str, tuple[int, int | None, int]]:
    """Each of a Dask process's low-level ``logs`` and its system monitor's sample logs: how many
    entries it holds, how many it keeps at most, and how many a local cluster's should."""
    from gaitwalk.cli.cluster import LOW_LEVEL_LOG_LENGTH, SYSTEM_MONITOR_SAMPLES

    kept = {name: (len(log), log.maxlen, LOW_LEVEL_LOG_LENGTH) for name, log in logs.items()}
    return kept | {f"monitor {name}": (len(log), log.maxlen, SYSTEM_MONITOR_SAMPLES) for name, log in monitor.quantities.items()}


def worker_history(dask_worker: Any) -> dict[str, tuple[int, int | None, int]]:
    state = dask_worker.state
    return history(
        {"log": state.log, "stimuli": state.stimulus_log, "messages": dask_worker.batched_stream.recent_message_log}, dask_worker.monitor
    )


def test_a_local_cluster_keeps_short_histories_however_many_tasks_pass() -> None:
    # Dask keeps up to 1,000 recent transitions, events and messages (of each connection, whose
    # messages hold the tasks' jobs) and an hour of system-monitor samples in every process: a
    # scheduler's memory grew through a whole 2,000-job sweep. A local cluster's keep fewer.
    from gaitwalk.cli.cluster import LOW_LEVEL_LOG_LENGTH, connect

    cluster = connect("local:1", __version__)
    try:
        client, scheduler = cluster.client, cluster.local.scheduler
        tasks = 4 * LOW_LEVEL_LOG_LENGTH
        assert client.gather(client.map(abs, range(-tasks, 0), pure=False)) == list(range(tasks, 0, -1))
        logs: dict[str, Any] = {"transitions": scheduler.transition_log, "client's messages": client.scheduler_comm.recent_message_log}
        logs |= {
            f"messages to {name}": comm.recent_message_log for name, comm in {**scheduler.stream_comms, **scheduler.client_comms}.items()
        }
        logs |= {f"events {topic}": collections.deque(events) for topic, events in scheduler.get_events().items()}
        kept = {f"scheduler {name}": found for name, found in history(logs, scheduler.monitor).items()}
        kept |= {f"worker {name}": found for each in client.run(worker_history).values() for name, found in each.items()}
    finally:
        cluster.close([])
    assert kept["scheduler transitions"][0] >= LOW_LEVEL_LOG_LENGTH, "the tasks did not fill the log"
    too_long = {name: found for name, found in kept.items() if found[0] > found[2] or found[1] not in (None, found[2])}
    assert not too_long, too_long


def test_a_worker_dying_just_after_an_output_is_written_writes_nothing_twice(tmp_path: Path, pool_outputs: dict[str, bytes]) -> None:
    # Job 4 begins a task of jobs 4 and 5 (two jobs a task for 40 on two workers): its worker dies
    # with job 4 written and its result, and job 5, not sent. The task runs again on a worker.
    (tmp_path / "jobs.yaml").write_text(SWEEP)
    (tmp_path / "marks").mkdir()
    env = {**hooks(tmp_path / "hooks", RECORD_REPLACES), "MARKS": str(tmp_path / "marks"), "DIE_AFTER": "random_walk_5.glb"}
    proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", "local:2", env=env)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    assert (tmp_path / "marks" / "died").exists()
    assert f"{JOBS} of {JOBS} jobs written, 0 failed" in stdout and "to another worker after theirs was lost" in stdout, stdout
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == pool_outputs
    assert replaced(tmp_path / "marks") == dict.fromkeys(pool_outputs, 1)
    rows = [json.loads(line) for line in (tmp_path / "index.jsonl").read_text().splitlines()]
    assert sorted(r["output"] for r in rows) == sorted(f"out/{name}" for name in pool_outputs)


# In the worker processes of a local cluster: the jobs writing HELD outputs stop after synthesis,
# before their check for Ctrl-C, until their worker has been told the batch is cancelled (or 60 s).
HOLD_UNTIL_CANCELLED = """\
import os
import sys
import time
from pathlib import Path

if "spawn_main" in " ".join(sys.orig_argv) or "forkserver" in " ".join(sys.orig_argv):
    from gaitwalk.cli import cluster_worker, synth

    marks = Path(os.environ["MARKS"])
    measured = synth.check_metrics

    def check_metrics(output, *rest):
        if output.name in os.environ["HELD"].split(","):
            (marks / f"held-{output.name}").write_text(str(os.getpid()))
            deadline = time.monotonic() + 60
            while not cluster_worker.cancelled_batches and time.monotonic() < deadline:
                time.sleep(0.01)
            (marks / f"{'told' if cluster_worker.cancelled_batches else 'never-told'}-{output.name}").touch()
        return measured(output, *rest)

    synth.check_metrics = check_metrics
"""


def test_ctrl_c_on_a_local_cluster_writes_no_running_job_and_stops_the_workers(tmp_path: Path) -> None:
    (tmp_path / "jobs.yaml").write_text(SWEEP.replace(f"count: {JOBS}", "count: 8"))
    out, marks = tmp_path / "out", tmp_path / "marks"
    marks.mkdir()
    out.mkdir()
    existing = out / "random_walk_8.glb"  # the last job: its workers are held before it is reached
    existing.write_bytes(b"precious")
    held = ["random_walk_3.glb", "random_walk_4.glb"]  # jobs 2 and 3, one on each worker
    env = {**hooks(tmp_path / "hooks", HOLD_UNTIL_CANCELLED), "MARKS": str(marks), "HELD": ",".join(held)}
    proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", "local:2", env=env)
    deadline = time.monotonic() + 180
    while not all((marks / f"held-{name}").exists() for name in held):
        assert time.monotonic() < deadline and proc.poll() is None, "the held jobs never ran"
        time.sleep(0.05)
    workers = [int((marks / f"held-{name}").read_text()) for name in held]
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stderr and "not run (interrupted)" in stdout and "Traceback" not in stderr, stdout + stderr
    # Both workers learnt of the Ctrl-C while their jobs ran, and those jobs then wrote nothing.
    assert sorted(p.name for p in marks.iterdir()) == sorted([*(f"held-{n}" for n in held), *(f"told-{n}" for n in held)])
    assert "2 of 8 jobs written, 0 failed" in stdout, stdout
    assert sorted(p.name for p in out.iterdir()) == ["random_walk_1.glb", "random_walk_2.glb", "random_walk_8.glb"]
    assert existing.read_bytes() == b"precious"
    for name in ("random_walk_1.glb", "random_walk_2.glb"):
        assert read_gltf(out / name, fps=30).clip.num_frames >= 75
    rows = [json.loads(line) for line in (tmp_path / "index.jsonl").read_text().splitlines()]
    assert sorted(r["output"] for r in rows) == ["out/random_walk_1.glb", "out/random_walk_2.glb"]
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{pid}").exists() for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in workers if Path(f"/proc/{pid}").exists()], "workers outlived the batch"


# Workers of a local cluster are the batch's child processes: these hooks reach them alone.
FORBID_INPUTS = """\
import builtins
import multiprocessing
import sys

def _hook(event, args):
    if event == "open" and multiprocessing.parent_process() is not None and "/inputs/" in str(args[0]):
        raise PermissionError(13, "workers cannot see this folder", str(args[0]))

sys.addaudithook(_hook)
"""

# Before the worker knows its parent: its command line says what it is.
OTHER_VERSION = """\
import sys

if "spawn_main" in " ".join(sys.orig_argv) or "forkserver" in " ".join(sys.orig_argv):
    import gaitwalk

    gaitwalk.__version__ = "0.0.0+other"
"""

NO_DASK = """\
import sys

sys.modules["dask"] = None
sys.modules["distributed"] = None
"""

SHORT_PATH = "segments:\n  - straight: {length: 3, speed: 1.3}\n"


def test_shipped_inputs_reach_workers_that_cannot_read_them_and_bad_input_fails_once(tmp_path: Path) -> None:
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    (inputs / "short.yaml").write_text(SHORT_PATH)
    (inputs / "bad_profile.yaml").write_text("speed_range: [0.5, 2.0]\nwobble: 3\n")
    manifest = tmp_path / "jobs.yaml"
    jobs = "  - output: out/a.bvh\n  - output: out/b.glb\n    profile: inputs/bad_profile.yaml\n"
    manifest.write_text(f"defaults:\n  trajectory: inputs/short.yaml\njobs:\n{jobs}")
    env = hooks(tmp_path / "hooks", FORBID_INPUTS)
    proc = gaitwalk("synth", "--batch", str(manifest), "--scheduler", "local:1", "--ship-inputs", env=env)
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 1, stdout + stderr
    assert "1 of 2 jobs written, 1 failed" in stdout, stdout
    # The bad input is the job's result, reported once under the file's own path, never retried.
    failures = [line for line in stderr.splitlines() if line.startswith("failed ")]
    expected = f"failed jobs[1]: {inputs / 'bad_profile.yaml'}:line 2 (wobble): unknown key 'wobble'"
    assert len(failures) == 1 and failures[0].startswith(expected), stderr
    assert "Dask gave" not in stdout
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.bvh"]

    (tmp_path / "out" / "a.bvh").unlink()
    proc = gaitwalk("synth", "--batch", str(manifest), "--scheduler", "local:1", env=env)
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 1 and "0 of 2 jobs written, 2 failed" in stdout, stdout + stderr
    assert "workers cannot see this folder" in stderr


def gltf_with_files_beside(glb: Path, folder: Path) -> Path:
    """``glb`` as a .gltf in ``folder`` whose buffer and texture are files beside it (in folders of
    their own, one name percent-encoded in its URI)."""
    data = glb.read_bytes()
    size = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + size])
    binary = data[20 + size + 8 :][: doc["buffers"][0]["byteLength"]]
    (folder / "buffers").mkdir(parents=True)
    (folder / "buffers" / "body data.bin").write_bytes(binary)
    doc["buffers"][0]["uri"] = "buffers/body%20data.bin"
    for i, image in enumerate(doc.get("images", [])):
        view = doc["bufferViews"][image.pop("bufferView")]
        start = view.get("byteOffset", 0)
        (folder / "textures").mkdir(exist_ok=True)
        (folder / "textures" / f"{i}.png").write_bytes(binary[start : start + view["byteLength"]])
        image.pop("mimeType", None)
        image["uri"] = f"textures/{i}.png"
    path = folder / f"{glb.stem}.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_a_shipped_character_brings_the_files_it_names_and_walks_as_in_the_pool(tmp_path: Path, shared_data: Path) -> None:
    inputs = tmp_path / "inputs"
    character = gltf_with_files_beside(shared_data / "gltf" / "CesiumMan.glb", inputs / "cesium")
    (inputs / "short.yaml").write_text(SHORT_PATH)
    job = f"    character: {character.relative_to(tmp_path)}\n    trajectory: inputs/short.yaml\n"
    (tmp_path / "jobs.yaml").write_text(f"jobs:\n  - output: out/cesium.glb\n{job}")
    (tmp_path / "pool.yaml").write_text(f"jobs:\n  - output: pool/cesium.glb\n{job}")
    env = hooks(tmp_path / "hooks", FORBID_INPUTS)
    proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", "local:1", "--ship-inputs", env=env)
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 0 and "1 of 1 jobs written, 0 failed" in stdout, stdout + stderr
    result = runner.invoke(app, ["synth", "--batch", str(tmp_path / "pool.yaml"), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "cesium.glb").read_bytes() == (tmp_path / "pool" / "cesium.glb").read_bytes()
    # Unshipped, the same workers cannot read the character.
    proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", "local:1", env=env)
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 1 and "workers cannot see this folder" in stderr, stdout + stderr


def test_inputs_that_cannot_be_shipped_are_refused_in_one_line_before_anything_runs(tmp_path: Path) -> None:
    from pxr import Usd

    stages = tmp_path / "stages"
    (stages / "hero").mkdir(parents=True)
    Usd.Stage.CreateNew(str(stages / "body.usda")).Save()
    stage = Usd.Stage.CreateNew(str(stages / "hero" / "hero.usda"))
    stage.DefinePrim("/Hero").GetReferences().AddReference("../body.usda")
    stage.Save()
    terrain = Path(__file__).resolve().parents[1] / "examples" / "terrain" / "strip.glb"
    for entry, problem in [
        (f"terrain: {terrain}", f"jobs[0] walks on {terrain}, but --ship-inputs ships no ground"),
        ("character: stages/hero/hero.usda", f"jobs[0] its character {tmp_path / 'stages/hero/hero.usda'} uses ../body.usda, outside"),
    ]:
        (tmp_path / "jobs.yaml").write_text(f"jobs:\n  - output: out/a.glb\n    {entry}\n")
        result = runner.invoke(app, ["synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", "local:1", "--ship-inputs"])
        assert result.exit_code == 2, result.output
        lines = result.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {tmp_path / 'jobs.yaml'}: ") and problem in lines[0], result.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == ["jobs.yaml", "stages"]


def test_workers_of_another_version_are_refused_before_any_job(tmp_path: Path) -> None:
    (tmp_path / "jobs.yaml").write_text(SWEEP)
    proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", "local:1", env=hooks(tmp_path / "hooks", OTHER_VERSION))
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2, stdout + stderr
    lines = stderr.splitlines()
    assert len(lines) == 1 and "runs gaitwalk 0.0.0+other" in lines[0] and f"this is gaitwalk {__version__}" in lines[0], stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hooks", "jobs.yaml"]


@pytest.mark.parametrize(
    ("address", "problem"),
    [
        ("tcp://127.0.0.1:1", "cannot reach the scheduler"),
        ("tcp://127.0.0.1", "expected tcp://HOST:PORT of a Dask scheduler or local:N"),
        ("127.0.0.1:8786", "expected tcp://HOST:PORT of a Dask scheduler or local:N"),
        ("local:many", "expected tcp://HOST:PORT of a Dask scheduler or local:N"),
        ("local:0", "local:N takes 1 to"),
    ],
)
def test_a_scheduler_that_cannot_be_used_is_one_line_and_writes_nothing(tmp_path: Path, address: str, problem: str) -> None:
    (tmp_path / "jobs.yaml").write_text(SWEEP)
    start = time.monotonic()
    result = runner.invoke(app, ["synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", address])
    assert time.monotonic() - start < 10
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --scheduler") and problem in lines[0], result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jobs.yaml"]


def test_without_dask_the_pool_runs_and_scheduler_says_how_to_install(tmp_path: Path) -> None:
    (tmp_path / "short.yaml").write_text(SHORT_PATH)
    manifest = tmp_path / "jobs.yaml"
    manifest.write_text("jobs:\n  - {output: a.bvh, trajectory: short.yaml}\n")
    env = hooks(tmp_path / "hooks", NO_DASK)
    proc = gaitwalk("synth", "--batch", str(manifest), "--scheduler", "local:2", env=env)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2 and stdout == "", stdout + stderr
    assert stderr.splitlines() == ["error: --scheduler: running on a Dask cluster needs Dask: pip install 'gaitwalk[cluster]'"]
    # Importing Dask would fail here: the local pool never does.
    proc = gaitwalk("synth", "--batch", str(manifest), "--jobs", "1", env=env)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0 and "1 of 1 jobs written" in stdout, stdout + stderr


def test_a_lost_scheduler_keeps_what_finished_and_resume_does_the_rest(tmp_path: Path) -> None:
    (tmp_path / "jobs.yaml").write_text(SWEEP.replace(f"count: {JOBS}", "count: 16"))
    out = tmp_path / "out"
    first = DaskProcesses(tmp_path / "dask1", workers=1)
    try:
        proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", first.address)
        # The batch appends an index row as each result reaches it: kill once it has three.
        index = tmp_path / "index.jsonl"
        deadline = time.monotonic() + 180
        while (len(index.read_text().splitlines()) if index.exists() else 0) < 3:
            assert time.monotonic() < deadline and proc.poll() is None, "the batch never got going"
            time.sleep(0.05)
        first.kill(first.scheduler)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        first.close()
    assert proc.returncode == 3, stdout + stderr
    message = " ".join(stderr.split())
    assert "lost the Dask scheduler;" in message and "run again with --resume" in message, stderr
    finished = int(message.split("lost the Dask scheduler; ")[1].split(" of 16")[0])
    assert finished >= 3
    assert not hidden(out)
    kept = {p.name: p.read_bytes() for p in out.iterdir()}
    assert len(kept) >= finished
    for path in out.iterdir():
        assert read_gltf(path, fps=30).clip.num_frames >= 75

    second = DaskProcesses(tmp_path / "dask2", workers=1)
    try:
        proc = gaitwalk("synth", "--batch", str(tmp_path / "jobs.yaml"), "--scheduler", second.address, "--resume")
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        second.close()
    assert proc.returncode == 0, stdout + stderr
    assert f"{16 - finished} of 16 jobs written, 0 failed, {finished} already current (skipped)" in stdout, stdout
    assert len(list(out.iterdir())) == 16 and not hidden(out)
    assert all((out / name).read_bytes() == data for name, data in kept.items())
