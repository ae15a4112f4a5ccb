"""A sweep's folder: one run folder per point keyed by its config hash, plus the sweep's own files.

```
<sweep dir>/sweep.json              the expanded sweep (experiment tag, axes, number of points)
<sweep dir>/runs/<name>-<hash>/     run.json, timeseries.parquet, ... (written atomically by the runner)
<sweep dir>/runs/<name>-<hash>/error.json   only when the point raised: its error and traceback
<sweep dir>/summary.parquet, summary.csv
<sweep dir>/sweep.lock              held while a sweep writes here (one sweep per folder at a time)
```

A point is done when its run.json exists with status completed or crashed (a crash *is* a result,
e.g. local mode out of memory), was written by this version of the code (its code digest) and, for a
SLAM run, timed by the same calibration (its digest: a re-calibrated file is a new reuse key); a
point with only error.json, or run by other code or another calibration, is run again.
"""

import contextlib
import fcntl
import json
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from simulator.code_digest import simulator_code_digest
from simulator.errors import SlamsimError
from simulator.experiment.sweep import SweepPoint
from simulator.output_paths import SWEEP_LOCK_FILE
from simulator.partial_folders import remove_stale_files, remove_stale_partials, temporary_sibling
from simulator.paths import results_dir
from simulator.system.cost_model import calibration_identity
from simulator.system.outcome import RunStatus

DONE_STATUSES = (RunStatus.COMPLETED, RunStatus.CRASHED)
log = logging.getLogger(__name__)


def default_sweep_dir(sweep_name: str) -> Path:
    """results/runs/sweeps/<name>/ (under results/runs/, which git ignores)."""
    return results_dir() / "runs" / "sweeps" / sweep_name


def write_json_atomically(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(path, "tmp")
    try:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def point_calibration(point: SweepPoint) -> dict[str, str] | None:
    """The calibration the point's run would use now (file and digest of its constants)."""
    timing = point.raw.get("timing")
    if point.source == "synthetic" or timing == "measured" or (isinstance(timing, dict) and timing.get("measured")):
        return None
    model = timing.get("model") if isinstance(timing, dict) else None
    try:
        return calibration_identity(Path(model) if model else None)
    except (OSError, SlamsimError):
        return None  # the run itself will report it


class SweepStore:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.runs = self.root / "runs"

    def run_dir(self, point: SweepPoint) -> Path:
        return self.runs / point.folder_name

    def record(self, point: SweepPoint) -> dict[str, Any] | None:
        return read_json(self.run_dir(point) / "run.json")

    def error(self, point: SweepPoint) -> dict[str, Any] | None:
        return read_json(self.run_dir(point) / "error.json")

    def is_done(self, point: SweepPoint) -> bool:
        record = self.record(point)
        if record is None or record.get("status") not in DONE_STATUSES:
            return False
        if record.get("code_digest") != simulator_code_digest():
            log.info("%s was run by other code (%s): running it again", point.folder_name, record.get("code_digest"))
            return False
        used = record.get("calibration")
        if used is not None and used != point_calibration(point):
            log.info("%s was timed by another calibration (%s): running it again", point.folder_name, used)
            return False
        return True

    def remove_leftovers(self) -> None:
        """What a sweep killed with -9 left: partial point folders and temporary files (SIGINT and
        SIGTERM remove their own)."""
        remove_stale_partials(self.runs)
        remove_stale_files(self.root, ("sweep.json", "summary.parquet", "summary.csv"))

    def write_description(self, description: dict[str, Any]) -> None:
        write_json_atomically(self.root / "sweep.json", description)

    @contextlib.contextmanager
    def exclusive(self) -> Iterator[None]:
        """Hold the sweep folder's lock (`sweep.lock`, flock): a second sweep into the same folder
        is refused with one line instead of racing the first for the same point folders."""
        path = self.root / SWEEP_LOCK_FILE
        try:
            handle = path.open("a+")
        except IsADirectoryError:
            raise SlamsimError(f"{path} is a folder; a sweep needs that name for its lock file") from None
        with handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                holder = handle.read().strip() or "?"
                raise SlamsimError(
                    f"{self.root}: another sweep (pid {holder}) is writing into this folder; wait for it or give "
                    "another --out"
                ) from None
            handle.seek(0)
            handle.truncate()
            handle.write(f"{os.getpid()}\n")
            handle.flush()
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)
