"""The paper's network conditions on real TCP (`link.transport: tcp`) beside its message-level drop
node, and TCP's loss-limited goodput against the Mathis trend (with ns-3's points when the
validation table is in the results)."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.ticker import NullFormatter, ScalarFormatter

from simulator.experiment.figures.common import (
    FigureRef,
    Notes,
    SweepData,
    na_panel,
    new_figure,
    of_experiment,
    plot_series,
    save,
)

MSS_BYTES = 1448  # MTU 1500 - IPv4 20 - TCP 20 - timestamps 12
NS3_TABLE = Path("tcp_validation") / "ns3_comparison.csv"

# (message-level experiment, TCP experiment, x label, column title)
CONDITIONS = (
    ("delay", "tcp_delay", "fixed uplink delay [ms]", "delay (Fig. 9 left)"),
    ("jitter", "tcp_jitter", "jitter J of 300 +/- J ms", "jitter (Fig. 9 right)"),
    ("loss", "tcp_loss", "random loss p [%]", "loss (Fig. 10)"),
)
ROWS = (
    ("cloud_input_kf_ratio", "cloud / input keyframes by the end"),
    ("upload_latency_p50_s", "median upload-to-ACK latency [s]"),
    ("q_max", "max Q_t [keyframes]"),
)


def _link_only_first(sweeps: list[SweepData]) -> list[SweepData]:
    """The link-only sweeps of an experiment (same workload as the TCP ones), else all of them."""
    link_only = [s for s in sweeps if s.link_only]
    return link_only or sweeps


def _relabel(sweeps: list[SweepData], suffix: str) -> list[SweepData]:
    return [SweepData(f"{s.name} {suffix}", s.experiment, s.root, s.axes, s.summary) for s in sweeps]


def figure_tcp_conditions(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    if not any(of_experiment(sweeps, tcp) for _, tcp, _, _ in CONDITIONS):
        notes.add("TCP conditions figure: no tcp_delay / tcp_jitter / tcp_loss sweep results")
        return []
    fig, axes = new_figure(len(ROWS), len(CONDITIONS))
    for col, (message, tcp, xlabel, title) in enumerate(CONDITIONS):
        pair = _relabel(_link_only_first(of_experiment(sweeps, message)), "(message)") + _relabel(
            of_experiment(sweeps, tcp), "(tcp)"
        )
        for row, (metric, ylabel) in enumerate(ROWS):
            ax = axes[row, col]
            if not plot_series(ax, pair, metric, ylabel):
                na_panel(ax, title, f"no {message} / {tcp} results")
                continue
            ax.set_xlabel(xlabel)
            ax.set_title(title, fontsize=10)
            if metric == "cloud_input_kf_ratio":
                ax.set_ylim(-0.03, 1.05)
            if metric == "upload_latency_p50_s":
                ax.set_yscale("log")
            ax.legend(fontsize=7)
    fig.suptitle("The paper's conditions on real TCP: message-level drop node vs keyframes over TCP (CUBIC)")
    caption = ("TCP conditions: cloud/input keyframe ratio, median upload latency and max Q_t under the paper's "
               "delay, jitter and loss, with the paper's message-level drop node (loss of whole keyframes, "
               "app-level resend) beside link.transport tcp (packet loss recovered by TCP)")
    return [FigureRef("tcp_conditions", save(fig, out / "tcp_conditions.png"), caption)]


def mathis_mbps(rtt_s: float, loss: float) -> float:
    return MSS_BYTES * 8 / rtt_s * math.sqrt(1.5) / math.sqrt(loss) / 1e6


def _sweep_points(sweep: SweepData) -> pd.DataFrame:
    done = sweep.done
    rows = []
    for _, row in done.iterrows():
        config = sweep.record(row).get("config", {})
        link = config.get("link", {})
        rtt = (float(link.get("uplink", {}).get("delay_ms", 0)) + float(link.get("downlink", {}).get("delay_ms", 0)))
        loss = float(link.get("uplink", {}).get("loss", {}).get("rate", 0.0))
        if loss <= 0 or rtt <= 0 or pd.isna(row.get("offered_load_mbps")):
            continue
        rows.append({"rtt_s": rtt / 1000.0, "loss": loss,
                     "goodput_mbps": float(row["offered_load_mbps"]) * float(row["cloud_input_kf_ratio"])})
    return pd.DataFrame(rows)


def _plot_trend(ax: Axes, points: pd.DataFrame, label: str, marker: str) -> None:
    x = [mathis_mbps(r, p) for r, p in zip(points.rtt_s, points.loss, strict=True)]
    ax.scatter(x, points.goodput_mbps, marker=marker, s=28, label=label, alpha=0.8)


def figure_tcp_mathis(sweeps: list[SweepData], out: Path, notes: Notes, results_root: Path) -> list[FigureRef]:
    chosen = of_experiment(sweeps, "tcp_mathis")
    table = results_root / NS3_TABLE
    if not chosen and not table.exists():
        notes.add("Mathis figure: no tcp_mathis sweep results and no ns-3 validation table")
        return []
    fig, axes = new_figure(1, 2, width=6.0, height=4.6)
    ax, ax_ratio = axes[0, 0], axes[0, 1]
    every: list[float] = []
    for sweep in chosen:
        points = _sweep_points(sweep)
        if not points.empty:
            _plot_trend(ax, points, f"{sweep.name} (slamsim TCP)", "o")
            predicted = np.array([mathis_mbps(r, p) for r, p in zip(points.rtt_s, points.loss, strict=True)])
            every += predicted.tolist() + points.goodput_mbps.tolist()
            for rtt_s in sorted(points.rtt_s.unique()):
                order = points[points.rtt_s == rtt_s].sort_values("loss")
                constant = order.goodput_mbps * 1e6 * order.rtt_s * np.sqrt(order.loss) / (MSS_BYTES * 8)
                ax_ratio.plot(order.loss * 100, constant, marker="o", label=f"RTT {float(rtt_s) * 1000:.0f} ms")
    if table.exists():
        ns3 = pd.read_csv(table)
        lossy = ns3[(ns3.loss > 0) & (ns3.delay_ms >= 100)]
        rtt = (lossy.delay_ms + 0.06) / 1000.0
        for who, column, marker in (
            ("ns-3 3.44", "ns3_goodput_mbps", "s"), ("slamsim, ns-3's grid", "model_goodput_mbps", "x")
        ):
            points = pd.DataFrame({"rtt_s": rtt, "loss": lossy.loss, "goodput_mbps": lossy[column]})
            _plot_trend(ax, points, f"{who} (keyframe workload)", marker)
            every += points.goodput_mbps.tolist()
    if every:
        lo, hi = max(min(every) / 2, 1e-3), max(every) * 2
        line = np.geomspace(lo, hi, 50)
        ax.plot(line, line, color="0.3", lw=1, label="Mathis: MSS sqrt(3/2) / (RTT sqrt(p))")
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel("Mathis prediction [Mbit/s]")
    ax.set_ylabel("goodput by 60 s [Mbit/s]")
    ax.set_title("goodput vs MSS / (RTT sqrt(p))")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3, which="both")
    ax_ratio.axhline(math.sqrt(1.5), color="0.3", lw=1, label="Mathis constant sqrt(3/2)")
    ax_ratio.set_xscale("log")
    ax_ratio.xaxis.set_major_formatter(ScalarFormatter())
    ax_ratio.xaxis.set_minor_formatter(NullFormatter())
    ax_ratio.set_xlabel("packet loss p [%]")
    ax_ratio.set_ylabel("goodput x RTT sqrt(p) / MSS")
    ax_ratio.set_title("the constant C of goodput = C MSS / (RTT sqrt(p))")
    ax_ratio.legend(fontsize=7)
    ax_ratio.grid(True, alpha=0.3)
    fig.suptitle("TCP's loss-limited goodput across delay and loss (Mathis trend)")
    caption = ("TCP Mathis trend: goodput against MSS sqrt(3/2) / (RTT sqrt(p)) for slamsim's TCP (tcp_mathis sweep; "
               "ns-3 3.44 and slamsim on ns-3's keyframe grid when results/tcp_validation/ns3_comparison.csv exists)")
    return [FigureRef("tcp_mathis", save(fig, out / "tcp_mathis.png"), caption)]
