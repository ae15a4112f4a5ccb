"""Compute as a cause: tracking time, frames skipped, and edge and cloud APE against the edge's speed
(relative to the calibration host), local single-device vs cloud-edge, for 1 and 2 edge cores, from
the `edge_speed` sweeps; and the speed below which local mode stops keeping up with its camera."""

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from simulator.experiment.figures import common
from simulator.experiment.figures.common import FigureRef, Notes, SweepData, new_figure, of_experiment, save

PANELS = (
    ("tracking_time_median_s", "median tracking time [ms]", 1e3),
    ("skipped_share", "frames skipped [%]", 100.0),
    ("ape_rmse_edge_m", "edge APE RMSE [m]", 1.0),
    ("ape_rmse_cloud_m", "backend APE RMSE [m]", 1.0),
)
STYLE = {"local": "-", "cloud_edge": "--"}


def speed_rows(sweeps: list[SweepData]) -> pd.DataFrame:
    """One row per point: speed, cores, mode and the panels' values (failed edges have no APE)."""
    frames = []
    for sweep in of_experiment(sweeps, "edge_speed"):
        done = sweep.done
        needed = {"speed", "cores", "mode", "frames_processed", "frames_skipped"}
        if done.empty or not needed <= set(done.columns):
            continue
        part = done.copy()
        total = part["frames_processed"] + part["frames_skipped"]
        part["skipped_share"] = part["frames_skipped"] / total.where(total > 0)
        frames.append(part)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def keeps_up_down_to(rows: pd.DataFrame, mode: str, cores: int) -> float | None:
    """The slowest edge speed at which this mode skipped no frame, above every speed that skipped."""
    part = rows[(rows["mode"] == mode) & (rows["cores"] == cores)].sort_values("speed", ascending=False)
    slowest = None
    for _, row in part.iterrows():
        if row["frames_skipped"] > 0:
            break
        slowest = float(row["speed"])
    return slowest


def _panel(ax: Axes, rows: pd.DataFrame, column: str, ylabel: str, scale: float) -> None:
    for (mode, cores), part in rows.groupby(["mode", "cores"], sort=True):
        part = part.sort_values("speed")
        ax.plot(part["speed"], part[column].astype(float) * scale, STYLE.get(str(mode), ":"), marker="o", ms=4,
                label=f"{mode}, {cores} core{'s' if cores != 1 else ''}")
        if "edge_status" in part and column.startswith("ape"):
            failed = part[part["edge_status"] == "failed"]
            if not failed.empty:
                ax.plot(failed["speed"], np.zeros(len(failed)), "x", color="tab:red", ms=8,
                        label=f"{mode}, {cores}: edge failed")
    common.label_axes(ax, "edge speed (x the calibration host)", ylabel)


def edge_speed_figure(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    rows = speed_rows(sweeps)
    if common.no_rows(rows, notes, "Edge speed figure: no edge_speed sweep results"):
        return []
    fig, axes = new_figure(2, 2, width=6.0)
    for ax, (column, ylabel, scale) in zip(axes.ravel(), PANELS, strict=True):
        if column in rows:
            _panel(ax, rows, column, ylabel, scale)
    knees = []
    for cores in sorted(rows["cores"].unique()):
        speed = keeps_up_down_to(rows, "local", int(cores))
        knees.append(f"local, {int(cores)} core(s): keeps up down to speed {speed if speed is not None else '-'}")
    fig.suptitle("Edge speed: " + "; ".join(knees), fontsize=9)
    path = save(fig, out / "edge_speed.png")
    return [FigureRef("edge_speed", path, "Tracking time, frames skipped, edge and backend APE against edge speed, "
                      "local vs cloud-edge, 1 and 2 edge cores (" + "; ".join(knees) + ")")]
