"""A campaign's runs mapped over a dask.distributed cluster, resumable, with progress.

`run_campaign` samples the runs (`twip.campaigns.sampling`), skips those whose key a shard of the
output folder already holds, cuts the rest into chunks and maps `twip.campaigns.engines.run_chunk`
over them (`twip.simulation.batch.map_tasks`): on a `LocalCluster` of this machine's cores
(processes of one thread each) by default, on the cluster of a scheduler address, or in this process
(``scheduler="synchronous"``, for debugging and small tests). Each finished chunk is checked
(`twip.campaigns.rows`) and written at once as a shard with its sha256, by this process (so a
remote cluster needs no shared file system); an interrupted campaign loses only its running
chunks, and a rerun uses only the shards that are intact (`twip.campaigns.shards`). The table,
``<out>/runs.parquet``, holds one row per run in the campaign's order, read back from the shards:
the same for any number of workers and any chunking. One campaign at a time runs in a folder
(`twip.campaigns.folder_lock`); a cluster's address, TLS credentials and timeouts are
`twip.campaigns.cluster`'s.

Output folder::

    runs.parquet                    one row per run (inputs, outcome, KPIs)
    shards/<chunk>.parquet          the finished chunks (what a rerun resumes from)
    shards/<chunk>.parquet.sha256   each one's checksum, recorded when it was written
    shards/rejected/                shards that failed their checks (kept to look at; not read)
    logs/<run>.npz                  each run's full log, only with ``logs=True``
    report.md, *.png                the report (`twip.campaigns.campaign_report`)
    .campaign.lock                  who runs a campaign here now (`twip.campaigns.folder_lock`)
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from ..params import ParamsError
from ..simulation.batch import default_workers, map_tasks
from .cluster import (
    DEFAULT_CONNECT_TIMEOUT,
    DEFAULT_NO_WORKERS_TIMEOUT,
    WatchedClient,
    check_timeout,
    connect,
    security_for,
)
from .engines import ChunkResult, Engine, SimulationEngine, run_chunk, simulator, warm_up
from .errors import CampaignError
from .folder_lock import folder_lock
from .rows import RowError, check_result
from .sampling import RunSpec, code_version, sample_runs
from .shards import SHARDS, chunk_key, finished_rows, write_shard
from .spec import Campaign
from .table import to_table, write_parquet

#: The in-process scheduler's name (dask's own name for its in-process scheduler).
SYNCHRONOUS = "synchronous"


@dataclass
class CampaignResult:
    """A finished campaign.

    Attributes
    ----------
    table : pyarrow.Table
        One row per run, in the campaign's order.
    path : Path
        ``runs.parquet``.
    executed, resumed : int
        Runs simulated now, and runs found finished in the shards.
    seconds : float
        Wall time of the whole call.
    workers : int
        Workers of the cluster (1 in process).
    chunks : list of (runs, seconds, worker)
        Each task of this call: its run count, its wall time inside the worker, and where it ran.
    engine, version : str
        The engine's name and the code version (both part of every run's key).
    mapped_seconds : float
        Wall time from the first task's submission to the last one's result (0 when nothing ran):
        without the sampling, the cluster's start and stop, and the table.
    """

    table: pa.Table
    path: Path
    executed: int
    resumed: int
    seconds: float
    workers: int
    chunks: list[tuple[int, float, str]]
    engine: str
    version: str
    mapped_seconds: float = 0.0


class Progress:
    """A line on `stream` per finished chunk: runs done / total, failed, rate, elapsed, ETA."""

    def __init__(self, name: str, total: int, resumed: int, stream=None):
        self.name, self.total, self.resumed, self.stream = name, total, resumed, stream
        self.executed = self.failed = 0
        self.start = time.perf_counter()

    def say(self, text: str) -> None:
        """One line on the stream, prefixed with the campaign's name (nothing without a stream)."""
        if self.stream is not None:
            print(f"campaign {self.name}: {text}", file=self.stream, flush=True)

    def update(self, rows: list[dict]) -> None:
        """Count a finished chunk's rows and say the runs done, failed, the rate and the ETA."""
        self.executed += len(rows)
        self.failed += sum(bool(row["failed"]) for row in rows)
        elapsed = time.perf_counter() - self.start
        rate = self.executed / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.resumed - self.executed) / rate if rate > 0 else 0.0
        self.say(f"{self.resumed + self.executed}/{self.total} runs ({self.resumed} resumed, {self.failed} of the "
                 f"new failed) | {rate:.2f} runs/s, elapsed {elapsed:.0f} s, ETA {left:.0f} s")


@contextlib.contextmanager
def _client(scheduler: str | None, security, connect_timeout: float, workers: int, progress: Progress) -> Iterator:
    """A dask.distributed Client: of the scheduler at `scheduler`, or of a new LocalCluster."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        progress.say(f"connecting to the scheduler at {scheduler}{' (mutual TLS)' if security else ''}")
        with connect(scheduler, security, connect_timeout) as client:
            yield client
        return
    progress.say(f"starting a LocalCluster of {workers} worker processes (1 thread each)")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def _cluster_workers(client) -> int:
    return max(1, len(client.scheduler_info().get("workers", {})))


def run_campaign(campaign: Campaign, out_dir: str | Path, engine: Engine | None = None, *, client=None,
                 scheduler: str | None = None, workers: int | None = None, logs: bool = False,
                 progress=True, security=None, connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
                 no_workers_timeout: float = DEFAULT_NO_WORKERS_TIMEOUT) -> CampaignResult:
    """Run every run of `campaign` not already in `out_dir`; write the table.

    The folder is locked for the call (`twip.campaigns.folder_lock`); its shards are checked before
    they are resumed from (`twip.campaigns.shards`) and every chunk's result before it is written
    (`twip.campaigns.rows`).

    Parameters
    ----------
    campaign : Campaign
        `twip.campaigns.load_campaign`.
    out_dir : path
        Output folder (see the module docstring); its shards are resumed from.
    engine : Engine, optional
        What runs the runs; default `SimulationEngine` (whole runs in C, compiled in ``build/host``).
    client : distributed.Client, optional
        An existing client (its cluster is used as it is; `scheduler`, `workers`, `security` and
        `connect_timeout` are ignored).
    scheduler : str, optional
        A scheduler's address (``tcp://host:8786`` or ``tls://host:8786``), or ``"synchronous"``: in
        this process, no cluster. Default: a new `LocalCluster` of `workers` processes.
    workers : int, optional
        Processes of the LocalCluster; default the cores this process may use.
    logs : bool
        Also keep each run's full log, ``<out>/logs/<run>.npz``.
    progress : text stream, True or None
        Where the progress lines go: the stream, stderr (True, the default) or nowhere (None).
    security : distributed.Security, optional
        Credentials for a tls:// scheduler (`twip.campaigns.cluster.tls_security`); default those of
        dask's configuration.
    connect_timeout : float
        Seconds to wait for the scheduler.
    no_workers_timeout : float
        Seconds to wait while no worker is connected to the cluster before stopping.

    Returns
    -------
    CampaignResult

    Raises
    ------
    ParamsError
        For a bad scheduler address, credentials or timeout (before anything is written).
    CampaignError
        When another campaign holds the folder, the scheduler is unreachable or refuses us, no worker
        is connected for `no_workers_timeout` seconds, a task kills its workers, or a chunk's result
        fails its checks (the finished chunks are kept; ``runs.parquet`` is not written).
    """
    begin = time.perf_counter()
    in_process = client is None and scheduler == SYNCHRONOUS
    if client is None and scheduler not in (None, SYNCHRONOUS):
        security = security_for(scheduler, security)
    elif security is not None and client is None:
        raise ParamsError("the TLS options are for a tls:// --scheduler (the LocalCluster listens on 127.0.0.1)")
    check_timeout("--connect-timeout", connect_timeout)
    check_timeout("--no-workers-timeout", no_workers_timeout)
    engine = engine if engine is not None else SimulationEngine()
    out = Path(out_dir)
    version = code_version(engine.sources(campaign.model))
    specs = sample_runs(campaign, engine.name, version)
    meter = Progress(campaign.name, 0, 0, sys.stderr if progress is True else progress)
    with folder_lock(out, f"campaign {campaign.name!r} of {campaign.path}"):
        done = finished_rows(out, {spec.key for spec in specs}, logs, meter.say)
        # Samples with the same inputs (a campaign that spreads nothing) have the same key: run once.
        todo = list({spec.key: spec for spec in specs if spec.key not in done}.values())
        resumed = sum(spec.key in done for spec in specs)
        meter.total, meter.resumed = resumed + len(todo), resumed
        chunks_run: list[tuple[int, float, str]] = []
        rejected: list[str] = []
        mapped = [0.0, 0.0]   # start, end
        count = 1 if in_process else (workers or default_workers())

        def finish(specs_of_chunk: list[RunSpec], result: ChunkResult) -> None:
            try:
                check_result(result, specs_of_chunk, logs)
            except RowError as exc:
                where = getattr(result, "worker", "?")
                rejected.append(f"{exc} (from worker {where if isinstance(where, str) else '?'})")
                meter.say(f"chunk {chunk_key(spec.key for spec in specs_of_chunk)} of {len(specs_of_chunk)} runs "
                          f"rejected, not written: {rejected[-1]}")
                return
            write_shard(to_table(result.rows, {"seconds": result.seconds, "worker": result.worker,
                                               "engine": engine.name, "version": version}),
                        out / SHARDS / f"{chunk_key(spec.key for spec in specs_of_chunk)}.parquet")
            for key, log in (result.logs or {}).items():
                log.save(out / "logs" / f"{key}.npz")
            chunks_run.append((len(result.rows), result.seconds, result.worker))
            meter.update(result.rows)

        def on_done(key, task, result):
            finish(task[1], result)

        if not todo:
            meter.say(f"all {len(specs)} runs are in {out / SHARDS}; nothing to run")
        else:
            meter.say(f"{len(specs)} runs ({campaign.count} samples x {len(campaign.combinations)} combinations x "
                      f"{len(campaign.trajectories)} trajectories), {resumed} finished before; engine {engine.name}")
            try:
                if in_process:
                    chunks = _chunks(todo, campaign.default_chunk(1))
                    chunk_of = {chunk_key(spec.key for spec in chunk): (engine, chunk, logs) for chunk in chunks}
                    mapped[0] = time.perf_counter()
                    map_tasks(_run_chunk, chunk_of, workers=1, on_done=on_done)
                    mapped[1] = time.perf_counter()
                else:
                    if client is None and scheduler is None:
                        simulator(engine, campaign.model)   # compile here once, before the workers load it
                    count = _map_on_cluster(campaign, engine, todo, logs, on_done, meter, mapped, client=client,
                                            scheduler=scheduler, security=security, workers=count,
                                            connect_timeout=connect_timeout, no_workers_timeout=no_workers_timeout)
            except KeyboardInterrupt:
                meter.say(f"interrupted: {meter.resumed + meter.executed} runs are kept in {out / SHARDS}; "
                          "run again to resume")
                raise
        if rejected:
            many = len(rejected) > 1
            raise CampaignError(f"{len(rejected)} chunk{'s' if many else ''} came back with results that fail their "
                                f"checks{', the first' if many else ''}: {rejected[0]}; "
                                f"{'they were' if many else 'it was'} not written (nor runs.parquet): run again to "
                                "redo them")
        done = finished_rows(out, {spec.key for spec in specs}, logs, meter.say)
        missing = sorted({spec.key for spec in specs} - set(done))
        if missing:   # a shard rejected as it was read back (the disk changed it): its runs are not in the table
            raise CampaignError(f"{len(missing)} runs are not in intact shards after the campaign (the first: "
                                f"{missing[0]}); runs.parquet is not written: run again to redo them")
        table = to_table([done[spec.key] | {"sample": spec.sample} for spec in specs],
                         {"campaign": campaign.name, "file": str(campaign.path), "seed": campaign.seed,
                          "count": campaign.count, "engine": engine.name, "version": version,
                          "sampled": campaign.sampled()})
        path = write_parquet(table, out / "runs.parquet")
    return CampaignResult(table, path, meter.executed, resumed, time.perf_counter() - begin,
                          count, chunks_run, engine.name, version, mapped[1] - mapped[0])


def _map_on_cluster(campaign: Campaign, engine: Engine, todo: list[RunSpec], logs: bool, on_done, meter: Progress,
                    mapped: list[float], *, client, scheduler: str | None, security, workers: int,
                    connect_timeout: float, no_workers_timeout: float) -> int:
    """Map `todo`'s chunks over a dask cluster (`client`'s, or one `_client` connects to or starts);
    its worker count. A cluster without workers, a task that kills its workers, or a lost scheduler
    is a `CampaignError`."""
    from concurrent.futures import CancelledError

    from distributed import KilledWorker

    with contextlib.ExitStack() as stack:
        real = client if client is not None else stack.enter_context(
            _client(scheduler, security, connect_timeout, workers, meter))
        active = stack.enter_context(WatchedClient(real, no_workers_timeout, meter.say))
        try:
            count = _cluster_workers(active)
            chunks = _chunks(todo, campaign.default_chunk(count))
            active.run(warm_up, engine, campaign.model)   # imports and library loads, on every worker
            meter.say(f"{len(chunks)} tasks of up to {len(chunks[0])} runs on {count} workers")
            chunk_of = {chunk_key(spec.key for spec in chunk): (engine, chunk, logs) for chunk in chunks}
            mapped[0] = time.perf_counter()
            map_tasks(_run_chunk, chunk_of, client=active, key_prefix="twip-campaign", on_done=on_done)
            mapped[1] = time.perf_counter()
        except CancelledError as exc:
            raise CampaignError(active.reason or f"the cluster cancelled the campaign's tasks ({exc}: was the "
                                "scheduler stopped?); the finished chunks are kept, run again to resume") from None
        except KilledWorker as exc:
            raise CampaignError(f"a task ended every worker that ran it ({exc}); the finished chunks are "
                                "kept") from None
    return count


def _chunks(specs: list[RunSpec], size: int) -> list[list[RunSpec]]:
    return [specs[i:i + size] for i in range(0, len(specs), size)]


def _run_chunk(task: tuple) -> ChunkResult:
    """`run_chunk` of one task, (engine, specs, logs)."""
    return run_chunk(*task)
