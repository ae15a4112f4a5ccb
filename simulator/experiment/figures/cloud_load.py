"""The cloud under the load of many agents (paper section 4.4's aggregation pressure), from the
`agents_load` sweeps: insert->ACK latency, the backend's backlog, keyframes through the backend per
second against the rate they arrive, loop-detection delay and the edges' Q_t, against the number of
agents, one line per cloud configuration (cores, ACK order); and where the backend saturates."""

from pathlib import Path

import pandas as pd
from matplotlib.axes import Axes

from simulator.experiment.figures import common
from simulator.experiment.figures.common import FigureRef, Notes, SweepData, new_figure, of_experiment, save

SATURATED = 0.9  # the backend keeps up while it gets through 90 % of what arrives


def load_rows(sweeps: list[SweepData]) -> pd.DataFrame:
    frames = [s.done for s in of_experiment(sweeps, "agents_load") if not s.done.empty and "agents" in s.done]
    if not frames:
        return pd.DataFrame()
    rows = pd.concat(frames, ignore_index=True)
    if "cores" not in rows:
        rows["cores"] = "-"
    if "ack_order" not in rows:
        rows["ack_order"] = "after_insert"
    rows["ack_order"] = rows["ack_order"].fillna("after_insert")
    return rows


def saturation_agents(rows: pd.DataFrame) -> dict[str, int | None]:
    """Per configuration, the fewest agents at which the backend got through less than 90 % of the
    keyframes that arrived (processed per second / inserted per second)."""
    out: dict[str, int | None] = {}
    for label, part in _configurations(rows):
        ratio = part["cloud_processed_per_s"] / part["cloud_inserted_per_s"]
        over = part.loc[ratio < SATURATED, "agents"]
        out[label] = int(over.min()) if not over.empty else None
    return out


def _configurations(rows: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    groups = []
    for (cores, order), part in rows.groupby(["cores", "ack_order"], sort=True):
        groups.append((f"{cores} cores, ACK {order}", part.sort_values("agents")))
    return groups


def _panel(ax: Axes, rows: pd.DataFrame, columns: list[tuple[str, str]], ylabel: str, log_y: bool = False) -> None:
    for label, part in _configurations(rows):
        for column, style in columns:
            if column in part:
                ax.plot(part["agents"], part[column].astype(float), style, marker="o", ms=4,
                        label=f"{label}: {column}" if len(columns) > 1 else label)
    ax.set_xscale("log", base=2)
    if log_y:
        ax.set_yscale("log")
    common.label_axes(ax, "SLAM agents", ylabel, legend_size=6)


def agents_load_figure(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    rows = load_rows(sweeps)
    if common.no_rows(rows, notes, "Cloud under load: no agents_load sweep results"):
        return []
    fig, axes = new_figure(2, 3, width=5.0)
    _panel(axes[0, 0], rows, [("cloud_ack_latency_p50_s", "-"), ("cloud_ack_latency_p99_s", "--")],
           "insert->ACK latency [s]", log_y=True)
    _panel(axes[0, 1], rows, [("cloud_backlog_max", "-"), ("cloud_backlog_mean", "--")], "backend backlog [keyframes]")
    _panel(axes[0, 2], rows, [("cloud_inserted_per_s", "--"), ("cloud_processed_per_s", "-")], "keyframes / s")
    _panel(axes[1, 0], rows, [("loop_detection_delay_p50_s", "-"), ("loop_detection_delay_p99_s", "--")],
           "loop-detection delay [s]", log_y=True)
    _panel(axes[1, 1], rows, [("q_p99", "-"), ("q_max", "--")], "Q_t at the edges [keyframes]")
    _panel(axes[1, 2], rows, [("retransmissions", "-")], "retransmissions")
    knees = saturation_agents(rows)
    text = "; ".join(f"{k}: saturates at {v if v is not None else '> max'} agents" for k, v in knees.items())
    fig.suptitle(f"Cloud under load ({text})", fontsize=9)
    path = save(fig, out / "agents_load.png")
    return [FigureRef("agents_load", path, f"The cloud under the load of many agents: ACK latency, backlog, "
                      f"throughput, loop-detection delay, Q_t against agents ({text})")]
