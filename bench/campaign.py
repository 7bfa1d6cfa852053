"""Benchmark of campaigns (a report, not a test): runs per wall second on 1 and 2 workers, and the
per-task overhead that says what a cluster of N workers would do.

- Throughput: one campaign of N short 2S-B circle runs (the body mass spread +-10 %, so that no two
  runs share a key), run into a fresh folder in this process (no dask), on a LocalCluster of 1
  worker and on one of 2. The rate is runs over the mapped wall time (first submission to last
  result: no sampling, no cluster start); the cluster's start is reported beside it.
- Overhead: M tasks of one run of a single control period each (chunk 1) on 2 workers: the wall
  time per task less the time inside a worker (shared by the two) is what the scheduler, the
  transfers and the client's shard write cost a task.

From them: a cluster of N workers gives about min(N r, chunk / t_task) runs per second, r the
per-core rate and t_task the per-task overhead (the client writes each chunk's shard, so the
tasks' results funnel through one process).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from twip.atomic import write_text
from twip.campaigns import SYNCHRONOUS, SimulationEngine, load_campaign, run_campaign

ROOT = Path(__file__).resolve().parent.parent
#: Runs per task assumed for the cluster estimate (the default chunk's cap).
CLUSTER_CHUNK = 50

CAMPAIGN = """
[campaign]
name = "bench"
seed = 1
count = {count}
combinations = ["2S-B"]
trajectories = ["circle"]
duration = {seconds}
{chunk}
[parameters]
m = {{ distribution = "uniform", low = -10, high = 10, unit = "%" }}
"""


def _campaign(folder: Path, count: int, seconds: float, chunk: int | None = None):
    path = folder / f"bench-{count}-{seconds:g}.toml"
    path.write_text(CAMPAIGN.format(count=count, seconds=seconds, chunk=f"chunk = {chunk}" if chunk else ""))
    return load_campaign(path)


def measure(engine, count: int, seconds: float, workers: int | None, folder: Path, chunk: int | None = None):
    """One campaign of `count` runs of `seconds` into a fresh folder: `CampaignResult`.

    ``workers=None`` runs in this process (no dask); otherwise a LocalCluster of that many workers.
    """
    campaign = _campaign(folder, count, seconds, chunk)
    out = Path(tempfile.mkdtemp(dir=folder, prefix="out-"))
    scheduler = SYNCHRONOUS if workers is None else None
    return run_campaign(campaign, out, engine, scheduler=scheduler, workers=workers, progress=None)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs of the throughput campaign")
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated time of each run [s]")
    parser.add_argument("--tasks", type=int, default=200, help="one-period tasks of the overhead measurement")
    parser.add_argument("--backend", choices=("c", "c-step", "numpy"), default="c")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "bench-campaign.md")
    args = parser.parse_args(argv)

    rows, results = [], {}
    with tempfile.TemporaryDirectory(prefix="twip-bench-campaign-") as tmp:
        folder = Path(tmp)
        engine = SimulationEngine(args.backend, folder / "host")
        measure(engine, 2, 0.01, None, folder)   # compile the C once, outside the timings
        for label, workers in (("in process (no dask)", None), ("LocalCluster, 1 worker", 1),
                               ("LocalCluster, 2 workers", 2)):
            result = measure(engine, args.runs, args.seconds, workers, folder)
            results[label] = result
            rate = result.executed / result.mapped_seconds
            print(f"bench: {label}: {result.executed} runs in {result.mapped_seconds:.2f} s mapped "
                  f"({result.seconds:.2f} s in all): {rate:.2f} runs/s", file=sys.stderr, flush=True)
            rows.append((label, result, rate))
        overhead = measure(engine, args.tasks, 0.001, 2, folder, chunk=1)
    inside = sum(seconds for _, seconds, _ in overhead.chunks) / len(overhead.chunks)
    per_task = max(overhead.mapped_seconds / overhead.executed - inside / overhead.workers, 1e-6)
    single, one, two = (rate for _, _, rate in rows)
    per_core = one
    lines = ["# Campaign benchmark", "",
             f"{args.runs} runs of 2S-B on the circle, {args.seconds:g} s simulated each (body mass +-10 %), engine "
             f"{rows[0][1].engine}; the rate is runs over the mapped wall time (first task submitted to last result).",
             "", "| where | workers | mapped wall [s] | whole call [s] | runs per wall s | simulated s per wall s |",
             "|---|---|---|---|---|---|"]
    for label, result, rate in rows:
        lines.append(f"| {label} | {result.workers} | {result.mapped_seconds:.2f} | {result.seconds:.2f} | "
                     f"{rate:.2f} | {rate * args.seconds:.1f} |")
    lines += ["", f"Per-core rate (1 worker): {per_core:.2f} runs/s; speed-up from 1 to 2 workers: {two / one:.2f}x "
              f"(in process, without dask: {single:.2f} runs/s, so dask costs {100 * (1 - one / single):.0f} % "
              "on one worker).", "",
              f"Per-task overhead: {args.tasks} tasks of one control period each on 2 workers took "
              f"{overhead.mapped_seconds:.2f} s, {1e3 * overhead.mapped_seconds / overhead.executed:.1f} ms per task, "
              f"of which {1e3 * inside:.1f} ms inside a worker (the run and its summary, two at a time): "
              f"{1e3 * per_task:.1f} ms per task of scheduling, transfer and the client's shard write.", "",
              f"Expected on a cluster of N workers at {CLUSTER_CHUNK} runs per task: about "
              f"min(N x {per_core:.2f}, {CLUSTER_CHUNK} / {per_task:.4f} s = {CLUSTER_CHUNK / per_task:.0f}) runs/s "
              "while every worker has a task (the last chunks add up to one chunk's time at the end):", "",
              "| workers | runs per wall s |", "|---|---|"]
    for n in (2, 8, 32, 128, 512):
        lines.append(f"| {n} | {min(n * per_core, CLUSTER_CHUNK / per_task):.0f} |")
    text = "\n".join(lines) + "\n"
    write_text(args.out, text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
