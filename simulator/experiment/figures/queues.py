"""Q_t and M_edge over time (from each run's timeseries.parquet) for the outage and stress sweeps."""

from pathlib import Path

import pandas as pd
from matplotlib.axes import Axes

from simulator.experiment.figures.common import FigureRef, Notes, SweepData, new_figure, of_experiment, save

BYTES_PER_MB = 1e6


def queue_series(run_dir: Path, agent: int | None = None) -> tuple[int, pd.DataFrame]:
    """(agent, its t_s, q_t, m_edge_mb): a step function, each row holds until the next. `agent=None`
    picks the agent whose M_edge came closest to the budget (the one a crash would come from)."""
    empty = pd.DataFrame(columns=["t_s", "q_t", "m_edge_mb"])
    path = run_dir / "timeseries.parquet"
    if not path.exists():
        return -1, empty
    frame = pd.read_parquet(path, columns=["t_s", "kind", "agent", "q_t", "m_edge_bytes"])
    frame = frame[frame["kind"] == "queue"]
    if frame.empty:
        return -1, empty
    if agent is None:
        agent = int(frame["agent"].to_numpy()[frame["m_edge_bytes"].to_numpy().argmax()])
    frame = frame[frame["agent"] == agent]
    return agent, pd.DataFrame({"t_s": frame["t_s"].to_numpy(), "q_t": frame["q_t"].to_numpy(),
                                "m_edge_mb": frame["m_edge_bytes"].to_numpy() / BYTES_PER_MB})


def plot_queue_over_time(ax_q: Axes, ax_m: Axes, sweep: SweepData) -> int:
    """One step line per point of `sweep` (its agent of highest M_edge); returns how many were drawn."""
    drawn = 0
    budgets = set()
    for _, row in sweep.done.iterrows():
        agent, data = queue_series(sweep.run_dir(row))
        if data.empty:
            continue
        label = f"{sweep.x}={row[sweep.x]}" if sweep.x in row else str(row["point"])
        label += f" (agent {agent})"
        ax_q.step(data["t_s"], data["q_t"], where="post", lw=1, label=label)
        ax_m.step(data["t_s"], data["m_edge_mb"], where="post", lw=1, label=label)
        budget = (sweep.record(row).get("config", {}).get("memory", {}) or {}).get("budget_mb")
        if budget:
            budgets.add(float(budget))
        drawn += 1
    for budget in sorted(budgets):
        ax_m.axhline(budget, color="tab:red", ls="--", lw=1, label=f"budget {budget:g} MB")
    ax_q.set_ylabel("Q_t [keyframes]")
    ax_m.set_ylabel("M_edge [MB]")
    for ax in (ax_q, ax_m):
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        if drawn:
            ax.legend(fontsize=7)
    ax_q.set_title(f"{sweep.label()}: Q_t")
    ax_m.set_title(f"{sweep.label()}: M_edge")
    return drawn


def queue_figures(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    refs = []
    for experiment, what in (("outage", "outage"), ("stress", "long-horizon stress")):
        chosen = of_experiment(sweeps, experiment)
        if not chosen:
            notes.add(f"Q_t / M_edge over time ({what}): no {experiment} sweep results")
            continue
        fig, axes = new_figure(len(chosen), 2, width=6.0)
        drawn = sum(plot_queue_over_time(axes[i, 0], axes[i, 1], s) for i, s in enumerate(chosen))
        if not drawn:
            notes.add(f"Q_t / M_edge over time ({what}): no timeseries.parquet in the runs")
            continue
        fig.suptitle(f"Q_t and M_edge over time ({what})")
        path = save(fig, out / f"queue_{experiment}.png")
        refs.append(FigureRef(f"queue_{experiment}", path,
                              f"Q_t and M_edge over time (per run, the agent of highest M_edge) for every {what} run "
                              f"({', '.join(s.name for s in chosen)})"))
    return refs
