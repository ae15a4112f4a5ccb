"""Stopping on request: SIGINT and SIGTERM end a run or a sweep the same way, by unwinding (every
`finally` runs, partial folders are removed), and what was kept is reported in one line.

- `Interrupted` is a KeyboardInterrupt (so `except Exception` never swallows it) carrying the signal
  and a report of what was kept (`3 of 12 points done and kept in ...`).
- `terminate_like_interrupt()` makes SIGTERM raise `Interrupted` in the main thread, as Ctrl-C does.
- `init_pool_worker(main_pid)`, the initializer of a sweep's pool processes: SIGINT is left to the
  main process (it stops the workers itself), SIGTERM unwinds the running point and exits, and a
  watchdog thread sends that SIGTERM when the main process is gone (`kill -9` of the sweep), so no
  worker runs on for minutes after its sweep died.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Iterator
from types import FrameType

from simulator.partial_folders import pid_alive

WATCHDOG_INTERVAL_S = 0.5
EXIT_GRACE_S = 10.0  # a terminated worker that has not exited after unwinding by then is ended


class Interrupted(KeyboardInterrupt):
    """The user stopped the program (SIGINT or SIGTERM); `report` says what was kept."""

    def __init__(self, report: str = "", signum: int = signal.SIGINT) -> None:
        # both in args: SimPy re-raises a process's exception as type(exc)(*exc.args), which must keep
        # the signal (a SIGTERM inside a process step exited 130 instead of 143)
        super().__init__(report, signum)
        self.report = report
        self.signum = signum

    def __str__(self) -> str:
        return self.report

    @property
    def exit_code(self) -> int:
        return 128 + int(self.signum)


def _raise_interrupted(signum: int, frame: FrameType | None) -> None:
    raise Interrupted("", signum)


@contextlib.contextmanager
def terminate_like_interrupt() -> Iterator[None]:
    """Within: SIGTERM (and SIGINT) raise `Interrupted` in the main thread; the previous handlers
    come back on the way out (nothing changes when called from another thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def signal_of(exc: BaseException) -> int:
    return exc.signum if isinstance(exc, Interrupted) else int(signal.SIGINT)


_terminating: list[int] = []  # the signal a pool worker was told to stop with


_in_point: list[bool] = []  # non-empty while a pool worker runs a point


@contextlib.contextmanager
def running_point() -> Iterator[None]:
    """Around a point in a pool worker: SIGTERM unwinds it (its partial folder is removed), then the
    process exits instead of waiting for its next point. Outside a point SIGTERM exits at once."""
    _in_point.append(True)
    try:
        yield
    finally:
        _in_point.clear()
        if _terminating:
            os._exit(128 + _terminating[0])


def _exit_after_unwinding(signum: int, frame: FrameType | None) -> None:
    if not _in_point:  # starting up or waiting for a point: nothing to unwind
        os._exit(128 + signum)
    _terminating.append(signum)
    backstop = threading.Timer(EXIT_GRACE_S, os._exit, (128 + signum,))  # in case unwinding hangs
    backstop.daemon = True
    backstop.start()
    signal.signal(signum, signal.SIG_IGN)
    raise SystemExit(128 + signum)


def _watch_main(main_pid: int, first_parent: int) -> None:
    while True:
        time.sleep(WATCHDOG_INTERVAL_S)
        # the main process is gone, or the forkserver between us (it exits with the main process)
        if not pid_alive(main_pid) or os.getppid() != first_parent:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def init_pool_worker(main_pid: int) -> None:
    """Initializer of a sweep's pool processes (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_after_unwinding)
    threading.Thread(target=_watch_main, args=(main_pid, os.getppid()), daemon=True, name="watch-main").start()
