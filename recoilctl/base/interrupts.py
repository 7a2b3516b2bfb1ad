"""Telling an interrupt (Ctrl-C) apart from a solver failure inside CasADi.

CasADi checks for a pending SIGINT inside its solvers (CVODES, IPOPT, its function
evaluations), catches the KeyboardInterrupt that Python's handler raises there and reports a
failed step instead -- which CVODES may even retry and recover from, so the interrupt is lost.
:func:`watching` notes every SIGINT while the default handling goes on, so that code can ask
whether one arrived (after a solver's error, and after each solver call that returned) and
stop as the user asked.

Signal handlers belong to the process, so the watch is one per process: a nested
:func:`watching` shares the outermost one's record (a command line that watches from its
start sees an interrupt that arrived before the job's own watch began).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Any, Callable, Iterator

_active: list[threading.Event] = []
"""The outermost watch's record while one is installed (the process's SIGINT handler)."""


@contextmanager
def watching() -> Iterator[Callable[[], bool]]:
    """Within the block SIGINT is noted, then handled as before; yields ``seen()``.

    Outside the main thread (where Python delivers no signal) ``seen()`` is always False.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    if _active:
        yield _active[0].is_set
        return
    arrived = threading.Event()
    previous = signal.getsignal(signal.SIGINT)

    def note(signum: int, frame: Any) -> None:
        arrived.set()
        if callable(previous):
            previous(signum, frame)
        elif previous == signal.SIG_DFL:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, note)
    _active.append(arrived)
    try:
        yield arrived.is_set
    finally:
        _active.clear()
        signal.signal(signal.SIGINT, previous)


def stop_if(seen: Callable[[], bool]) -> None:
    """Raise KeyboardInterrupt if ``seen()``: an interrupt a solver swallowed."""
    if seen():
        raise KeyboardInterrupt
