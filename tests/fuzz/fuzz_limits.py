"""A bounded run time for each fuzz case (issue 17: four inputs hung for over 180 s).

The bound is on work, not on the clock (speed goes in ``benchmarks/``, and the 2 cores
are shared): the process's CPU time (``ITIMER_PROF``, all threads), at most
``CARPUS_FUZZ_CASE_CPU_S`` (default 300 s) per case. The slowest case of the suite
measured 1.2 s of CPU (297 guarded cases) with the numba kernels cached; the limit leaves room for the
kernels' first compilation on a fresh checkout. A case past it is stopped by
``SIGPROF`` with its input in the message. A hang that burns no CPU (or sits in
compiled code the signal cannot interrupt) ends the process after
``CARPUS_FUZZ_CASE_WALL_S`` (default 1800 s) with every thread's stack
(:func:`faulthandler.dump_traceback_later`), rather than stalling the suite.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

CPU_LIMIT_S = float(os.environ.get("CARPUS_FUZZ_CASE_CPU_S", "300"))
WALL_LIMIT_S = float(os.environ.get("CARPUS_FUZZ_CASE_WALL_S", "1800"))

#: (CPU seconds, case) of every guarded case of the session, for measuring the limit.
DURATIONS: list[tuple[float, str]] = []


class CaseHung(BaseException):
    """Raised in a fuzz case that uses more than :data:`CPU_LIMIT_S` of CPU (a
    ``BaseException``, so no ``except Exception`` in the code under test swallows it)."""


@contextlib.contextmanager
def bounded_run(case: object) -> Iterator[None]:
    """Run the body as one fuzz case within the CPU limit; ``case`` names its input."""
    usable = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if not usable:
        yield
        return

    def on_limit(signum: int, frame: object) -> None:
        raise CaseHung(f"fuzz case used {CPU_LIMIT_S:g} s of CPU without ending (a hang): "
                       f"{case!r}"[:2000])

    old = signal.signal(signal.SIGPROF, on_limit)
    signal.setitimer(signal.ITIMER_PROF, CPU_LIMIT_S)
    faulthandler.dump_traceback_later(WALL_LIMIT_S, exit=True, file=sys.__stderr__)
    cpu0 = time.process_time()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)
        faulthandler.cancel_dump_traceback_later()
        DURATIONS.append((time.process_time() - cpu0, repr(case)[:200]))
