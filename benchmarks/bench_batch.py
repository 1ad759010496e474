"""``synth --batch`` throughput on a Dask cluster against the local process pool (issue 17).

Prints:

- jobs per second of the same sweep (``--jobs`` random walks of 5 s at 30 fps, to GLB) run by the
  process pool (``--jobs 2``) and by ``--scheduler local:2``, whole commands (start-up included).
  The two alternate (pool first, then local:2 first, ...) ``--runs`` times, since other people's
  work on the same cores comes and goes: each round's ratio is of two runs a minute apart, and the
  median of the rounds' ratios is the figure (best of each side too). Beside it, per command: the
  CPU seconds all its processes spent per job (what load on the machine changes least), the seconds
  to its first output (start-up), and the steady rate (from the 10th to the 90th percentile output).
  Each round also says how many cores the machine's other processes kept busy meanwhile
  (/proc/stat less the command's own CPU), and rounds in which they kept under a quarter of a core
  busy get a median of their own;
- the resident memory of a ``dask scheduler`` process (started here on 127.0.0.1 with two ``dask
  worker`` processes, the processes of ``local:2``) sampled every 0.5 s through a
  ``--sweep``-job batch of 5 s walks: before the batch, at each tenth of it, its peak and range,
  and its growth per 1,000 jobs between the batch's 2nd and 9th tenths, to show it stays flat
  however many jobs pass through. Its processes keep as short a history (recent messages,
  transitions, events, system-monitor samples) as a local cluster's; ``--dask-defaults`` gives
  them Dask's own lengths, to show what that costs.

Usage::

    python benchmarks/bench_batch.py [--jobs 400] [--sweep 2000] [--runs 4] [--dask-defaults]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gaitwalk.cli.cluster import HISTORY_LENGTHS
from machine import describe


def manifest(folder: Path, count: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "jobs.yaml"
    path.write_text(
        f"sweep:\n  paths:\n    - random_walk: {{duration: 5, speed: 1.3, seed: 1, count: {count}}}\n"
        "  fps: 30\n  output: out/{path}_{seed}.glb\n"
    )
    return path


def run(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gaitwalk", *args], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


@dataclass(frozen=True)
class Batch:
    """One whole ``synth --batch`` command: wall seconds, CPU seconds of all its processes, seconds
    to its first output, jobs per second from its 10th to its 90th percentile output, and how many
    cores the machine's other processes kept busy meanwhile."""

    seconds: float
    cpu: float
    first: float
    steady: float
    others: float


def busy_seconds() -> float:
    """CPU seconds all processes have spent since boot (/proc/stat), or 0 without it."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    except OSError:
        return 0.0
    # user nice system idle iowait irq softirq steal: all but idle and iowait are busy.
    busy = sum(int(fields[i]) for i in (0, 1, 2, 5, 6, 7))
    return busy / os.sysconf("SC_CLK_TCK")


def batch(jobs: Path, extra: list[str]) -> Batch:
    before, busy = resource.getrusage(resource.RUSAGE_CHILDREN), busy_seconds()
    launched = time.time()
    seconds = run(["synth", "--batch", str(jobs), *extra])
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # Workers are children of the command and reaped by it, so their CPU time is counted here.
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    written = sorted(p.stat().st_mtime for p in (jobs.parent / "out").iterdir())
    lo, hi = len(written) // 10, len(written) * 9 // 10
    others = max(0.0, busy_seconds() - busy - cpu) / seconds
    return Batch(seconds, cpu, written[0] - launched, (hi - lo) / (written[hi] - written[lo]), others)


# A round counts as quiet when the machine's other processes kept fewer cores than this busy.
QUIET_CORES = 0.25
SIDES = {"pool --jobs 2": ["--jobs", "2"], "--scheduler local:2": ["--scheduler", "local:2"]}


def throughput(work: Path, count: int, runs: int) -> None:
    results: dict[str, list[Batch]] = {name: [] for name in SIDES}
    for r in range(runs):
        for name in list(SIDES) if r % 2 == 0 else list(SIDES)[::-1]:
            jobs = manifest(work / f"{name.split()[-1].replace(':', '')}-{r}", count)
            results[name].append(batch(jobs, SIDES[name]))
            shutil.rmtree(jobs.parent)
        pool, local = (results[name][-1] for name in SIDES)
        rates = f"pool {count / pool.seconds:6.2f}, local:2 {count / local.seconds:6.2f} jobs/s, ratio {pool.seconds / local.seconds:.3f}"
        print(f"  round {r + 1}: {rates} (other processes kept {pool.others:.1f} and {local.others:.1f} cores busy)", flush=True)
    print(f"\n{count} jobs (5 s random walks at 30 fps → GLB), whole command, {runs} alternating rounds:")
    for name, done in results.items():
        best = min(b.seconds for b in done)
        cpu = statistics.median(b.cpu for b in done) / count * 1000
        first, steady = statistics.median(b.first for b in done), statistics.median(b.steady for b in done)
        print(f"  {name:20s} best {best:6.1f} s {count / best:6.2f} jobs/s; median CPU {cpu:4.0f} ms/job,", end="")
        print(f" first output {first:4.1f} s, steady {steady:6.2f} jobs/s")
    pools, locals_ = results.values()
    ratios = [p.seconds / q.seconds for p, q in zip(pools, locals_, strict=True)]
    steady_ratio = statistics.median(q.steady / p.steady for p, q in zip(pools, locals_, strict=True))
    best_ratio = min(b.seconds for b in pools) / min(b.seconds for b in locals_)
    cpu_ratio = statistics.median(p.cpu / q.cpu for p, q in zip(pools, locals_, strict=True))
    quiet = [x for x, p, q in zip(ratios, pools, locals_, strict=True) if max(p.others, q.others) < QUIET_CORES]
    print(f"  local:2 / pool jobs per second: median of rounds {statistics.median(ratios):.3f} ({', '.join(f'{x:.2f}' for x in ratios)});")
    print(f"    best against best {best_ratio:.3f}; steady rates (start-up and wind-down left out) {steady_ratio:.3f};")
    print(f"    CPU seconds the pool spends for local:2's (what the others' load changes least) {cpu_ratio:.3f}")
    if quiet:
        print(f"    rounds with the machine to themselves (others under {QUIET_CORES} cores busy in both runs): ", end="")
        print(f"median {statistics.median(quiet):.3f} of {len(quiet)}")


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


def dask_environment(settings: dict[str, int]) -> dict[str, str]:
    """Dask ``settings`` as the environment variables a Dask process reads them from."""
    return {"DASK_" + key.upper().replace(".", "__").replace("-", "_"): str(value) for key, value in settings.items()}


def scheduler_memory(work: Path, count: int, dask_defaults: bool) -> None:
    dask = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    if dask is None:
        print("\nno dask command: pip install '.[cluster]' for the scheduler-memory figure")
        return
    file = work / "scheduler.json"
    here = ["--host", "127.0.0.1", "--no-dashboard"]
    env = {**os.environ, **({} if dask_defaults else dask_environment(HISTORY_LENGTHS))}
    procs = [
        subprocess.Popen(
            [dask, "scheduler", *here, "--port", "0", "--scheduler-file", str(file)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
            env=env,
        )
    ]
    try:
        while not file.exists() or not file.read_text().strip():
            time.sleep(0.1)
        time.sleep(0.3)
        address = json.loads(file.read_text())["address"]
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [dask, "worker", address, *here, "--nthreads", "1", "--name", f"w{i}"],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    start_new_session=True,
                    env=env,
                )
            )
        time.sleep(5)
        idle = rss_mb(procs[0].pid)
        jobs = manifest(work / "sweep", count)
        out = jobs.parent / "out"
        batch = subprocess.Popen(
            [sys.executable, "-m", "gaitwalk", "synth", "--batch", str(jobs), "--scheduler", address],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        samples: list[tuple[int, float]] = []
        start = time.perf_counter()
        while batch.poll() is None:
            done = sum(1 for _ in out.glob("*.glb")) if out.exists() else 0
            samples.append((done, rss_mb(procs[0].pid)))
            time.sleep(0.5)
        seconds = time.perf_counter() - start
        assert batch.returncode == 0, "the sweep failed"
        samples.append((count, rss_mb(procs[0].pid)))
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    settings = ", ".join(f"{k} {v}" for k, v in HISTORY_LENGTHS.items())
    kept = "Dask's default histories" if dask_defaults else f"a local cluster's histories ({settings})"
    print(f"\n{count}-job sweep of 5 s walks on a dask scheduler with 2 workers, keeping {kept}:", end="")
    print(f" {seconds:.0f} s, {count / seconds:.2f} jobs/s")
    print(f"  scheduler resident memory (MB), {len(samples)} samples every 0.5 s; before the batch (workers connected) {idle:.1f}")
    print("  by jobs finished:")
    for tenth in range(11):
        target = count * tenth // 10
        done, mb = min(samples, key=lambda s: abs(s[0] - target))
        print(f"    {done:6d} jobs: {mb:7.1f}")
    running = [mb for done, mb in samples if count // 10 <= done <= count * 9 // 10]
    peak = max(mb for _, mb in samples)
    print(f"    peak {peak:.1f}; from 10 % to 90 % of the jobs: {min(running):.1f} to {max(running):.1f}", end="")
    # The 2nd and 9th tenths of the batch, 70 % of its jobs apart: start-up and wind-down left out.
    second, ninth = (statistics.median(mb for done, mb in samples if count * t // 10 <= done <= count * (t + 1) // 10) for t in (1, 8))
    growth = (ninth - second) / (count * 0.7) * 1000
    print(f"; median over the 2nd tenth {second:.1f}, over the 9th {ninth:.1f} ({growth:+.2f} MB per 1,000 jobs)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=400, help="jobs of the throughput comparison")
    parser.add_argument("--sweep", type=int, default=2000, help="jobs of the scheduler-memory sweep (0: skip)")
    parser.add_argument("--runs", type=int, default=4, help="alternating rounds of the throughput comparison")
    parser.add_argument(
        "--dask-defaults",
        action="store_true",
        help="the sweep's scheduler and workers keep Dask's default histories, not a local cluster's",
    )
    options = parser.parse_args()
    print(describe())
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # Warm the imports' disk cache, so neither side pays for it.
        run(["synth", "--batch", str(manifest(work / "warm", 2)), "--jobs", "1"])
        throughput(work, options.jobs, options.runs)
        if options.sweep:
            scheduler_memory(work, options.sweep, options.dask_defaults)


if __name__ == "__main__":
    main()
