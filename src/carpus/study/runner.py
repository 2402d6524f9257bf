"""Running a study: chunks of samples as tasks, on a local process pool or on Dask.

Backends (no scheduler of our own: tasks go to :mod:`concurrent.futures` or to
:mod:`dask.distributed`):

* ``workers=1``: chunks are evaluated one after the other in this process.
* ``workers=N`` (default: the number of CPUs): a local
  :class:`~concurrent.futures.ProcessPoolExecutor` (``spawn`` start method) with
  ``N`` processes, each task using ``cpu_count // N`` solver/integrator threads.
* ``scheduler="tcp://host:port"``: a :class:`distributed.Client` connected to an
  existing Dask scheduler (started with ``dask scheduler``, dask-jobqueue,
  dask-kubernetes, ...); ``dask_local=True`` starts a
  :class:`distributed.LocalCluster` of ``N`` worker processes for the run.
  Tasks use one thread each; the Dask workers' thread count sets the parallelism.

Either way the process that calls :func:`run_study` owns the output folder: it
holds the folder's lock (:class:`~carpus.study.store.StudyLock`) for the whole run,
each finished chunk comes back as plain arrays and is written there immediately (so
remote workers need no shared file system), at most ``2 N`` chunks are in flight,
and an interrupted run, killed at any moment, resumes from the chunks the manifest
records (see :mod:`carpus.study.store`).

Before anything is created, the run's memory and disk use are estimated
(:func:`estimate_resources`) and a run above the limit (default: half of the
machine's RAM, or of the cgroup's limit when lower) is refused with the estimate.

Local pool workers exit when the process that started them dies (SIGKILL
included): on Linux each worker asks the kernel for SIGKILL at its parent's death
(``prctl(PR_SET_PDEATHSIG)``), and everywhere a watchdog thread exits the worker
when its parent PID changes (checked every 0.5 s). Without it a killed run's
workers would wait on their task queue for ever (they hold its write end too), and
so would the multiprocessing resource tracker.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import ctypes.util
import multiprocessing
import os
import secrets
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from carpus.errors import CarpusError
from carpus.study.definition import StudyDefinition
from carpus.study.store import StudyLock, StudyStore
from carpus.study.workflows import evaluate_chunk, threads_per_task

__all__ = [
    "ResourceEstimate",
    "RunSummary",
    "check_resources",
    "dask_client",
    "estimate_resources",
    "memory_limit",
    "run_study",
]

#: Bytes per sample of a chunk: each workflow's ``sample_bytes`` (measured with
#: tracemalloc, with margins: carpus.study.tremor, .static_opt, .emg).
#: Resident size of one more worker process (Python, numpy, numba, carpus imported).
_PROCESS = 2.0e8


@dataclass(frozen=True, slots=True, kw_only=True)
class ResourceEstimate:
    """Memory and disk a run needs, estimated before anything is allocated.

    Attributes
    ----------
    design_bytes : int
        The design in the main process (unit samples, mapped values, the Parquet
        copy): ``6 * 8 * n_runs * (d + 1)``.
    chunk_bytes : int
        One chunk's evaluation (workflow constants measured with tracemalloc).
    concurrent_chunks : int
        Chunks evaluated at once (1 serial; N for N processes or Dask workers).
    process_bytes : int
        Extra worker processes (about 200 MB each).
    disk_bytes : int
        Parquet files: samples and chunks (8 bytes a value, 4 kB a file).
    """

    design_bytes: int
    chunk_bytes: int
    concurrent_chunks: int
    process_bytes: int
    disk_bytes: int

    @property
    def memory_bytes(self) -> int:
        """Total memory: design + concurrent chunks + worker processes."""
        return self.design_bytes + self.concurrent_chunks * self.chunk_bytes + self.process_bytes


def memory_limit(max_memory: str | int | None = None) -> int:
    """The memory limit (bytes): ``max_memory`` (bytes or a size such as ``"8G"``), else
    ``CARPUS_MAX_MEMORY``, else half the machine's RAM or of the cgroup limit
    (:func:`carpus.io.validate.memory_limit`)."""
    from carpus.io.validate import memory_limit as limit

    return limit(max_memory)


def estimate_resources(definition: StudyDefinition, workers: int = 1) -> ResourceEstimate:
    """Estimate the memory and disk of running ``definition`` on ``workers`` processes.

    Per-sample constants were measured with :mod:`tracemalloc` (peak of one
    :func:`~carpus.study.workflows.evaluate` call, see the module constants) and carry
    a margin; the estimate is an upper bound for planning, not an exact figure.
    """
    from carpus.study.workflows import output_names, workflow_of

    n, d, c = definition.n_runs, len(definition.parameters), definition.chunk_size
    chunk = min(c, n)
    per = workflow_of(definition).sample_bytes(definition)
    n_out = len(definition.outputs or output_names(definition))
    design = 6 * 8 * n * (d + 1)
    disk = 8 * n * (2 * d + n_out + 3) + 4096 * (definition.n_chunks + 1)
    return ResourceEstimate(design_bytes=int(design), chunk_bytes=int(min(per * chunk, 1e30)),
                            concurrent_chunks=max(1, workers),
                            process_bytes=int(_PROCESS * workers) if workers > 1 else 0,
                            disk_bytes=int(disk))


def check_resources(definition: StudyDefinition, workers: int = 1,
                    max_memory: str | int | None = None,
                    directory: str | os.PathLike[str] | None = None) -> ResourceEstimate:
    """:func:`estimate_resources`, refused above the memory limit (``max_memory``, see
    :func:`memory_limit`) or above the free space of ``directory``'s file system.

    Raises
    ------
    carpus.io.validate.MemoryLimitError
        One line with the estimate, its parts, the limit and what to change.
    CarpusError
        Not enough free disk space, or an invalid ``max_memory``.
    """
    from carpus.io.validate import check_memory, format_bytes

    est = estimate_resources(definition, workers)
    procs = f", {format_bytes(est.process_bytes)} for {workers} worker processes" \
        if est.process_bytes else ""
    check_memory(
        est.memory_bytes,
        f"study {definition.name!r} ({format_bytes(est.design_bytes)} for the design of "
        f"{definition.n_runs:,} runs x {len(definition.parameters)} parameters, "
        f"{format_bytes(est.chunk_bytes)} per chunk of "
        f"{min(definition.chunk_size, definition.n_runs):,} samples x "
        f"{est.concurrent_chunks} at once{procs})",
        limit=max_memory,
        hint="use fewer samples, a smaller chunk_size, a shorter duration or fewer workers")
    if directory is not None:
        probe = Path(directory).absolute()
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        try:
            free: int | None = shutil.disk_usage(probe).free
        except OSError:  # pragma: no cover
            free = None
        if free is not None and est.disk_bytes > free:
            raise CarpusError(f"study {definition.name!r} would write about "
                              f"{format_bytes(est.disk_bytes)} of Parquet files; {probe} has "
                              f"{format_bytes(free)} free")
    return est


_PR_SET_PDEATHSIG = 1


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def _worker_init(parent: int) -> None:
    """Pool-worker initializer: exit when the parent process dies (module docstring)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="carpus-parent-watch").start()


@dataclass(frozen=True, slots=True, kw_only=True)
class RunSummary:
    """What a call of :func:`run_study` did.

    Attributes
    ----------
    directory : Path
    backend : "serial", "process-pool" or "dask"
    workers : int
    chunks_total, chunks_computed, chunks_skipped : int
        Skipped chunks were already in the folder (resume).
    samples_computed : int
    elapsed : float
        s, wall time of the computation (without start-up of the pool or cluster).
    dashboard : str or None
        Dask dashboard link.
    """

    directory: Path
    backend: str
    workers: int
    chunks_total: int
    chunks_computed: int
    chunks_skipped: int
    samples_computed: int
    elapsed: float
    dashboard: str | None = None

    @property
    def samples_per_second(self) -> float:
        """Computed samples per second of wall time (0 when nothing was computed)."""
        return self.samples_computed / self.elapsed if self.elapsed > 0 else 0.0


@contextmanager
def dask_client(scheduler: str | None = None, *, local_workers: int | None = None,
                timeout: float = 10.0, processes: bool = True) -> Iterator[Any]:
    """A :class:`distributed.Client` on ``scheduler``, or on a new LocalCluster.

    Raises
    ------
    CarpusError
        dask.distributed is not installed, or the scheduler cannot be reached within
        ``timeout`` seconds.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover
        raise CarpusError("Dask runs need dask.distributed: pip install 'carpus[study]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{timeout}s")
        except (OSError, TimeoutError) as exc:
            raise CarpusError(f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s "
                              f"({type(exc).__name__}); is `dask scheduler` running there and the "
                              "port open?") from None
        except (TypeError, ValueError) as exc:
            raise CarpusError(f"invalid Dask scheduler address {scheduler!r}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = local_workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                           dashboard_address=":0")
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _pending_args(store: StudyStore, pending: list[int], threads: int) -> Iterator[tuple[Any, ...]]:
    values = store.samples()
    for i in pending:
        a, b = store.chunk_rows(i)
        yield (store.definition, i, list(range(a, b)), values[a:b], threads)


def run_study(
    definition: StudyDefinition,
    directory: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    dask_local: bool = False,
    client: Any = None,
    timeout: float = 10.0,
    progress: Callable[[int, int, Mapping[str, object]], None] | None = None,
    on_chunk: Callable[[int, Path], None] | None = None,
    on_start: Callable[[str, str | None], None] | None = None,
    source_text: str | None = None,
    max_memory: str | int | None = None,
    on_warning: Callable[[str], None] | None = None,
) -> RunSummary:
    """Run (or resume) ``definition`` into the study folder ``directory``.

    Parameters
    ----------
    definition : StudyDefinition
    directory : path
        Created if needed; a folder holding another study is refused.
    workers : int, optional
        Local processes, or LocalCluster workers with ``dask_local`` (default the
        number of CPUs); 1 runs in this process.
    scheduler : str, optional
        Address of a Dask scheduler, e.g. ``tcp://10.0.0.5:8786``.
    dask_local : bool
        Start a LocalCluster for this run.
    client : distributed.Client, optional
        An existing client (takes precedence over ``scheduler``).
    timeout : float
        s, to connect to ``scheduler``.
    progress : callable(done, total, info), optional
        The library's progress signature (issue 14): called with chunk counts (done
        includes skipped chunks) at the start and after each chunk; ``info`` holds
        ``samples`` (samples computed by this run so far) and, after a chunk,
        ``chunk`` (its index).
    on_chunk : callable(index, path), optional
        Called after chunk ``index`` is written; an exception it raises stops the run
        (pending tasks are cancelled, written chunks stay).
    on_start : callable(backend, dashboard_link), optional
        Called once the backend is up.
    source_text : str, optional
        The definition file's text, copied to ``study.toml``.
    max_memory : int or str, optional
        Bytes, or a size such as ``"8G"``; a run whose estimate
        (:func:`check_resources`) exceeds it is refused before anything is created.
        Default :func:`memory_limit` (half the RAM).
    on_warning : callable(message), optional
        Told of repairs (a stale lock taken over, a corrupt chunk recomputed);
        default :func:`warnings.warn` with :class:`~carpus.study.store.StudyWarning`.

    Returns
    -------
    RunSummary

    Raises
    ------
    CarpusError
        Invalid options, a run above the memory limit, an unreachable scheduler, a
        folder in use by another run (its lock names the PID) or holding another
        study. A folder this call created is removed again when the run fails before
        its first chunk is recorded.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise CarpusError(f"workers must be an integer >= 1; got {workers!r}")
    if scheduler is not None and dask_local:
        raise CarpusError("give either a Dask scheduler address or --dask-local, not both")
    n_workers = workers or os.cpu_count() or 1
    use_dask = client is not None or scheduler is not None or dask_local
    backend = "dask" if use_dask else ("serial" if n_workers == 1 else "process-pool")
    local = backend == "process-pool" or (backend == "dask" and dask_local)
    check_resources(definition, n_workers if local else 1, max_memory, directory)
    with ExitStack() as stack:
        if backend == "dask" and client is None:  # connect first: no folder for a dead scheduler
            client = stack.enter_context(dask_client(scheduler, local_workers=n_workers,
                                                     timeout=timeout))
        lock = StudyLock.acquire(directory, on_warning)
        stack.callback(lock.release)
        store: StudyStore | None = None
        try:
            store = StudyStore.create_or_open(directory, definition, source_text, on_warning)
            summary = _run(store, backend, n_workers, client, progress, on_chunk, on_start)
        except BaseException:
            if lock.created_directory and (store is None or not store.records):
                lock.release()
                shutil.rmtree(directory, ignore_errors=True)  # nothing of value in it yet
            raise
    return summary


def _run(store: StudyStore, backend: str, n_workers: int, client: Any,
         progress: Callable[[int, int, Mapping[str, object]], None] | None,
         on_chunk: Callable[[int, Path], None] | None,
         on_start: Callable[[str, str | None], None] | None) -> RunSummary:
    definition = store.definition
    pending = store.pending()
    total = definition.n_chunks
    counts = {"done": total - len(pending), "computed": 0, "samples": 0}
    dashboard = getattr(client, "dashboard_link", None) if client is not None else None
    if progress is not None:
        progress(counts["done"], total, {"samples": 0})

    def finish(result: dict[str, Any]) -> None:
        path = store.write_chunk(result)
        counts["computed"] += 1
        counts["done"] += 1
        counts["samples"] += len(result["sample_id"])
        if progress is not None:
            progress(counts["done"], total, {"samples": counts["samples"],
                                             "chunk": int(result["chunk"])})
        if on_chunk is not None:
            on_chunk(int(result["chunk"]), path)

    t0 = time.perf_counter()
    if pending and backend == "serial":
        if on_start is not None:
            on_start(backend, None)
        t0 = time.perf_counter()
        for args in _pending_args(store, pending, threads_per_task(1)):
            finish(evaluate_chunk(*args))
    elif pending and backend == "process-pool":
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx,
                                    initializer=_worker_init,
                                    initargs=(os.getpid(),)) as pool:
            if on_start is not None:
                on_start(backend, None)
            t0 = time.perf_counter()
            _drive_pool(pool, _pending_args(store, pending, threads_per_task(n_workers)),
                        2 * n_workers, finish)
    elif pending:
        if on_start is not None:
            on_start(backend, dashboard)
        n_dask = len(client.scheduler_info().get("workers", {})) or n_workers
        t0 = time.perf_counter()
        _drive_dask(client, store, pending, 2 * n_dask, finish)
    elapsed = time.perf_counter() - t0 if pending else 0.0
    return RunSummary(directory=store.directory, backend=backend, workers=n_workers,
                      chunks_total=total, chunks_computed=counts["computed"],
                      chunks_skipped=total - len(pending), samples_computed=counts["samples"],
                      elapsed=elapsed, dashboard=dashboard)


def _drive_pool(pool: cf.Executor, tasks: Iterator[tuple[Any, ...]], window: int,
                finish: Callable[[dict[str, Any]], None]) -> None:
    running: set[cf.Future[Any]] = set()
    try:
        for args in tasks:
            running.add(pool.submit(evaluate_chunk, *args))
            if len(running) >= window:
                ready, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for f in sorted(ready, key=lambda f: f.result()["chunk"]):
                    finish(f.result())
        for f in cf.as_completed(running):
            finish(f.result())
    except BaseException:
        for f in running:
            f.cancel()
        raise


def _drive_dask(client: Any, store: StudyStore, pending: list[int], window: int,
                finish: Callable[[dict[str, Any]], None]) -> None:
    from distributed import as_completed

    threads = 1
    tasks = _pending_args(store, pending, threads)
    fp = store.manifest["fingerprint"][:10]
    futures = []

    run = secrets.token_hex(3)

    def submit(args: tuple[Any, ...]) -> Any:
        fut = client.submit(evaluate_chunk, *args, pure=False,
                            key=f"carpus-study-{fp}-{run}-chunk-{args[1]:06d}")
        futures.append(fut)
        return fut

    for args in tasks:
        submit(args)
        if len(futures) >= window:
            break
    ac = as_completed(futures)
    try:
        for fut in ac:
            result = fut.result()
            fut.release()
            finish(result)
            nxt = next(tasks, None)
            if nxt is not None:
                ac.add(submit(nxt))
    except BaseException:
        for f in futures:
            f.cancel()
        raise
