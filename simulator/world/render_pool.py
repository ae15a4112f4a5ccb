"""Render agents' jobs in parallel processes (one pybullet DIRECT client each) under a progress bar.

Processes are spawned, not forked: the parent may hold OpenCV and rich threads, and a forked child
would inherit their locks. Progress comes back through a queue, a report every few frames.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import os
import queue
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn


class Job(Protocol):
    """What the pool needs of a job: its progress row and its size."""

    @property
    def label(self) -> str: ...

    @property
    def n_frames(self) -> int: ...


RenderFn = Callable[[Any, Callable[[int], None] | None], int]  # (job, report(frames_done)) -> frames

_progress_queue: Any = None


PROGRESS_EVERY = 10  # frames between progress reports from a renderer process


def _init_worker(progress_queue: Any) -> None:
    global _progress_queue
    _progress_queue = progress_queue


def _report(index: int, done: int) -> None:
    _progress_queue.put((index, done))


def _worker(render: RenderFn, index: int, job: Any) -> int:
    return render(job, functools.partial(_report, index))


def worker_count(n_jobs: int, processes: int | None) -> int:
    """Processes to use: `processes` (default one per CPU), at most one per job, and 1 inside a
    daemonic process (which may not start children)."""
    if mp.current_process().daemon:
        return 1
    return max(1, min(processes or os.cpu_count() or 1, n_jobs))


def render_in_processes(jobs: Sequence[Job], render: RenderFn, progress: bool, processes: int | None) -> None:
    """Run `render(job, report)` for every job, up to `worker_count` at once; `report(done)` moves the
    job's progress row (jobs with the same label share a row). With one process the jobs run here,
    one after the other. A job's exception is re-raised in the caller.
    """
    n_proc = worker_count(len(jobs), processes)
    done = [0] * len(jobs)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        disable=not progress,
    ) as bar:
        totals: dict[str, int] = {}
        for j in jobs:
            totals[j.label] = totals.get(j.label, 0) + j.n_frames
        rows = {label: bar.add_task(label, total=total) for label, total in totals.items()}

        def update(index: int, frames_done: int) -> None:
            done[index] = frames_done
            label = jobs[index].label
            completed = sum(d for d, j in zip(done, jobs, strict=True) if j.label == label)
            bar.update(rows[label], completed=completed)

        if n_proc == 1:
            for i, job in enumerate(jobs):
                render(job, functools.partial(update, i))
            return
        ctx = mp.get_context("spawn")
        progress_queue = ctx.Queue()
        with ProcessPoolExecutor(n_proc, mp_context=ctx, initializer=_init_worker, initargs=(progress_queue,)) as pool:
            pending: set[Future[int]] = {pool.submit(_worker, render, i, job) for i, job in enumerate(jobs)}
            while pending:
                finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(progress_queue, update)
                for fut in finished:
                    fut.result()
            _drain(progress_queue, update)


def _drain(progress_queue: Any, update: Callable[[int, int], None]) -> None:
    while True:
        try:
            index, frames_done = progress_queue.get_nowait()
        except queue.Empty:
            return
        update(index, frames_done)
