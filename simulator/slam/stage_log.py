"""Work counts and CPU time of each stage of a piece of SLAM work, for the compute-time cost model.

A stage (BoW query, loop verification, an iSAM2 step, ...) is timed with the calling thread's CPU
time (`time.thread_time`): other processes on a loaded machine do not enter it, only what this
thread executed. Each stage also reports the counts that drive its cost (`calls` always), and the
cost model prices every stage from its own counts: one linear fit per stage.

A stage may run several times for one keyframe (two iSAM2 steps); its counts and seconds add up.
"""

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from enum import StrEnum


class Stage(StrEnum):
    """The backend's stages (the frontend's `tracking` and the packet's `encode`/`decode` are priced too)."""

    INSERT = "insert"  # BoW transform of the descriptors, depth scan, database insert
    LOOP_QUERY = "loop_query"  # candidate mask over the database, inverted-index scoring
    LOOP_VERIFY = "loop_verify"  # descriptor matching, PnP RANSAC and refinement per candidate
    GRAPH_BOOKKEEPING = "graph_bookkeeping"  # odometry link search, loop factors, anchoring
    COVISIBILITY = "covisibility"  # registering the keyframe against its covisible predecessors
    GRAPH_UPDATE = "graph_update"  # one iSAM2 step with the new factors
    BATCH_OPTIMIZATION = "batch_optimization"  # Levenberg-Marquardt over the whole graph, iSAM2 restart
    BATCH_GNC = "batch_gnc"  # graduated non-convexity batch (its iteration count is not exposed)
    GRID_UPDATE = "grid_update"  # ray-casting one keyframe's scan into its agent's grid
    MAP_REBUILD = "map_rebuild"  # after a loop: which agents moved, and their grids rebuilt


Clock = Callable[[], float]


@dataclass
class StageRun:
    """What one stage did for one piece of work: counts (always `calls`) and CPU seconds."""

    work: dict[str, int] = field(default_factory=dict)
    cpu_s: float = 0.0

    def add(self, **counts: int) -> None:
        for key, value in counts.items():
            self.work[key] = self.work.get(key, 0) + int(value)


class StageLog:
    """Stages of one keyframe's processing: `with log.stage(Stage.GRID_UPDATE) as run: run.add(cells=n)`."""

    def __init__(self, clock: Clock = time.thread_time) -> None:
        self.clock = clock
        self.runs: dict[str, StageRun] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[StageRun]:
        run = self.runs.setdefault(str(name), StageRun())
        run.add(calls=1)
        started = self.clock()
        try:
            yield run
        finally:
            run.cpu_s += self.clock() - started

    def counts(self, name: str) -> dict[str, int]:
        run = self.runs.get(str(name))
        return dict(run.work) if run is not None else {}

    @property
    def cpu_s(self) -> float:
        return sum(r.cpu_s for r in self.runs.values())
