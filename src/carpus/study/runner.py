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

Either way the process that calls :func:`run_study` owns the output folder: each
finished chunk comes back as plain arrays and is written there immediately (so
remote workers need no shared file system), at most ``2 N`` chunks are in flight,
and an interrupted run resumes from the chunk files present.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import secrets
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from carpus.errors import CarpusError
from carpus.study.definition import StudyDefinition
from carpus.study.store import StudyStore
from carpus.study.workflows import evaluate_chunk, threads_per_task

__all__ = ["RunSummary", "run_study", "dask_client"]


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
    progress: Callable[[int, int], None] | None = None,
    on_chunk: Callable[[int, Path], None] | None = None,
    on_start: Callable[[str, str | None], None] | None = None,
    source_text: str | None = None,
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
    progress : callable(done, total), optional
        Called with chunk counts (done includes skipped chunks) after each chunk.
    on_chunk : callable(index, path), optional
        Called after chunk ``index`` is written; an exception it raises stops the run
        (pending tasks are cancelled, written chunks stay).
    on_start : callable(backend, dashboard_link), optional
        Called once the backend is up.
    source_text : str, optional
        The definition file's text, copied to ``study.toml``.

    Returns
    -------
    RunSummary
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise CarpusError(f"workers must be an integer >= 1; got {workers!r}")
    if scheduler is not None and dask_local:
        raise CarpusError("give either a Dask scheduler address or --dask-local, not both")
    n_workers = workers or os.cpu_count() or 1
    use_dask = client is not None or scheduler is not None or dask_local
    backend = "dask" if use_dask else ("serial" if n_workers == 1 else "process-pool")
    with ExitStack() as stack:
        if backend == "dask" and client is None:  # connect first: no folder for a dead scheduler
            client = stack.enter_context(dask_client(scheduler, local_workers=n_workers,
                                                     timeout=timeout))
        store = StudyStore.create_or_open(directory, definition, source_text)
        pending = store.pending()
        total = definition.n_chunks
        counts = {"done": total - len(pending), "computed": 0, "samples": 0}
        dashboard = getattr(client, "dashboard_link", None) if client is not None else None
        if progress is not None:
            progress(counts["done"], total)

        def finish(result: dict[str, Any]) -> None:
            path = store.write_chunk(result)
            counts["computed"] += 1
            counts["done"] += 1
            counts["samples"] += len(result["sample_id"])
            if progress is not None:
                progress(counts["done"], total)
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
            with cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx) as pool:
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
    return RunSummary(directory=Path(directory), backend=backend, workers=n_workers,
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
