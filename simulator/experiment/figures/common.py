"""What every figure module shares: the sweeps found under a results folder, series of one metric
against the sweep's first axis, "n/a" panels, and saving with the Agg canvas (no GUI, no pyplot state)."""

import json
import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from simulator.system.outcome import RunStatus

log = logging.getLogger(__name__)

LINK_ONLY_NOTE = "n/a (link-only)"
DONE = (RunStatus.COMPLETED, RunStatus.CRASHED)


@dataclass(frozen=True)
class FigureRef:
    """One produced file (figure or table) and its one-line caption for results/README.md."""

    key: str  # e.g. "fig8"
    path: Path
    caption: str
    kind: str = "figure"  # figure | table


@dataclass
class SweepData:
    name: str
    experiment: str
    root: Path
    axes: list[dict[str, Any]]
    summary: pd.DataFrame

    @property
    def x(self) -> str:
        """The summary column of the first axis (the figures' x axis)."""
        return str(self.axes[0]["name"]) if self.axes else "point"

    @property
    def link_only(self) -> bool:
        return "source" in self.summary and bool((self.summary["source"] == "synthetic").all())

    @property
    def done(self) -> pd.DataFrame:
        return self.summary[self.summary["status"].isin(DONE)]

    def label(self) -> str:
        return f"{self.name} (link-only)" if self.link_only else self.name

    def run_dir(self, row: pd.Series) -> Path:
        return self.root / str(row["run_dir"])

    def record(self, row: pd.Series) -> dict[str, Any]:
        try:
            data = json.loads((self.run_dir(row) / "run.json").read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return {}
        return data if isinstance(data, dict) else {}


@dataclass
class Notes:
    """What could not be drawn, and why; listed in results/README.md."""

    items: list[str] = field(default_factory=list)

    def add(self, text: str) -> None:
        log.info("figures: %s", text)
        self.items.append(text)


def find_sweeps(results_dir: Path) -> list[SweepData]:
    """Every sweep folder under `results_dir` (sweep.json + summary.parquet), sorted by name."""
    found = []
    for description in sorted(Path(results_dir).rglob("sweep.json")):
        root = description.parent
        if not (root / "summary.parquet").exists():
            continue
        try:
            meta = json.loads(description.read_text())
        except json.JSONDecodeError:
            log.warning("skipping %s: not JSON", description)
            continue
        summary = pd.read_parquet(root / "summary.parquet")
        found.append(SweepData(str(meta.get("name", root.name)), str(meta.get("experiment", "other")), root,
                               list(meta.get("axes", [])), summary))
    return sorted(found, key=lambda s: (s.name, str(s.root)))


def of_experiment(sweeps: Iterable[SweepData], *experiments: str) -> list[SweepData]:
    return [s for s in sweeps if s.experiment in experiments]


def has_values(sweep: SweepData, column: str) -> bool:
    return column in sweep.summary and bool(sweep.done[column].notna().any())


def series(sweep: SweepData, column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, mean, std) of `column` over the repeats of each x value, in the sweep's axis order."""
    frame = sweep.done
    if column not in frame or sweep.x not in frame:
        return np.array([]), np.array([]), np.array([])
    frame = frame[[sweep.x, column]].dropna()
    order = list(dict.fromkeys(sweep.summary[sweep.x].tolist()))
    xs, means, stds = [], [], []
    for value in order:
        values = frame.loc[frame[sweep.x] == value, column].astype(float)
        if values.empty:
            continue
        xs.append(value)
        means.append(values.mean())
        stds.append(values.std(ddof=0) if len(values) > 1 else 0.0)
    return np.asarray(xs), np.asarray(means), np.asarray(stds)


def plot_series(
    ax: Axes, sweeps: list[SweepData], column: str, ylabel: str, *, scale: float = 1.0, suffix: str = ""
) -> bool:
    """One line per sweep of `column` against its first axis; False (and nothing drawn) when no sweep
    has values."""
    drawn = False
    for sweep in sweeps:
        x, mean, std = series(sweep, column)
        if x.size == 0:
            continue
        numeric = all(isinstance(v, int | float | np.number) for v in x)
        positions = x.astype(float) if numeric else np.arange(x.size, dtype=float)
        ax.errorbar(positions, mean * scale, yerr=(std * scale) if std.any() else None, marker="o", ms=4,
                    capsize=3, label=sweep.label() + suffix)
        if not numeric:
            ax.set_xticks(positions, [str(v) for v in x])
        drawn = True
    if drawn and len(sweeps) > 1:
        ax.legend(fontsize=7)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return drawn


def na_panel(ax: Axes, title: str, note: str = LINK_ONLY_NOTE) -> None:
    ax.set_title(title)
    ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes, fontsize=12, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def no_rows(rows: pd.DataFrame, notes: Notes, note: str) -> bool:
    """True (and the note taken) when a figure has no rows to draw."""
    if rows.empty:
        notes.add(note)
    return rows.empty


def label_axes(ax: Axes, xlabel: str, ylabel: str, legend_size: float = 7) -> None:
    """Axis labels, a light grid and the legend: every line panel's finish."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=legend_size)


def new_figure(rows: int, cols: int, width: float = 5.0, height: float = 3.6) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width * cols, height * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    return path


def fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)
