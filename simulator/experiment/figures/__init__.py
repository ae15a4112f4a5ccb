"""`make_figures(results_dir) -> list[FigureRef]`: every figure and table of the paper that the results
under `results_dir` allow, from results only, plus results/README.md indexing them."""

import logging
from pathlib import Path

from simulator.experiment.figures.cloud_load import agents_load_figure
from simulator.experiment.figures.common import FigureRef, Notes, SweepData, find_sweeps, has_values
from simulator.experiment.figures.edge_speed import edge_speed_figure
from simulator.experiment.figures.maps import figure_12, scene_maps
from simulator.experiment.figures.network import figure_8, figure_9, figure_10, figure_11, our_knee_mbps
from simulator.experiment.figures.queues import queue_figures
from simulator.experiment.figures.tcp import figure_tcp_conditions, figure_tcp_mathis
from simulator.experiment.tables import table_4, table_5, table_6
from simulator.experiment.tables_runtime import table_1, table_2, table_3
from simulator.output_paths import RESULTS_INDEX_HEADER, RESULTS_INDEX_MARKER, check_results_root
from simulator.system.outcome import RunStatus

log = logging.getLogger(__name__)

__all__ = ["FigureRef", "make_figures", "write_index"]

FIGURES = (figure_8, figure_9, figure_10, figure_11, figure_12, scene_maps, queue_figures, figure_tcp_conditions,
           edge_speed_figure, agents_load_figure)
TABLES = (table_1, table_2, table_3, table_4, table_5, table_6)


def make_figures(results_dir: Path, out_dir: Path | None = None) -> list[FigureRef]:
    """Draw into `out_dir` (default `results_dir`): figures/*.png, tables/*.{md,csv}, README.md."""
    results_dir = Path(results_dir)
    out = Path(out_dir) if out_dir is not None else results_dir
    check_results_root(out)
    sweeps = find_sweeps(results_dir)
    notes = Notes()
    if not sweeps:
        notes.add(f"no sweep results under {results_dir} (run `slamsim sweep` first)")
    refs: list[FigureRef] = []
    for make in FIGURES:
        refs += make(sweeps, out / "figures", notes)
    refs += figure_tcp_mathis(sweeps, out / "figures", notes, results_dir)  # + the ns-3 table, if benched
    for make in TABLES:
        refs += make(sweeps, out / "tables", notes)
    write_index(out / "README.md", refs, sweeps, notes, out)
    log.info("wrote %d figures and tables to %s", len(refs), out)
    return refs


def findings(sweeps: list[SweepData]) -> list[str]:
    """One line per sweep on the trend the paper reports, computed from the summaries."""
    lines = []
    for s in sweeps:
        done = s.done
        if s.experiment == "bandwidth" and not done.empty:
            load = done["offered_load_mbps"].dropna().median() if "offered_load_mbps" in done else float("nan")
            knee = our_knee_mbps(s)
            lines.append(f"{s.label()}: offered load {load:.1f} Mbit/s per uplink; the cloud/input ratio falls below "
                         f"0.95 at {knee if knee is not None else 'no'} Mbit/s and below (paper: about 2 x 1.9 Hz x "
                         "0.50 MB = 15.2 Mbit/s offered, ratio drops below 15 Mbit/s)")
        elif s.experiment in ("delay", "jitter", "loss", "outage") and not done.empty:
            lost = int(done["keyframes_queued_at_end"].fillna(0).sum() + done["keyframes_dropped"].fillna(0).sum())
            line = f"{s.label()}: {lost} keyframes lost at the end over {len(done)} runs (paper: none lost)"
            if has_values(s, "ape_rmse_cloud_m"):
                ape = done["ape_rmse_cloud_m"].dropna()
                line += f"; cloud APE RMSE {ape.min():.3f}-{ape.max():.3f} m (paper: at a similar level)"
            lines.append(line)
        elif s.experiment == "stress" and not done.empty:
            parts = [f"{row.get('mode', row.get(s.x, '-'))}: {row['status']}"
                     + (f" ({row['failure_cause']})" if isinstance(row.get("failure_cause"), str) else "")
                     for _, row in done.iterrows()]
            lines.append(f"{s.label()}: {'; '.join(parts)} (paper: local crashes out of memory, cloud-edge completes)")
    return lines


def write_index(path: Path, refs: list[FigureRef], sweeps: list[SweepData], notes: Notes, root: Path) -> Path:
    lines = [RESULTS_INDEX_HEADER, "", f"{RESULTS_INDEX_MARKER} from the sweep results alone; do not edit by hand.", ""]
    for kind, title in (("figure", "Figures"), ("table", "Tables (Markdown, with CSV beside)")):
        lines += [f"## {title}", ""]
        chosen = [r for r in refs if r.kind == kind]
        lines += [f"- [{r.path.relative_to(root)}]({r.path.relative_to(root)}): {r.caption}" for r in chosen]
        lines += ["_none yet_"] if not chosen else []
        lines.append("")
    lines += ["## Sweeps found", "", "| sweep | experiment | points | completed | crashed | failed | link-only |",
              "|---|---|---|---|---|---|---|"]
    for s in sweeps:
        status = s.summary["status"].value_counts()
        completed, crashed = status.get(RunStatus.COMPLETED, 0), status.get(RunStatus.CRASHED, 0)
        lines.append(f"| {s.name} | {s.experiment} | {len(s.summary)} | {completed} | "
                     f"{crashed} | {status.get('failed', 0)} | {'yes' if s.link_only else 'no'} |")
    found = findings(sweeps)
    if found:
        lines += ["", "## Trends, ours against the paper's", ""] + [f"- {f}" for f in found]
    if notes.items:
        lines += ["", "## Not drawn", ""] + [f"- {n}" for n in notes.items]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
