"""Monte Carlo flights as tasks on dask.distributed.

One task per flight index (app/mc.fly_task: the draw, then the RCS and no-RCS
flights of that index). By default a LocalCluster on this machine — ``workers``
processes of one thread each (the flight is pure Python: threads would share one
interpreter lock) — or the scheduler at ``scheduler`` (tcp://HOST:PORT) and whatever
workers have joined it. The job (vehicle, dispersion, seed) travels with each task;
results come back as they finish (as_completed) and each is committed to
the run directory at once (app/mcstore.py), so a killed client loses only the
flights still in the air, and a killed worker only delays its task: the scheduler
hands it to another worker, which flies it to the same bits.

Keys are ``falco-mc-<run>-<index>``, so a task is the same task wherever it runs.
Everything that goes into the table comes from (vehicle, dispersion, master seed,
index); the table is assembled sorted by (index, run), so it does not depend on the
order the flights finished in, on the number of workers, or on where they ran.
Wall and CPU times go to timing.jsonl only.

dask and distributed are imported here and in nothing the flight process loads.
"""
from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, TextIO

from falco_fsw.app.mc import IndexResult, McJob, fly_task
from falco_fsw.app.mcstore import McStore, job_identity

__all__ = ["RunOutcome", "Progress", "Cluster", "run_flights", "McRunError", "session_timing", "write_json"]


class McRunError(RuntimeError):
    """A flight task failed (the message names the index); the finished ones are kept."""


class Progress:
    """A progress line on stderr: rewritten in place on a terminal, otherwise a line
    at each quarter of the run (a log file gets a few lines, not a thousand)."""

    def __init__(self, total: int, already: int, label: str = "falco mc", stream: Optional[TextIO] = None,
                 enabled: bool = True):
        self.total, self.already, self.label = total, already, label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.done = 0
        self._last = 0.0
        self._quarter = 0

    def _line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.done / el if el > 0 else 0.0
        left = self.total - self.already - self.done
        eta = f", {left / rate:.0f} s left" if rate > 0 and left > 0 else ""
        return (f"{self.label}: {self.already + self.done}/{self.total} flight indices "
                f"({self.done} this session, {rate:.2f}/s{eta})")

    def update(self, n: int = 1) -> None:
        self.done += n
        if not self.enabled:
            return
        todo = max(1, self.total - self.already)
        if self.tty:
            now = time.perf_counter()
            if now - self._last >= 0.5 or self.done >= todo:
                self._last = now
                self.stream.write("\r" + self._line() + " " * 4)
                self.stream.flush()
        else:
            q = 4 * self.done // todo
            if q > self._quarter:
                self._quarter = q
                self.stream.write(self._line() + "\n")
                self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class RunOutcome:
    store: McStore
    flights: int
    flown: int                    # indices flown in this session
    resumed: int                  # indices found done on disk
    wall_s: float
    workers: int
    scheduler: str


class Cluster:
    """A Dask client: on a LocalCluster of ``workers`` processes (one thread each), or
    on the scheduler at ``scheduler``. A context manager; ``where`` names it."""

    def __init__(self, workers: Optional[int] = None, scheduler: Optional[str] = None):
        self.workers, self.scheduler = workers, scheduler
        self.client: Any = None
        self.cluster: Any = None
        self.where = scheduler or "LocalCluster"

    def __enter__(self) -> "Cluster":
        from distributed import Client, LocalCluster
        if self.scheduler:
            self.client = Client(self.scheduler, timeout="20s")  # type: ignore[no-untyped-call]
            self.client.wait_for_workers(1, timeout=60)
        else:
            n = self.workers if self.workers is not None else (os.cpu_count() or 1)
            self.cluster = LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)  # type: ignore[no-untyped-call]
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info()["workers"])


def run_flights(job: McJob, out_dir: str | Path, flights: int, *, workers: Optional[int] = None,
                scheduler: Optional[str] = None, cluster: Optional[Cluster] = None,
                progress: Optional[Progress] = None, label: str = "falco mc",
                on_result: Optional[Callable[[IndexResult], None]] = None, quiet: bool = False) -> RunOutcome:
    """Fly the indices 0..flights-1 of ``job`` that ``out_dir`` does not hold yet, commit
    each as it lands, then assemble the table. On ``cluster`` when given (kept open),
    else on one made of ``workers`` / ``scheduler`` for this run. Raises McRunError (the
    index and the worker's exception) when a task fails; StoreMismatch when ``out_dir``
    holds another run."""
    store = McStore.open(out_dir, job, flights)
    done = store.done()
    todo = [i for i in range(flights) if i not in done]
    resumed = flights - len(todo)
    t0 = time.perf_counter()
    n_workers, where = 0, (cluster.where if cluster is not None else scheduler or "LocalCluster")
    if todo:
        own = cluster is None
        cl: Cluster = Cluster(workers, scheduler) if cluster is None else cluster
        if own:
            cl.__enter__()
        try:
            n_workers = cl.n_workers
            _fly(cl.client, job, store, todo, progress or Progress(flights, resumed, label, enabled=not quiet),
                 on_result, n_workers, where, flights, t0)
        finally:
            if own:
                cl.__exit__(None, None, None)
    wall = time.perf_counter() - t0
    store.assemble(flights)
    return RunOutcome(store=store, flights=flights, flown=len(todo), resumed=resumed, wall_s=wall,
                      workers=n_workers, scheduler=where)


def _fly(client: Any, job: McJob, store: McStore, todo: list[int], prog: Progress,
         on_result: Optional[Callable[[IndexResult], None]], n_workers: int, where: str, flights: int,
         t0: float) -> None:
    from distributed import as_completed
    # The job goes with every task by value (a few kB), not scattered once: scattered data
    # lives on the workers, and a killed worker would take the only copy of it with it.
    run_key = job_identity(job)["vehicle_sha256"][:8] + job.dispersion.digest()[:8] + f"-{job.master_seed}"
    futures = client.map(fly_task, todo, job=job, key=[f"falco-mc-{run_key}-{i}" for i in todo], pure=False)
    store.log_timing([{"kind": "session", "event": "start", "flights": flights, "todo": len(todo),
                       "workers": n_workers, "scheduler": where, "unix_time": time.time()}])
    try:
        for fut in as_completed(futures):  # type: ignore[no-untyped-call]
            try:
                res = fut.result()
            except Exception as exc:
                index = int(str(fut.key).rsplit("-", 1)[1])
                raise McRunError(f"flight index {index} failed on a worker: {type(exc).__name__}: {exc}") from None
            store.write(res, job.trace_step_s)
            store.log_timing({"kind": "flight", **t} for t in res.timing)
            if on_result is not None:
                on_result(res)
            fut.release()
            prog.update()
    finally:
        prog.close()
        for f in futures:
            if not f.done():
                f.cancel()
    store.log_timing([{"kind": "session", "event": "end", "flown": len(todo), "workers": n_workers,
                       "scheduler": where, "wall_s": time.perf_counter() - t0, "unix_time": time.time()}])


def session_timing(store: McStore) -> dict[str, Any]:
    """The timing record of a run directory: sessions and per-flight CPU (timing.jsonl)."""
    recs = store.timing()
    flights = [r for r in recs if r.get("kind") == "flight"]
    ends = [r for r in recs if r.get("kind") == "session" and r.get("event") == "end"]
    cpu = [r["cpu_s"] for r in flights]
    wall = [r["wall_s"] for r in flights]
    by_run: dict[str, list[float]] = {}
    for r in flights:
        by_run.setdefault(r["run"], []).append(r["cpu_s"])
    return {
        "sessions": [{k: r.get(k) for k in ("flown", "workers", "scheduler", "wall_s")} for r in ends],
        "flights_timed": len(flights),
        "flight_cpu_s_sum": sum(cpu),
        "flight_cpu_s_mean": sum(cpu) / len(cpu) if cpu else math.nan,
        "flight_wall_s_mean": sum(wall) / len(wall) if wall else math.nan,
        "flight_cpu_s_mean_by_run": {k: sum(v) / len(v) for k, v in by_run.items()},
        "workers_seen": sorted({f"{r['host']}:{r['pid']}" for r in flights}),
    }


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=False, default=_plain) + "\n")
    os.replace(tmp, path)


def _plain(o: Any) -> Any:
    if hasattr(o, "item"):
        return o.item()
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON")
