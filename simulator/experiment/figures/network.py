"""Paper Fig. 8-11: cloud APE RMSE and cloud/input keyframe ratio against bandwidth, delay, jitter,
loss and outage, with the paper's numbers drawn where it gives them (Fig. 8)."""

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes

from simulator.experiment.figures.common import (
    FigureRef,
    Notes,
    SweepData,
    has_values,
    na_panel,
    new_figure,
    of_experiment,
    plot_series,
    save,
    series,
)

PAPER_APE_RANGE_M = (0.021, 0.026)  # Fig. 8: cloud APE RMSE from 100 down to 20 Mbit/s
PAPER_APE_RANGE_BANDWIDTH = (20.0, 100.0)
PAPER_KNEE_MBPS = 15.0  # Fig. 8: below this the cloud/input ratio drops


def plot_ape(ax: Axes, sweeps: list[SweepData], xlabel: str, title: str) -> bool:
    with_ape = [s for s in sweeps if has_values(s, "ape_rmse_cloud_m")]
    if not with_ape:
        na_panel(ax, title)
        return False
    plot_series(ax, with_ape, "ape_rmse_cloud_m", "cloud APE RMSE [m]")
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    return True


def plot_ratio(ax: Axes, sweeps: list[SweepData], xlabel: str, title: str) -> bool:
    drawn = plot_series(ax, sweeps, "cloud_input_kf_ratio", "cloud / input keyframes")
    ax.set_ylim(-0.03, 1.05)
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    return drawn


def our_knee_mbps(sweep: SweepData, threshold: float = 0.95) -> float | None:
    """The highest bandwidth at which the cloud/input ratio falls below `threshold`."""
    x, ratio, _ = series(sweep, "cloud_input_kf_ratio")
    below = [float(b) for b, r in zip(x, ratio, strict=True) if r < threshold]
    return max(below) if below else None


def plot_bandwidth_ape(ax: Axes, sweeps: list[SweepData]) -> None:
    if plot_ape(ax, sweeps, "uplink bandwidth [Mbit/s]", "(a) cloud APE RMSE"):
        ax.fill_between(PAPER_APE_RANGE_BANDWIDTH, *PAPER_APE_RANGE_M, color="tab:gray", alpha=0.25,
                        label="paper: 0.021-0.026 m (20-100 Mbit/s)")
        ax.set_xscale("log")
        ax.invert_xaxis()
        ax.legend(fontsize=8)


def plot_bandwidth_ratio(ax: Axes, sweeps: list[SweepData]) -> None:
    plot_ratio(ax, sweeps, "uplink bandwidth [Mbit/s]", "(b) cloud / input keyframe ratio")
    ax.axvline(PAPER_KNEE_MBPS, color="tab:red", ls="--", lw=1, label="paper knee: 15 Mbit/s")
    loads = [s.done["offered_load_mbps"].dropna() for s in sweeps if "offered_load_mbps" in s.summary]
    loads = [load for load in loads if not load.empty]
    if loads:
        load = float(np.median(np.concatenate([lo.to_numpy() for lo in loads])))
        ax.axvline(load, color="tab:green", ls=":", lw=1.5, label=f"offered load (ours): {load:.1f} Mbit/s")
    ax.set_xscale("log")
    ax.invert_xaxis()
    ax.legend(fontsize=8, loc="lower left")


def figure_8(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    chosen = of_experiment(sweeps, "bandwidth")
    if not chosen:
        notes.add("Fig. 8 (bandwidth): no bandwidth sweep results")
        return []
    fig, axes = new_figure(1, 2)
    plot_bandwidth_ape(axes[0, 0], chosen)
    plot_bandwidth_ratio(axes[0, 1], chosen)
    fig.suptitle("Fig. 8: uplink bandwidth limitation")
    knees = [f"{s.name}: below {k:g} Mbit/s" for s in chosen if (k := our_knee_mbps(s)) is not None]
    caption = ("Fig. 8: cloud APE RMSE and cloud/input keyframe ratio vs uplink bandwidth (paper: APE 0.021-0.026 m "
               f"down to 20 Mbit/s, ratio drops below 15 Mbit/s; ours: ratio < 0.95 {', '.join(knees) or 'nowhere'})")
    return [FigureRef("fig8", save(fig, out / "fig8_bandwidth.png"), caption)]


def figure_9(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    delay, jitter = of_experiment(sweeps, "delay"), of_experiment(sweeps, "jitter")
    if not delay and not jitter:
        notes.add("Fig. 9 (delay, jitter): no delay or jitter sweep results")
        return []
    fig, axes = new_figure(3, 2)
    for col, (chosen, xlabel, name) in enumerate(
        ((delay, "fixed uplink delay [ms]", "delay"), (jitter, "jitter J of 300 +/- J ms", "jitter"))
    ):
        if not chosen:
            for row in range(3):
                na_panel(axes[row, col], name, f"no {name} sweep results")
            continue
        plot_ape(axes[0, col], chosen, xlabel, f"cloud APE RMSE ({name})")
        plot_ratio(axes[1, col], chosen, xlabel, f"cloud / input keyframes ({name})")
        ax = axes[2, col]
        plot_series(ax, chosen, "upload_latency_p50_s", "upload-to-ACK latency [s]", suffix=" p50")
        plot_series(ax, chosen, "upload_latency_p99_s", "upload-to-ACK latency [s]", suffix=" p99")
        ax.set_xlabel(xlabel)
        ax.set_title(f"upload-to-ACK latency ({name})")
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 9: transmission delay and jitter")
    caption = ("Fig. 9: cloud APE RMSE, cloud/input keyframe ratio and upload latency under fixed delay "
               "100-1000 ms and jitter 300 +/- 100-600 ms (paper: APE at a similar level, no keyframe lost)")
    return [FigureRef("fig9", save(fig, out / "fig9_delay_jitter.png"), caption)]


def _ape_ratio_and(
    sweeps: list[SweepData], out: Path, notes: Notes, *, experiment: str, figure_id: str, filename: str,
    xlabel: str, metric: str, metric_label: str, metric_title: str, title: str, caption: str,
) -> list[FigureRef]:
    """The 1 x 3 layout of Fig. 10 and 11: cloud APE, cloud/input ratio, and one more metric."""
    chosen = of_experiment(sweeps, experiment)
    if not chosen:
        notes.add(f"{title.split(':')[0]} ({experiment}): no {experiment} sweep results")
        return []
    fig, axes = new_figure(1, 3)
    plot_ape(axes[0, 0], chosen, xlabel, "cloud APE RMSE")
    plot_ratio(axes[0, 1], chosen, xlabel, "cloud / input keyframes")
    plot_series(axes[0, 2], chosen, metric, metric_label)
    axes[0, 2].set_xlabel(xlabel)
    axes[0, 2].set_title(metric_title)
    fig.suptitle(title)
    return [FigureRef(figure_id, save(fig, out / filename), caption)]


def figure_10(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    return _ape_ratio_and(
        sweeps, out, notes, experiment="loss", figure_id="fig10", filename="fig10_loss.png",
        xlabel="random loss p [%]", metric="retransmissions", metric_label="retransmissions",
        metric_title="retransmissions", title="Fig. 10: random packet loss",
        caption=("Fig. 10: cloud APE RMSE, cloud/input keyframe ratio and retransmissions under random loss 0-20 % "
                 "(paper: APE at a similar level, no keyframe lost at the end)"),
    )


def figure_11(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    return _ape_ratio_and(
        sweeps, out, notes, experiment="outage", figure_id="fig11", filename="fig11_outage.png",
        xlabel="outage duration t [s]", metric="q_max", metric_label="max Q_t [keyframes]",
        metric_title="max Q_t (grows ~ rate x t, then drains)", title="Fig. 11: communication outage",
        caption=("Fig. 11: cloud APE RMSE, cloud/input keyframe ratio and max Q_t vs outage 0-60 s "
                 "(paper: APE at a similar level, no keyframe lost at the end)"),
    )
