"""Running a campaign's pending batches: in this process, a local pool, or a Dask cluster.

Every backend runs the same :func:`sim.campaign.runs.run_batch` and this
process writes the parts (one writer), so the results are the same doubles
whichever ran them (tests/test_campaign.py compares a LocalCluster with the
local run). Progress (runs, rate, ETA) is logged as batches finish.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from .runs import Job, context, machine_key, run_batch, warm
from .spec import CampaignError, CampaignSpec
from .store import INSTALL_HINT, ResultStore

LOG = logging.getLogger(__name__)


@dataclass
class CampaignRun:
    """What one invocation did."""

    store: ResultStore
    computed_batches: int
    skipped_batches: int
    wall_seconds: float
    workers: int
    backend: str


class _Progress:
    def __init__(self, total_runs: int, already: int):
        self.total, self.done, self.start = total_runs, already, time.perf_counter()
        self.new = 0
        self.last = 0.0

    def add(self, runs: int) -> None:
        self.done += runs
        self.new += runs
        elapsed = time.perf_counter() - self.start
        if elapsed - self.last < 2.0 and self.done < self.total:
            return
        self.last = elapsed
        rate = self.new / elapsed if elapsed > 0 else float("inf")
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        LOG.info("campaign: %d/%d runs (%.0f %%), %.1f runs/s, ETA %.0f s", self.done,
                 self.total, 100.0 * self.done / self.total, rate, eta)


def _batch_runs(spec: CampaignSpec, batch: int) -> int:
    return min(spec.batch, spec.total_runs - batch * spec.batch)


def run_campaign(spec: CampaignSpec, out: Path, machine: str | Path | None = None,
                 workers: int | None = None, scheduler: str | None = None,
                 stop_after: int | None = None) -> CampaignRun:
    """Run the batches of ``spec`` not yet in ``out``; nothing if all are there.

    Parameters
    ----------
    workers : int, optional
        Local processes (default: every core); 1 runs in this process.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``), or a
        ``distributed.Client``/``LocalCluster`` object (tests).
    stop_after : int, optional
        Stop after this many batches (what an interruption leaves; tests).
    """
    job = Job(spec, machine_key(machine))
    started = time.perf_counter()
    ctx = context(job)                       # builds the C loops once, before any worker
    store = ResultStore(Path(out), spec, ctx.setup.machine)
    store.open()
    pending = store.pending()
    skipped = spec.batches - len(pending)
    if stop_after is not None:
        pending = pending[:stop_after]
    progress = _Progress(spec.total_runs, sum(_batch_runs(spec, b) for b in range(spec.batches)
                                              if b not in pending and b in store.done()))
    if skipped:
        LOG.info("campaign: %d of %d batches already in %s", skipped, spec.batches, out)
    if scheduler is not None:
        count, backend = _run_dask(job, pending, store, progress, scheduler), "dask"
    else:
        count = workers or os.cpu_count() or 1
        backend = "local"
        if count == 1 or len(pending) <= 1:
            for batch in pending:
                store.write(batch, run_batch(job, batch))
                progress.add(_batch_runs(spec, batch))
        else:
            # fork: the children inherit the built context (design, loaded C loops)
            pool = ProcessPoolExecutor(max_workers=count,
                                       mp_context=multiprocessing.get_context("fork"))
            with pool:
                futures = {pool.submit(run_batch, job, b): b for b in pending}
                for future in as_completed(futures):
                    batch = futures[future]
                    store.write(batch, future.result())
                    progress.add(_batch_runs(spec, batch))
    return CampaignRun(store, len(pending), skipped, time.perf_counter() - started, count,
                       backend)


def _run_dask(job: Job, pending: list[int], store: ResultStore, progress: _Progress,
              scheduler) -> int:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise CampaignError(f"--scheduler needs Dask: {INSTALL_HINT}") from None
    own = isinstance(scheduler, str)
    client = Client(scheduler) if own else scheduler
    if not isinstance(client, Client):
        client = Client(client)
        own = True
    try:
        workers = len(client.scheduler_info().get("workers", {})) or 1
        if not pending:
            return workers
        client.run(warm, job)                 # every worker builds its context once
        prefix = f"campaign-{store.digest[:12]}"
        futures = [client.submit(run_batch, job, b, pure=False, key=f"{prefix}-{b}")
                   for b in pending]
        batch_of = {f.key: b for f, b in zip(futures, pending, strict=True)}
        for future in dask_completed(futures):
            batch = batch_of[future.key]
            store.write(batch, future.result())
            progress.add(_batch_runs(job.spec, batch))
        return workers
    finally:
        if own:
            client.close()
