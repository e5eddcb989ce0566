"""`uavbench bench`: run an experiment's jobs (local process pool or Dask) into the results store.

Jobs already stored are skipped (resume) unless `force`. Each job runs in an isolated worker process
(`benchmark.runner.worker`); its row is written when it finishes, in one transaction, by this process only.
"""

from __future__ import annotations

import json
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from tqdm import tqdm

from solvers.errors import InputError

from ..library.schema import load_toml
from .experiment import _Experiment, load_experiment, resolve_path
from .metadata import metadata
from .store import Store
from .worker import WorkerProcess


def results_dir(path: str | Path | None = None) -> Path:
    """--results, else $UAVBENCH_RESULTS, else results/ in the current directory."""
    return Path(path or os.environ.get("UAVBENCH_RESULTS") or "results").resolve()


def experiment_name(text: str) -> str:
    """The experiment `text` names: the `name` of the experiment file it is (a path, or a name in
    benchmark/experiments/), else `text` itself (the name of a store)."""
    path = resolve_path(text)
    return load_toml(path, _Experiment).name if path.suffix == ".toml" and path.is_file() else text


def experiment_store(experiment: str, results: str | Path | None = None) -> Store:
    """The stored results of a finished `uavbench bench`, or a one-line error."""
    db = results_dir(results) / f"{experiment}.sqlite"
    if not db.is_file():
        raise InputError(
            str(db), "", f"no results for experiment {experiment!r} (run `uavbench bench` first)"
        )
    return Store(db, readonly=True)


_local = threading.local()


def _run_local(job: dict) -> dict:
    if not hasattr(_local, "worker"):
        _local.worker = WorkerProcess()
    return _local.worker.run(job)


_dask_worker: WorkerProcess | None = None
_dask_lock = threading.Lock()


def run_on_dask_worker(job: dict) -> dict:
    """Runs inside a Dask worker process: the same isolated worker child as the local pool."""
    global _dask_worker
    with _dask_lock:
        if _dask_worker is None:
            _dask_worker = WorkerProcess()
        return _dask_worker.run(job)


def run(
    experiment: str | Path,
    executor: str = "local",
    n_jobs: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    results: str | Path | None = None,
    progress: bool = True,
) -> tuple[str, Path]:
    from .experiment import resolve_path

    path = resolve_path(experiment)
    spec, jobs = load_experiment(path)  # every check happens before any job starts
    if executor not in ("local", "dask"):
        raise InputError("--executor", "executor", f"unknown executor {executor!r} (known: local, dask)")
    out = results_dir(results)
    store = Store(out / f"{spec.name}.sqlite")
    done = set() if force else store.keys()
    todo = [j for j in jobs if j.key not in done]
    n_jobs = n_jobs or os.cpu_count() or 1
    log = open(out / f"{spec.name}.log", "a")
    run_id = store.start_run(spec.name, metadata(path))
    print(
        f"{spec.name}: {len(jobs)} jobs, {len(jobs) - len(todo)} already stored, {len(todo)} to run "
        f"({executor}, {n_jobs} at a time) -> {store.path}"
    )
    failures = 0
    bar = tqdm(
        total=len(todo), disable=None if progress else True, unit="job", dynamic_ncols=True, mininterval=0.5
    )  # None: no bar when stderr is not a terminal (logs, CI)
    t0 = time.perf_counter()
    try:
        for job, result in _execute(todo, executor, n_jobs, scheduler):
            store.put(run_id, job.to_dict(), job.key, result)
            bad = result["status"] == "error" or result.get("valid") is False
            failures += bad
            log.write(
                json.dumps(
                    {
                        "key": job.key,
                        "instance": job.instance_name,
                        "model": job.model,
                        "solver": job.solver,
                        "n_uavs": job.n_uavs,
                        "objective": job.objective,
                        "seed": job.seed,
                        "status": result["status"],
                        "f2": result.get("f2"),
                        "wall_time": result.get("wall_time"),
                        "message": result.get("message", ""),
                    }
                )
                + "\n"
            )
            log.flush()
            bar.update(1)
            bar.set_postfix(failures=failures)
    finally:
        bar.close()
        log.close()
        store.close()
    print(f"{spec.name}: {len(todo)} jobs in {time.perf_counter() - t0:.1f} s, {failures} failed")
    return spec.name, out / f"{spec.name}.sqlite"


def _execute(todo, executor, n_jobs, scheduler):
    if executor == "local":
        with ThreadPoolExecutor(n_jobs) as pool:
            futures = {pool.submit(_run_local, job.to_dict()): job for job in todo}
            try:
                for fut in as_completed(futures):
                    yield futures[fut], fut.result()
            finally:
                for fut in futures:
                    fut.cancel()
        return
    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=n_jobs, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        )
    client = Client(scheduler or cluster)
    try:
        futures = client.map(run_on_dask_worker, [j.to_dict() for j in todo], pure=False)
        jobs = {f.key: j for f, j in zip(futures, todo)}
        for fut in dask_completed(futures):
            yield jobs[fut.key], fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
