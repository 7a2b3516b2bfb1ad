"""The main job's forked pool: the same results as one process, in any finishing order, and
a failing item stops the workers at once, and a worker that dies is an error, not a hang."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time

import pytest

from recoilctl.base.executors import fork_map


def _scaled(shared, item):
    return shared["factor"] * item, os.getpid()


def _slow_or_fail(shared, item):
    if item == "fail":
        raise RuntimeError("item failed")
    time.sleep(shared)
    return item


def test_forked_workers_see_what_cannot_be_pickled_and_give_the_serial_results():
    shared = {"factor": 3, "closure": lambda x: x}  # a lambda would not pickle
    items = list(range(7))
    forked = dict(fork_map(_scaled, shared, items, workers=2))
    serial = dict(fork_map(_scaled, shared, items, workers=1))
    assert {k: v[0] for k, v in forked.items()} == {k: v[0] for k, v in serial.items()}
    assert {v[1] for v in serial.values()} == {os.getpid()}
    assert os.getpid() not in {v[1] for v in forked.values()}


def _children() -> set[int]:
    return {p.pid for p in multiprocessing.active_children()}


def test_a_failing_item_stops_the_pool_without_waiting_for_the_others():
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match="item failed"):
        list(fork_map(_slow_or_fail, 30.0, ["slow", "fail", "slow"], workers=2))
    # The slow items sleep 30 s: the workers were stopped, not waited for.
    assert time.perf_counter() - start < 20.0 and not _children()


def test_a_consumer_that_stops_early_stops_the_workers():
    results = fork_map(_slow_or_fail, 0.0, ["a", "b", "c", "d"], workers=2)
    assert next(results)[0] in "abcd"
    results.close()  # as an interrupt in the consumer's loop would
    assert not _children()


def _die(shared, item):
    if item == "die":
        os._exit(3)  # a crash: no exception, no result
    return item


def test_a_worker_that_dies_is_an_error_not_a_hang():
    """multiprocessing.Pool waits for ever on a task whose worker died; this pool raises."""
    def hung(*_):
        raise AssertionError("fork_map hung on a dead worker")
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(30)
    try:
        with pytest.raises(RuntimeError, match="died"):
            list(fork_map(_die, None, ["a", "die", "b"], workers=2))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert not _children()


def _blas_threads(shared, item):
    from threadpoolctl import threadpool_info
    return ([i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"],
            os.environ.get("OPENBLAS_NUM_THREADS"))


def test_forked_workers_run_blas_on_one_thread_and_leave_the_parent_as_it_was():
    import numpy  # noqa: F401 -- loads its OpenBLAS, which the workers must hold to one thread
    from threadpoolctl import threadpool_info, threadpool_limits
    with threadpool_limits(2):  # a parent on two BLAS threads, whatever its environment
        before = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
        seen = dict(fork_map(_blas_threads, None, ["a", "b"], workers=2))
        assert any(n > 1 for n in before)  # a single-threaded build stays at 1
        assert [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"] == before
    for threads, env in seen.values():
        assert threads and all(n == 1 for n in threads) and env == "1"


def test_work_run_in_this_process_runs_blas_on_one_thread_as_a_worker_does():
    import numpy  # noqa: F401 -- loads its OpenBLAS
    from threadpoolctl import threadpool_info, threadpool_limits

    from recoilctl.base.executors import SerialExecutor
    with threadpool_limits(2):  # a parent on two BLAS threads, whatever its environment
        before = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
        assert any(n > 1 for n in before)
        in_place = dict(fork_map(_blas_threads, None, ["a", "b"], workers=1))
        serial = SerialExecutor().submit(_blas_threads, None, "c").result()
        assert [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"] == before
    for threads, _ in [*in_place.values(), serial]:
        assert threads and all(n == 1 for n in threads)
