"""Evaluate a task over samples: in process, in local processes, or on Dask.

Only a picklable *factory* crosses process boundaries: CasADi Functions holding Python
Callbacks do not unpickle (docs/architecture.md §7), so each worker process calls
``task_factory()`` once and keeps the task it returns for all its samples.

A task maps one parameter vector to a result mapping::

    task(theta: (p,) ndarray) -> {"values": {...}, "converged": bool,
                                  "residual": float, "message": str}

Missing keys default to ``values={}``, ``converged=True``, ``residual=nan``,
``message=""``. An exception raised by the task for one sample becomes a non-converged
result carrying the exception text; it never stops the run. A failure of the factory (the
worker cannot be set up) does stop it with `WorkerSetupError`: recording every sample as
failed would poison a resumable result file.

Threads: worker processes are started with OPENBLAS_NUM_THREADS = OMP_NUM_THREADS =
MKL_NUM_THREADS = 1 (threaded BLAS inside SuperLU was measured up to 100x slower). The
variables must be set before the worker imports numpy, so the parent sets them in its own
environment while it starts the pool (restored afterwards) and the worker initializer sets
them again. Pools use the "spawn" start method: forking a parent that has loaded CasADi
or a threaded BLAS is unsafe, and a forked BLAS keeps the parent's thread count.
Dask workers get the same variables from distributed's ``nanny.pre-spawn-environ``
default (and, for ``scheduler="local"``, from the cluster's ``env``).

Memory: that same default also sets ``MALLOC_TRIM_THRESHOLD_=65536`` in every worker, and
an explicit trim threshold turns off glibc's dynamic mmap threshold, so every numpy array
above 128 KB is mapped and unmapped afresh with its page faults: our samples then ran
1.5-1.9x slower in a Dask worker than in process (a numpy/SuperLU task: 1.22 s in process,
1.95 s with the variable set, 1.85-2.1 s thread time in a 1-worker LocalCluster, 1.2-1.4 s
without it). :func:`local_cluster` starts its workers without it; a remote cluster's
workers should be started the same way (unset in ``distributed.nanny.pre-spawn-environ``).

Dask: a task costs ~10 ms of scheduling and transfer, more than a strip-theory sample, so
after the first samples are timed, samples go out in chunks of about `DASK_TASK_SECONDS`
(results are still delivered, and so stored, as each chunk returns).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SINGLE_THREAD_ENV",
    "RunSummary",
    "WorkerSetupError",
    "dask_client",
    "normalise_result",
    "run_samples",
]

SINGLE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                     "MKL_NUM_THREADS": "1"}

_RESULT_KEYS = ("values", "converged", "residual", "message")


class WorkerSetupError(RuntimeError):
    """``task_factory()`` failed in a worker: the run cannot proceed."""


@dataclass(frozen=True)
class RunSummary:
    """What `run_samples` did (the results themselves went to ``on_result``)."""

    n_requested: int
    n_done: int
    n_converged: int
    n_failed: int
    elapsed_s: float
    workers: int
    backend: str
    tasks: int = 0     # units of work sent out (Dask sends cheap samples in chunks)

    @property
    def success(self) -> bool:
        return self.n_done == self.n_requested

    @property
    def rate_per_s(self) -> float:
        return self.n_done / self.elapsed_s if self.elapsed_s > 0 else math.inf

    def summary(self) -> str:
        return (f"{self.n_done}/{self.n_requested} samples ({self.n_converged} converged, "
                f"{self.n_failed} not converged) in {self.elapsed_s:.2f} s on "
                f"{self.workers} worker(s) [{self.backend}]")

    def to_dict(self) -> dict:
        return {"n_requested": self.n_requested, "n_done": self.n_done,
                "n_converged": self.n_converged, "n_failed": self.n_failed,
                "elapsed_s": self.elapsed_s, "workers": self.workers,
                "backend": self.backend, "tasks": self.tasks}


def normalise_result(result) -> dict:
    """Check a task's result mapping and fill defaults (see the module docstring)."""
    if not isinstance(result, Mapping):
        raise TypeError(f"a task must return a mapping with keys {list(_RESULT_KEYS)}, "
                        f"not {type(result).__name__}")
    unknown = [k for k in result if k not in _RESULT_KEYS]
    if unknown:
        raise TypeError(f"task result has unknown keys {unknown}; allowed "
                        f"{list(_RESULT_KEYS)} (put outputs under 'values')")
    values = result.get("values", {})
    if not isinstance(values, Mapping):
        raise TypeError("task result 'values' must be a mapping of output names")
    return {"values": dict(values), "converged": bool(result.get("converged", True)),
            "residual": float(result.get("residual", math.nan)),
            "message": str(result.get("message", ""))}


def _failed(exc: BaseException) -> dict:
    return {"values": {}, "converged": False, "residual": math.nan,
            "message": f"{type(exc).__name__}: {exc}"}


def _evaluate(task, theta) -> dict:
    try:
        return normalise_result(task(np.array(theta, dtype=float)))
    except Exception as exc:  # noqa: BLE001 - one bad sample must not end the run
        return _failed(exc)


# -- per-worker state -----------------------------------------------------------------------
# Thread-local: a Dask worker with several threads builds one task per thread, because a
# task (CasADi Callbacks with LU caches) is not safe to share between threads.
_LOCAL = threading.local()


def _state() -> dict:
    if not hasattr(_LOCAL, "state"):
        _LOCAL.state = {}
    return _LOCAL.state


def _worker_init(task_factory, token: str) -> None:
    os.environ.update(SINGLE_THREAD_ENV)
    state = _state()
    state.clear()
    state["token"] = token
    try:
        state["task"] = task_factory()
    except Exception:  # noqa: BLE001 - reported by the first sample as WorkerSetupError
        state["error"] = traceback.format_exc()


def _worker_task(task_factory, token: str):
    """The task of this worker for run ``token``, built once (also for Dask workers)."""
    state = _state()
    if state.get("token") != token:
        _worker_init(task_factory, token)
    if "error" in state:
        raise WorkerSetupError("task_factory() failed in worker process "
                               f"{os.getpid()}:\n{state['error']}")
    return state["task"]


def _pool_eval(index: int, theta, token: str):
    return index, _evaluate(_worker_task(None, token), theta)


def _dask_eval(task_factory, token: str, chunk):
    """Evaluate a chunk of (index, theta) in a Dask worker: ([(index, result)], seconds
    spent on the samples, the task's one-time build excluded)."""
    task = _worker_task(task_factory, token)
    t0 = time.perf_counter()
    out = [(index, _evaluate(task, theta)) for index, theta in chunk]
    return out, time.perf_counter() - t0


@contextlib.contextmanager
def _single_threaded_environ():
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


# -- backends ----------------------------------------------------------------------------------
def _run_inprocess(task_factory, items, deliver, workers):
    try:
        task = task_factory()
    except Exception as exc:  # any setup failure stops the run
        raise WorkerSetupError(f"task_factory() failed: {type(exc).__name__}: {exc}") from exc
    for index, theta in items:
        deliver(index, theta, _evaluate(task, theta))


def _windowed(submit, wait_some, items, window, deliver, thetas_by_index):
    """Keep at most ``window`` tasks in flight; deliver results as they complete."""
    pending = set()
    it = iter(items)
    exhausted = False
    while True:
        while not exhausted and len(pending) < window:
            try:
                index, theta = next(it)
            except StopIteration:
                exhausted = True
                break
            pending.add(submit(index, theta))
        if not pending:
            return
        done, rest = wait_some(pending)
        pending.clear()
        pending.update(rest)
        error = None
        for fut in done:
            try:
                index, result = fut.result()
            except Exception as exc:  # noqa: BLE001 - setup error, broken pool: raise after
                error = error or exc
                continue
            deliver(index, thetas_by_index[index], result)
        if error is not None:
            raise error


def _run_processes(task_factory, items, deliver, workers, mp_context="spawn"):
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    token = uuid.uuid4().hex
    ctx = multiprocessing.get_context(mp_context)
    thetas_by_index = dict(items)
    with _single_threaded_environ():
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                   initializer=_worker_init,
                                   initargs=(task_factory, token))
        try:
            _windowed(lambda i, th: pool.submit(_pool_eval, i, th, token),
                      lambda fs: wait(fs, return_when=FIRST_COMPLETED),
                      items, 4 * workers, deliver, thetas_by_index)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


def local_cluster(workers: int):
    """A Dask LocalCluster of ``workers`` single-threaded worker processes, started without
    distributed's ``MALLOC_TRIM_THRESHOLD_`` (module docstring: it slowed our samples
    1.5-1.9x). The caller closes it."""
    import dask
    from dask.distributed import LocalCluster

    environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ",
                                                 {}).items()
               if k != "MALLOC_TRIM_THRESHOLD_"}
    # the nannies read this when they are created, here in the caller's process
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        return LocalCluster(n_workers=max(workers, 1), threads_per_worker=1,
                            processes=True, env=dict(SINGLE_THREAD_ENV),
                            dashboard_address=None)


def _dask_client(scheduler, workers):
    try:
        from dask.distributed import Client
    except ImportError:
        raise ImportError("scheduler= needs Dask distributed, which is not installed; "
                          "install casflutter[distributed] (pip install 'dask[distributed]') "
                          "or run without a scheduler (local processes)") from None
    if hasattr(scheduler, "submit"):  # an existing Client: the caller owns it
        return scheduler, contextlib.nullcontext()
    if scheduler == "local":
        cluster = local_cluster(workers)
        client = Client(cluster)
        stack = contextlib.ExitStack()
        stack.callback(cluster.close)
        stack.callback(client.close)
        return client, stack
    if isinstance(scheduler, str):
        client = Client(scheduler)
        return client, contextlib.closing(client)
    raise ValueError(f"scheduler must be 'local', a scheduler address or a Client, not "
                     f"{scheduler!r}")


@contextlib.contextmanager
def dask_client(scheduler, workers: int = 1):
    """A Dask ``Client`` for ``scheduler`` ("local", an address or a Client), closed after.

    "local" starts a LocalCluster of ``workers`` single-threaded worker processes (no
    dashboard) and closes it on exit; an address connects to a running scheduler; a Client
    passed in is yielded as is and left open. Connecting to an address that does not
    answer raises OSError (distributed's timeout, ``distributed.comm.timeouts.connect``).
    Reusing one client over several `run_samples` calls skips the cluster start-up
    (seconds) and lets the workers keep their tasks' imports warm.
    """
    client, owner = _dask_client(scheduler, workers)
    with owner:
        yield client


# A Dask task costs ~10 ms of scheduling and transfer (measured: 400 no-op tasks on a
# 2-worker LocalCluster, 3-4 s); cheap samples (strip theory: 5-30 ms) are sent in chunks
# sized from the measured time per sample to take about this long.
DASK_TASK_SECONDS = 0.25


def _chunk_size(per_sample, remaining: int, n_workers: int) -> int:
    """Samples in the next Dask task: one until a sample has been timed, then enough for
    ~DASK_TASK_SECONDS, but at most a quarter of each worker's share of what is left
    (load balance at the end; a killed run loses only what is in flight)."""
    if per_sample is None:
        return 1
    want = int(DASK_TASK_SECONDS / max(per_sample, 1e-6))
    return max(1, min(want, remaining // (4 * n_workers)))


def _run_dask(task_factory, items, deliver, workers, scheduler):
    client, owner = _dask_client(scheduler, workers)
    from dask.distributed import wait

    token = uuid.uuid4().hex
    thetas_by_index = dict(items)
    tasks = 0
    with owner:
        n_workers = max(len(client.scheduler_info().get("workers", {})), workers, 1)
        window = 4 * n_workers
        timed = {"samples": 0, "seconds": 0.0}
        position = 0
        pending = set()
        try:
            while True:
                while position < len(items) and len(pending) < window:
                    per_sample = (timed["seconds"] / timed["samples"] if timed["samples"]
                                  else None)
                    size = _chunk_size(per_sample, len(items) - position, n_workers)
                    chunk = items[position:position + size]
                    position += size
                    pending.add(client.submit(_dask_eval, task_factory, token, chunk,
                                              pure=False))
                    tasks += 1
                if not pending:
                    return tasks
                done, rest = wait(pending, return_when="FIRST_COMPLETED")
                pending = set(rest)
                error = None
                for fut in done:
                    try:
                        results, seconds = fut.result()
                    except Exception as exc:  # noqa: BLE001 - setup error: raise after
                        error = error or exc
                        continue
                    timed["samples"] += len(results)
                    timed["seconds"] += seconds
                    for index, result in results:
                        deliver(index, thetas_by_index[index], result)
                if error is not None:
                    raise error
        except BaseException:
            if pending:
                client.cancel(list(pending))
            raise


def run_samples(task_factory: Callable[[], Callable], indices: Sequence[int], thetas, *,
                workers: int = 1, scheduler=None,
                on_result: Callable[[int, np.ndarray, dict], None] | None = None,
                progress: Callable[[int, int], None] | None = None) -> RunSummary:
    """Evaluate ``task(theta)`` for each sample and deliver results as they finish.

    Parameters
    ----------
    task_factory : callable
        ``task_factory() -> task``; picklable when ``workers > 1`` or with a scheduler
        (a module-level function or class instance). Called once per worker process.
    indices : sequence of int
        Sample indices (e.g. the ones a resumed store still lacks); unique.
    thetas : (len(indices), p) array_like
        Parameter vectors, row ``k`` belonging to ``indices[k]``.
    workers : int
        1 evaluates in this process; more uses a process pool of that size (or sizes the
        local Dask cluster).
    scheduler : None, "local", str or dask.distributed.Client
        Use Dask distributed: a local cluster, a scheduler address, or a client.
    on_result : callable, optional
        ``on_result(index, theta, result)`` in completion order (not index order), in
        this process; e.g. ``store.add``. ``result`` has keys values, converged,
        residual, message.
    progress : callable, optional
        ``progress(done, total)`` after each delivered result, counting this call's
        samples only (see `casflutter.uq.progress.ProgressReporter`).

    Returns
    -------
    RunSummary

    Notes
    -----
    Worker processes are spawned, so a script that calls this with ``workers > 1`` must
    guard its entry point with ``if __name__ == "__main__":``. A worker that dies (e.g. a
    segfault) ends the run with ``BrokenProcessPool``; results already delivered are kept,
    so a resumed run continues from there.

    Raises
    ------
    WorkerSetupError
        ``task_factory()`` failed. Results delivered before it stay delivered.
    """
    idx = [int(i) for i in indices]
    th = np.asarray(thetas, dtype=float)
    if not idx and th.size == 0:
        th = th.reshape(0, 0)
    if th.ndim != 2 or th.shape[0] != len(idx):
        raise ValueError(f"thetas must be ({len(idx)}, p) to match the indices; got shape "
                         f"{th.shape}")
    if len(set(idx)) != len(idx):
        raise ValueError("sample indices must be unique")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be a positive integer, not {workers!r}")
    items = [(i, th[k].copy()) for k, i in enumerate(idx)]
    total = len(items)
    counts = {"done": 0, "converged": 0}

    def deliver(index, theta, result):
        counts["done"] += 1
        counts["converged"] += bool(result["converged"])
        if on_result is not None:
            on_result(index, theta, result)
        if progress is not None:
            progress(counts["done"], total)

    t0 = time.perf_counter()
    tasks = total
    if scheduler is not None:
        backend = "dask"
        tasks = _run_dask(task_factory, items, deliver, int(workers), scheduler)
    elif workers == 1 or total <= 1:
        backend = "in-process"
        _run_inprocess(task_factory, items, deliver, 1)
    else:
        backend = "processes"
        _run_processes(task_factory, items, deliver, min(int(workers), total))
    elapsed = time.perf_counter() - t0
    return RunSummary(n_requested=total, n_done=counts["done"],
                      n_converged=counts["converged"],
                      n_failed=counts["done"] - counts["converged"], elapsed_s=elapsed,
                      workers=1 if backend == "in-process" else int(workers),
                      backend=backend, tasks=tasks)
