"""Run one scenario and write its folder: `run_scenario(scenario) -> RunResult`."""

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simulator.experiment.columns import run_columns
from simulator.experiment.metrics import run_metrics
from simulator.experiment.run_folder import now_utc, run_record, write_atomically, write_json, write_tables
from simulator.experiment.scenario import Scenario, SourceKind, config_hash, resolved_config, run_folder_name
from simulator.output_paths import Replace
from simulator.paths import results_dir
from simulator.system.cost_model import calibration_identity
from simulator.system.link_only import Progress, cyclic_gc_paused, run_link_only
from simulator.system.outcome import SimOutcome

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    run_dir: Path
    status: str
    failure_cause: str | None
    metrics: dict[str, Any]
    record: dict[str, Any]
    outcome: SimOutcome


def run_calibration(scenario: Scenario) -> dict[str, str] | None:
    """The calibration a SLAM run is timed with (None: link-only, or `timing: measured`)."""
    if scenario.source is SourceKind.SYNTHETIC or scenario.timing.measured:
        return None
    return calibration_identity(scenario.timing.model)


def default_run_dir(scenario: Scenario) -> Path:
    return results_dir() / "runs" / run_folder_name(scenario)


def simulate(
    scenario: Scenario, base_dir: Path | None = None, work_dir: Path | None = None, progress: Progress | None = None
) -> SimOutcome:
    """Run the simulation only (no files): the link-only or the full SLAM system, on the same spec.
    `progress(now_s, horizon_s)` is called as simulated time passes (link-only runs)."""
    if scenario.source is SourceKind.SYNTHETIC:
        return run_link_only(scenario, base_dir=base_dir, work_dir=work_dir, progress=progress)
    from simulator.system.slam_run import run_slam_system  # here: it imports OpenCV and GTSAM

    return run_slam_system(scenario, base_dir=base_dir, work_dir=work_dir)


def run_scenario(
    scenario: Scenario,
    out_dir: Path | None = None,
    base_dir: Path | None = None,
    *,
    replace: Replace = Replace.NOTHING,
    progress: Progress | None = None,
) -> RunResult:
    """Simulate `scenario` and write run.json, timeseries.parquet and messages.parquet into `out_dir`.

    `out_dir` must be missing, an empty folder, or what `replace` allows (`simulator.output_paths`);
    the default folder, results/runs/<name>-<hash>, may hold an earlier run of the same config, which
    is replaced."""
    if out_dir is None:
        out_dir, replace = default_run_dir(scenario), Replace.RUN_FOLDER
    out_dir = Path(out_dir)
    started_at = now_utc()
    wall_start = time.perf_counter()
    outcome: SimOutcome | None = None
    result: dict[str, Any] = {}

    def fill(folder: Path) -> None:
        nonlocal outcome
        outcome = simulate(scenario, base_dir, work_dir=folder, progress=progress)
        with cyclic_gc_paused():  # millions of live records: a collection would walk them all, for nothing
            columns = run_columns(outcome)
            metrics = run_metrics(outcome, columns)
            write_tables(folder, outcome, scenario.output.write_messages, columns)
        record = run_record(
            scenario_name=scenario.name,
            seed=scenario.seed,
            config_hash=config_hash(scenario),
            config=resolved_config(scenario),
            status=outcome.status,
            failure_cause=outcome.failure_cause,
            wall_time_s=time.perf_counter() - wall_start,
            metrics=metrics,
            started_at=started_at,
            calibration=run_calibration(scenario),
        )
        write_json(folder / "run.json", record)
        result.update(record=record, metrics=metrics)

    write_atomically(out_dir, fill, replace=replace)
    assert outcome is not None  # set by fill
    log.info("run %s written to %s", scenario.name, out_dir)
    return RunResult(
        run_dir=out_dir,
        status=outcome.status,
        failure_cause=outcome.failure_cause,
        metrics=result["metrics"],
        record=result["record"],
        outcome=outcome,
    )
