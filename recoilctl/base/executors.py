"""Where batches of work run: this process, all local cores, or a Dask cluster, behind one
``concurrent.futures.Executor`` interface.

* ``serial``: in this process, one task after the other (for debugging and small jobs).
* ``processes``: a local pool of worker processes (``concurrent.futures.ProcessPoolExecutor``),
  one per core by default.
* ``dask``: a Dask ``distributed`` cluster: the one at ``scheduler`` (``tcp://host:port``), or
  a ``LocalCluster`` started here on loopback and stopped afterwards.

:func:`fork_map` is the main job's own pool: forked workers that inherit what they work on.

A task is a top-level function and picklable arguments; its result must not depend on where it
runs (the campaign's draws depend on a sample's index only), so that every executor and worker
count gives the same results.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as ready
from contextlib import contextmanager
from typing import Any, Callable, Hashable, Iterator, Sequence

from threadpoolctl import threadpool_limits

from recoilctl.base.interrupts import stop_if, watching

EXECUTORS = ("serial", "processes", "dask")
WINDOW = 8
"""Tasks in flight at once (:func:`finished_tasks`): four per worker of a two-core machine."""


class ExecutorError(ValueError):
    """An executor cannot be set up as asked (the message names the option)."""


def one_blas_thread() -> threadpool_limits:
    """BLAS on one thread while the context lasts, as in every worker (:func:`_start_worker`):
    a task run in this process then gives the numbers it gives in a worker (a product on two
    BLAS threads sums in another order, which moves the last bits)."""
    return threadpool_limits(1)


class SerialExecutor(Executor):
    """Runs each task when it is submitted, in this process, on one BLAS thread."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        try:
            with one_blas_thread():
                result = fn(*args, **kwargs)
            future.set_result(result)
        except Exception as err:  # noqa: BLE001 -- delivered through the future, as a pool does
            future.set_exception(err)
        return future


def finished_tasks(pool: Executor, fn: Callable[..., Any],
                   tasks: Sequence[tuple[Hashable, tuple[Any, ...]]], *, window: int = WINDOW
                   ) -> Iterator[tuple[Hashable, Future]]:
    """``fn(*args)`` for every ``(key, args)`` of ``tasks`` on ``pool``; yields ``(key,
    future)`` as each finishes (``future.result()`` gives its value or raises its error).

    At most ``window`` tasks are in flight: enough to keep every worker busy, few enough that
    an interrupt is seen between tasks (on the serial executor a task runs when submitted).

    Raises
    ------
    KeyboardInterrupt
        When interrupted, also one that a solver inside a task swallowed; the tasks not
        started are cancelled.
    """
    queue = list(tasks)[::-1]
    futures: dict[Future, Hashable] = {}
    with watching() as interrupted:
        try:
            while queue or futures:
                while queue and len(futures) < window:
                    key, args = queue.pop()
                    futures[pool.submit(fn, *args)] = key
                    stop_if(interrupted)
                finished, _ = wait(futures, return_when=FIRST_COMPLETED, timeout=0.5)
                stop_if(interrupted)
                for future in finished:
                    yield futures.pop(future), future
        finally:
            for future in futures:
                future.cancel()


def default_workers() -> int:
    """One worker per core this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


@contextmanager
def executor(kind: str = "processes", *, workers: int | None = None,
             scheduler: str | None = None) -> Iterator[tuple[Executor, int]]:
    """The executor ``kind`` and its number of workers, shut down when the block ends.

    Parameters
    ----------
    kind : str
        ``serial``, ``processes`` or ``dask`` (module docstring).
    workers : int, optional
        Worker processes (``processes``, or a local Dask cluster); default one per core.
    scheduler : str, optional
        Address of a running Dask scheduler (``dask`` only).

    Raises
    ------
    ExecutorError
        For an unknown kind, a non-positive worker count, a scheduler with another kind, or a
        scheduler that cannot be reached.
    """
    if kind not in EXECUTORS:
        raise ExecutorError(f"--executor: unknown executor {kind!r} (expected one of "
                            f"{', '.join(EXECUTORS)})")
    if workers is not None and workers < 1:
        raise ExecutorError(f"--workers: must be at least 1 (got {workers})")
    if scheduler is not None and kind != "dask":
        raise ExecutorError("--scheduler: names a Dask scheduler; use it with --executor dask")
    if kind == "serial":
        yield SerialExecutor(), 1
        return
    if kind == "processes":
        count = workers or default_workers()
        # fork: the workers start with this process's modules already imported; they leave
        # Ctrl-C to this process, which cancels what has not started.
        pool = ProcessPoolExecutor(max_workers=count, initializer=_start_worker,
                                   mp_context=multiprocessing.get_context("fork"))
        try:
            yield pool, count
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        return
    with _dask(workers, scheduler) as (client, count):
        yield client.get_executor(), count


@contextmanager
def _dask(workers: int | None, scheduler: str | None) -> Iterator[tuple[Any, int]]:
    """A Dask client: of the cluster at ``scheduler``, or of a loopback LocalCluster."""
    try:
        import dask  # only a dask run needs dask and distributed
        from distributed import Client, LocalCluster
    except ImportError:
        raise ExecutorError("--executor dask: Dask is not installed (pip install "
                            "'recoilctl[dask]')") from None

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as err:
            raise ExecutorError(f"--scheduler: cannot reach a Dask scheduler at {scheduler} "
                                f"({err})") from None
        with client:
            yield client, max(1, len(client.scheduler_info()["workers"]))
        return
    count = workers or default_workers()
    # Dask's statistical profiler samples the worker's stack every 10 ms; on these pure-Python
    # loops it cost 18 % of a campaign's wall time (1000 PID samples: 9.0 s, 7.7 s without).
    with dask.config.set({"distributed.worker.profile.enabled": False}), \
            LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                         host="127.0.0.1", dashboard_address=None, silence_logs=50) as cluster, \
            Client(cluster) as client:
        yield client, count


def _start_worker() -> None:
    """A local worker's set-up: Ctrl-C is the parent's to handle (it stops the workers
    itself), and BLAS runs on one thread, as in Dask's workers: the parallel work is one
    worker per core, and BLAS threads on top of it oversubscribe the cores (the default
    study's ``recoilctl run`` on two cores: 71 s with NumPy's and CasADi's OpenBLAS on their
    own thread counts, 47 s on one)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Libraries loaded from now on (CasADi's own OpenBLAS, with IPOPT), and those loaded.
    os.environ.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    threadpool_limits(1)


def _serve(fn: Callable[[Any, Any], Any], shared: Any, items: Sequence[Any],
           conn: Connection) -> None:
    """A forked worker: run the item index it is sent, send back ``(index, ok, value)``."""
    _start_worker()
    while (i := conn.recv()) is not None:
        try:
            conn.send((i, True, fn(shared, items[i])))
        except Exception as err:  # noqa: BLE001 -- the parent raises it
            try:
                conn.send((i, False, err))
            except Exception:  # noqa: BLE001 -- an error that does not pickle
                conn.send((i, False, RuntimeError(f"{type(err).__name__}: {err}")))
    conn.close()


def fork_map(fn: Callable[[Any, Any], Any], shared: Any, items: Sequence[Any], *,
             workers: int | None = None) -> Iterator[tuple[Any, Any]]:
    """``(item, fn(shared, item))`` for every item, as they finish, in forked local workers.

    ``shared`` is inherited by the workers when they fork, never pickled, so it may hold what
    cannot cross a process boundary (closures, compiled CasADi functions); ``fn`` must be a
    top-level function and its results picklable. Items go out in order, the next to the first
    worker free. With one worker (or one item) everything runs in this process, in order, on one
    BLAS thread as in a worker. An interrupt, an error or a consumer that stops early stops the
    workers at once.

    Each worker has a pipe of its own, and nothing else is shared: a worker stopped while it
    sends holds no lock another process waits on (``multiprocessing.Pool`` can hang in
    ``terminate()`` on its shared result queue's lock).
    """
    count = min(workers or default_workers(), len(items))
    if count <= 1:
        for item in items:
            with one_blas_thread():
                value = fn(shared, item)
            yield item, value
        return
    context = multiprocessing.get_context("fork")
    procs, conns = [], []
    try:
        for _ in range(count):
            here, there = context.Pipe()
            proc = context.Process(target=_serve, args=(fn, shared, items, there), daemon=True)
            proc.start()
            there.close()
            procs.append(proc)
            conns.append(here)
        queue = iter(range(len(items)))
        busy = 0
        for conn in conns:
            conn.send(next(queue))
            busy += 1
        while busy:
            for conn in ready(conns):
                try:
                    i, ok, value = conn.recv()
                except EOFError:
                    raise RuntimeError("a worker of the forked pool died") from None
                busy -= 1
                if not ok:
                    raise value
                following = next(queue, None)
                if following is not None:
                    conn.send(following)
                    busy += 1
                yield items[i], value
        for conn in conns:
            conn.send(None)
    finally:
        for proc in procs:
            if proc.is_alive():
                proc.kill()
        for proc in procs:
            proc.join()
        for conn in conns:
            conn.close()
