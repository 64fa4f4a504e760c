"""Run a list of jobs on a Dask cluster: local by default, or an existing scheduler.

* **Local**: a ``distributed.LocalCluster`` of ``workers`` processes with one
  thread each and BLAS pinned to one thread (the solver is fastest so on two
  cores), started only when there is work to do.
* **Remote**: ``scheduler="tcp://HOST:PORT"`` submits to a running cluster
  (``dask scheduler`` and ``dask worker``, dask-jobqueue, Kubernetes). With
  ``ship_inputs`` the inputs' bytes travel with the jobs and the outputs come
  back, for workers that do not share this filesystem.
* **Failures**: a job's bad input is its record's one-line error; a worker
  that dies mid-job has its job rescheduled by the scheduler on another
  worker (outputs are written atomically, so nothing half-written remains).
* **Resuming**: ``OUT/batch.json`` keeps each job's content hash
  (:func:`motionlap.batch.jobs.job_key`); a job whose hash is unchanged, that succeeded
  and whose outputs are there is not run again (``force`` runs all).
"""
from __future__ import annotations

import contextlib
import os
import re
import shutil
import sys
import time
from pathlib import Path

from motionlap.toolkit.atomic import remove_stale_temporaries, write_text_atomic
from motionlap.toolkit.errors import MotionlapError, optional_import
from motionlap.toolkit import io
from motionlap.toolkit.io import write_outputs
from motionlap.toolkit.jsonio import dumps

from .jobs import FINISHED_DIR, finished_records, job_key, job_record, run_job

SUMMARY = "batch.json"
#: environment of every local worker process: one BLAS/OpenMP thread each
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _distributed():
    optional_import("tqdm", "motionlap batch")   # the progress bar
    return optional_import("distributed", "motionlap batch")


#: A Dask scheduler address, checked before any folder is made: the protocols distributed
#: knows, a host and a port.
SCHEDULER_ADDRESS = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?[^\s/:]+:\d{1,5}")


@contextlib.contextmanager
def dask_client(workers: int, scheduler: str | None = None):
    """A ``distributed.Client``: on ``scheduler``, else on a new local cluster of ``workers``."""
    distributed = _distributed()
    import dask

    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except ValueError as e:      # not an address at all (no port, an unknown protocol)
            raise MotionlapError(f"--scheduler: {scheduler!r} is not a scheduler address "
                                 f"({e}): expected tcp://HOST:PORT") from None
        except (OSError, TimeoutError) as e:
            raise MotionlapError(f"--scheduler: cannot reach {scheduler}: {e}") from None
        with client:
            yield client
        return
    import logging

    with dask.config.set({"distributed.nanny.pre-spawn-environ": dict(WORKER_ENV),
                          "distributed.worker.preload": ["motionlap.batch.worker_setup"]}):
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, dashboard_address=None,
                                           silence_logs=logging.ERROR)
    with cluster, distributed.Client(cluster) as client:
        yield client


def check_outputs(jobs: list[dict]) -> None:
    """Before any work, the output rule (:func:`motionlap.toolkit.io.check_outputs`) over
    every job's outputs: none is an input of any job, no two jobs write one file, each can
    be written (its folder OUT/<target>/ is made here when missing)."""
    inputs = [p for j in jobs for p in j["inputs"].values()]
    io.check_outputs([(path, f"job {job['id']}: {name}") for job in jobs
                      for name, path in job["outputs"].items()], inputs, make_folders=True)


def previous_records(out_dir: str) -> dict[str, dict]:
    """The records of the last run into ``out_dir``, by job id (none if no readable summary)."""
    import json

    try:
        doc = json.loads(Path(out_dir, SUMMARY).read_text(encoding="utf-8"))
        return {r["id"]: r for r in doc["jobs"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def _done_before(job: dict, key: str, before: dict | None) -> bool:
    """Nothing to redo: the same inputs and settings either succeeded (outputs still there)
    or failed on their own (bad input fails again); a lost worker's job is redone."""
    if before is None or before.get("key") != key:
        return False
    if before.get("status") == "ok":
        return all(os.path.isfile(p) for p in job["outputs"].values())
    return not before.get("transient", False)


def _write_summary(out_dir: str, records: dict[str, dict], started: float, settings: dict):
    jobs = list(records.values())
    doc = {"summary": {"jobs": len(jobs), "ok": sum(r["status"] == "ok" for r in jobs),
                       "failed": sum(r["status"] != "ok" for r in jobs),
                       "cached": sum(bool(r.get("cached")) for r in jobs),
                       "elapsed_s": time.perf_counter() - started, **settings},
           "jobs": jobs}
    write_text_atomic(os.path.join(out_dir, SUMMARY), dumps(doc))
    return doc


def run_batch(jobs: list[dict], out_dir: str, workers: int | None = None,
              scheduler: str | None = None, ship_inputs: bool = False, force: bool = False,
              quiet: bool = False) -> dict:
    """Run ``jobs``, skipping those done before; returns the summary (also in OUT/batch.json).

    Parameters
    ----------
    jobs : list of dict
        :mod:`motionlap.batch.jobs` jobs, outputs under ``out_dir``.
    out_dir : str
    workers : int, optional
        Local worker processes (default: the cores); ignored with ``scheduler``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler.
    ship_inputs : bool
        Send the inputs' bytes with each job and write the outputs here.
    force : bool
        Run every job, done before or not.
    quiet : bool
        No progress bar.
    """
    started = time.perf_counter()
    if scheduler is not None and not SCHEDULER_ADDRESS.fullmatch(scheduler):
        raise MotionlapError(f"--scheduler: {scheduler!r} is not a scheduler address: expected "
                             "tcp://HOST:PORT (or tls://, ws://, wss://, ucx://)")
    check_outputs(jobs)
    os.makedirs(out_dir, exist_ok=True)
    finished = os.path.join(out_dir, FINISHED_DIR)
    os.makedirs(finished, exist_ok=True)
    before = {} if force else previous_records(out_dir)
    if not force:   # a job a worker finished after the last summary (a Ctrl+C) is not redone
        for rec in finished_records(finished):
            if before.get(rec["id"], {}).get("key") != rec["key"]:
                before[rec["id"]] = rec
    records, todo = {}, []
    for job in jobs:
        key = job_key(job)
        if _done_before(job, key, before.get(job["id"])):
            records[job["id"]] = dict(before[job["id"]], cached=True)
        else:
            records[job["id"]] = None
            todo.append((job, key))
            for path in job["outputs"].values():  # OUT/<target>/: made here, for every worker
                os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    settings = {"workers": None if scheduler else (workers or os.cpu_count()),
                "scheduler": scheduler, "ship_inputs": ship_inputs}
    # the largest inputs first: the long jobs do not end up alone at the end
    todo.sort(key=lambda jk: -sum(os.path.getsize(p) for p in jk[0]["inputs"].values()
                                  if os.path.isfile(p)))
    if todo:
        settings.update(_run_on_cluster(
            todo, records, out_dir, workers or os.cpu_count() or 1, scheduler, ship_inputs,
            quiet, lambda: _write_summary(out_dir, _known(records), started, settings)))
    for job in jobs:  # a worker killed mid-write leaves its temporary file: not an output
        for path in job["outputs"].values():
            remove_stale_temporaries(path)
    summary = _write_summary(out_dir, records, started, settings)
    shutil.rmtree(finished, ignore_errors=True)     # every record is in the summary now
    return summary


def _known(records: dict) -> dict:
    return {k: v for k, v in records.items() if v is not None}


def _run_on_cluster(todo, records, out_dir, workers, scheduler, ship_inputs, quiet,
                    save) -> dict:
    """Submit ``todo``, collect the records as they come; returns the timings."""
    from tqdm import tqdm

    distributed = _distributed()
    _drop_interrupted_sync_errors()
    t0 = time.perf_counter()
    with dask_client(workers, scheduler) as client:
        t1 = time.perf_counter()
        futures = {}
        for job, key in todo:
            shipped = {k: Path(p).read_bytes() for k, p in job["inputs"].items()
                       if os.path.isfile(p)} if ship_inputs else None
            if ship_inputs and len(shipped) < len(job["inputs"]):
                records[job["id"]] = job_record(job, key, {
                    "status": "error", "seconds": 0.0, "error": "missing input: " + ", ".join(
                        p for p in job["inputs"].values() if not os.path.isfile(p))})
                continue
            # on a shared filesystem a finished job leaves its record beside the outputs
            done = None if ship_inputs else os.path.join(out_dir, FINISHED_DIR, f"{key}.json")
            fut = client.submit(run_job, job, shipped, done, key, key=f"motionlap-{key[:16]}",
                                pure=False)
            futures[fut] = (job, key)
        failed = sum(r is not None and r["status"] != "ok" for r in records.values())
        with tqdm(total=len(todo), initial=len(todo) - len(futures), unit="job",
                  disable=quiet, file=sys.stderr, desc="batch") as bar:
            bar.set_postfix(failed=failed)

            def collect(fut):
                nonlocal failed
                job, key = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as e:  # the cluster gave up on it (workers kept dying)
                    result = {"status": "error", "transient": True, "seconds": None,
                              "error": f"not run: {type(e).__name__}: {' '.join(str(e).split())}"}
                if ship_inputs and result["status"] == "ok":
                    write_outputs([(job["outputs"][k], data)
                                   for k, data in result["files"].items()])
                records[job["id"]] = job_record(job, key, result)
                failed += result["status"] != "ok"
                bar.set_postfix(failed=failed)
                bar.update(1)
                save()

            try:
                for fut in distributed.as_completed(list(futures)):
                    collect(fut)
            except KeyboardInterrupt:
                # Ctrl+C: what has finished is kept (a job done a moment before is not redone
                # by the next run), then the batch stops
                for fut in [f for f in futures if f.status == "finished"]:
                    collect(fut)
                _quiet_teardown()
                raise
        t2 = time.perf_counter()
    return {"cluster_start_s": t1 - t0, "jobs_s": t2 - t1}


class _InterruptedSync:
    """A logging filter: drops tornado's report of distributed's ``sync`` cancel callback
    failing, which it logs (with a traceback) when Ctrl+C interrupts a wait on the cluster."""

    def filter(self, record) -> bool:
        return "sync.<locals>.cancel" not in str(record.getMessage())


def _drop_interrupted_sync_errors() -> None:
    import logging

    logger = logging.getLogger("tornado.application")
    if not any(isinstance(f, _InterruptedSync) for f in logger.filters):
        logger.addFilter(_InterruptedSync())


def _quiet_teardown() -> None:
    """Silence the cluster's loggers while it is torn down after Ctrl+C: cancelling the
    futures in flight makes distributed and tornado log tracebacks of their own (a
    ``NameError`` in distributed's ``sync`` cancel callback, "Couldn't gather keys"), and
    the interrupted batch says one line."""
    import logging

    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def format_table(summary: dict) -> str:
    """The table printed at the end of a batch: one line per job, then the totals."""
    lines = [f"{'status':7} {'job':48} {'seconds':>8} {'RDE':>9} {'foot skate':>10}"]
    for r in summary["jobs"]:
        status = "before" if r.get("cached") else r["status"]
        rde = "-" if r.get("rde") is None else f"{r['rde']:.1e}"
        skate = "-" if r.get("foot_skate") is None else f"{r['foot_skate']:.3f}"
        seconds = "-" if r.get("seconds") is None else f"{r['seconds']:.2f}"
        lines.append(f"{status:7} {r['id'][:48]:48} {seconds:>8} {rde:>9} {skate:>10}")
        if r["status"] != "ok":
            lines.append(f"        {r['error']}")
    s = summary["summary"]
    lines.append(f"{s['jobs']} jobs: {s['ok']} ok ({s['cached']} done before), {s['failed']} "
                 f"failed, {s['elapsed_s']:.1f} s")
    return "\n".join(lines)
