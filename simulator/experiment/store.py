"""A sweep's folder: one run folder per point keyed by its config hash, plus the sweep's own files.

```
<sweep dir>/sweep.json              the expanded sweep (experiment tag, axes, number of points)
<sweep dir>/runs/<name>-<hash>/     run.json, timeseries.parquet, ... (written atomically by the runner)
<sweep dir>/runs/<name>-<hash>/error.json   only when the point raised: its error and traceback
<sweep dir>/summary.parquet, summary.csv
```

A point is done when its run.json exists with status completed or crashed (a crash *is* a result,
e.g. local mode out of memory) and was written by this version of the code (its code digest); a
point with only error.json, or run by other code, is run again.
"""

import json
import logging
import os
from pathlib import Path
from typing import Any

from simulator.code_digest import simulator_code_digest
from simulator.experiment.sweep import SweepPoint
from simulator.paths import results_dir

DONE_STATUSES = ("completed", "crashed")
log = logging.getLogger(__name__)


def default_sweep_dir(sweep_name: str) -> Path:
    """results/runs/sweeps/<name>/ (under results/runs/, which git ignores)."""
    return results_dir() / "runs" / "sweeps" / sweep_name


def write_json_atomically(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")
    os.replace(tmp, path)


def read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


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
        return True

    def write_description(self, description: dict[str, Any]) -> None:
        write_json_atomically(self.root / "sweep.json", description)
