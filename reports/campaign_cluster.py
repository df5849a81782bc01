"""Run a campaign file on a Dask LocalCluster and compare it with a local run's results.

``python -m reports.campaign_cluster FILE --local DIR --out DIR2 [--workers N]``:
the LocalCluster (N worker processes, one thread each) runs FILE into DIR2;
the table is then compared with DIR's (the local run), column by column,
every column but the wall time of a run. Prints one JSON line:
``{"identical": bool, "runs": n, "wall_seconds": s, "workers": N}``
(docs/robustness.md, "Scaling").
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from sim.campaign import load_campaign, run_campaign
from sim.campaign.store import ResultStore


def _table(store: ResultStore) -> dict:
    table = store.read()
    return {n: table.column(n).to_pylist() for n in table.column_names if n != "run_seconds"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", type=Path)
    parser.add_argument("--local", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from distributed import Client, LocalCluster

    spec = load_campaign(args.file)
    start = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        result = run_campaign(spec, args.out, scheduler=client)
    wall = time.perf_counter() - start
    local = ResultStore(args.local, spec, result.store.machine)
    identical = _table(local) == _table(result.store)
    json.dump({"identical": identical, "runs": spec.total_runs, "wall_seconds": wall,
               "workers": result.workers}, sys.stdout)
    sys.stdout.write("\n")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
