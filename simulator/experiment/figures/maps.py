"""Fused occupancy maps from the run folders: Fig. 12 (loop closure off / on side by side), Fig. 4
(basic scene) and Fig. 7 (extended scene), each over the scene's ground-truth outline, with the map's
scores against the truth (`metrics.map` of run.json) in the panel titles and the caption.

Colours as in the paper (white free, green unknown, black occupied); the true obstacles
(`map/truth.pgm`, same frame and lattice as `map/fused.pgm`) are drawn faintly in red beneath, so a wall
the map has where the truth has one is black, a truth wall the map missed is faint red, and a ghost is
black away from any red. Runs without map/fused.pgm (link-only) are skipped.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from simulator.errors import DataError
from simulator.experiment.figures.common import FigureRef, Notes, SweepData, new_figure, of_experiment, save
from simulator.slam.map_io import FREE, OCCUPIED, PNG_FREE, PNG_OCCUPIED, PNG_UNKNOWN, OccupancyMap, read_map

FUSED = Path("map/fused.yaml")
TRUTH = Path("map/truth.yaml")
TRUTH_RGB = np.array([200.0, 0.0, 0.0])
TRUTH_ALPHA = 0.35


@dataclass(frozen=True)
class MapPanel:
    label: str
    fused: Path
    metrics: dict[str, Any]  # run.json metrics.map (empty without a world)
    agents: int


def _cells(grid: OccupancyMap) -> tuple[int, int]:
    res = grid.info.resolution_m
    return round(grid.info.origin[0] / res), round(grid.info.origin[1] / res)


def map_image(fused: OccupancyMap, truth: OccupancyMap | None) -> np.ndarray:
    """RGB (rows top-down) of the fused map, over the truth's box as well when given."""
    fx, fy = _cells(fused)
    h, w = fused.data.shape
    x0, y0, x1, y1 = fx, fy, fx + w, fy + h
    if truth is not None:
        tx, ty = _cells(truth)
        x0, y0 = min(x0, tx), min(y0, ty)
        x1, y1 = max(x1, tx + truth.data.shape[1]), max(y1, ty + truth.data.shape[0])
    data = np.full((y1 - y0, x1 - x0), -1, dtype=np.int8)
    data[fy - y0 : fy - y0 + h, fx - x0 : fx - x0 + w] = fused.data
    rgb = np.empty((*data.shape, 3), dtype=np.float64)
    rgb[:] = PNG_UNKNOWN
    rgb[data == FREE] = PNG_FREE
    if truth is not None:
        wall = np.zeros(data.shape, dtype=bool)
        tx, ty = _cells(truth)
        th, tw = truth.data.shape
        wall[ty - y0 : ty - y0 + th, tx - x0 : tx - x0 + tw] = truth.data == OCCUPIED
        rgb[wall] = (1.0 - TRUTH_ALPHA) * rgb[wall] + TRUTH_ALPHA * TRUTH_RGB
    rgb[data == OCCUPIED] = PNG_OCCUPIED
    return rgb[::-1].astype(np.uint8)  # row 0 of the grid is the lowest y: the image's bottom row


def _pct(value: float | None) -> str:
    if value is None:
        return "n/a"
    return f"{100 * value:.2f} %" if 0 < value < 0.01 else f"{100 * value:.1f} %"


def scores_text(metrics: dict[str, Any], agents: int) -> str:
    """'coverage 97.0 %, occupied precision 0.93 / recall 0.88, ghost 1.2 %, 2/2 agents fused'."""
    def pct(key: str) -> str:
        return _pct(metrics.get(key))

    def num(key: str) -> str:
        value = metrics.get(key)
        return "n/a" if value is None else f"{value:.2f}"

    if not metrics:
        return "no ground truth"
    return (f"coverage {pct('coverage')}, occupied precision {num('occupied_precision')} / recall "
            f"{num('occupied_recall')}, ghost {pct('ghost_share')}, {metrics.get('agents_fused', 0)}/{agents} "
            f"agents fused")


def panel_image(panel: MapPanel) -> np.ndarray:
    """The panel's fused map over the truth beside it (if readable)."""
    truth_path = panel.fused.with_name(TRUTH.name)
    try:
        truth = read_map(truth_path) if truth_path.exists() else None
    except DataError:
        truth = None
    return map_image(read_map(panel.fused), truth)


def show_map(ax: Axes, panel: MapPanel, image: np.ndarray) -> None:
    ax.imshow(image, interpolation="nearest")
    m = panel.metrics
    ghost = "" if m.get("ghost_share") is None else f"\nghost {_pct(m['ghost_share'])}"
    cover = "" if m.get("coverage") is None else f", coverage {100 * m['coverage']:.0f} %"
    ax.set_title(f"{panel.label}{cover}{ghost}", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def maps_of(sweep: SweepData, keep: pd.Series | None = None) -> list[MapPanel]:
    """The panels of every finished point that has a fused map."""
    frame = sweep.done if keep is None else sweep.done[keep.reindex(sweep.done.index, fill_value=False)]
    found = []
    for _, row in frame.iterrows():
        fused = sweep.run_dir(row) / FUSED
        if not fused.exists():
            continue
        metrics = sweep.record(row).get("metrics", {})
        label = f"{sweep.x} = {row[sweep.x]}" if sweep.x in row else str(row["point"])
        found.append(MapPanel(label, fused, metrics.get("map") or {}, len(metrics.get("agents", {}))))
    return found


CELLS_PER_INCH = 100  # at the figures' 110 dpi, a cell is at least one pixel: one-cell walls stay visible


def _grid(panels: list[MapPanel], out: Path, title: str) -> Path:
    images = [panel_image(p) for p in panels]
    rows = max(img.shape[0] for img in images)
    cols = max(img.shape[1] for img in images)
    height = max(5.0, rows / CELLS_PER_INCH) + 0.8  # room for the titles
    width = max(4.0, height * cols / rows)
    fig, axes = new_figure(1, len(panels), width=width, height=height)
    for ax, panel, img in zip(axes[0], panels, images, strict=True):
        show_map(ax, panel, img)
    fig.suptitle(title)
    return save(fig, out)


def figure_12(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    chosen = of_experiment(sweeps, "loop_closure")
    panels = [m for s in chosen for m in maps_of(s)]
    if not panels:
        notes.add("Fig. 12 (loop-closure ablation maps): no loop_closure sweep run with map/fused.yaml")
        return []
    names = {"loop_closure = False": "loop closure off", "loop_closure = True": "loop closure on"}
    panels = [MapPanel(names.get(p.label, p.label), p.fused, p.metrics, p.agents) for p in panels]
    ghosts = ", ".join(f"{p.label}: {_pct(p.metrics.get('ghost_share'))}" for p in panels)
    path = _grid(panels, out / "fig12_loop_closure_maps.png",
                 f"Fig. 12: fused map without / with loop closure (ghost cells {ghosts})")
    caption = (f"Fig. 12: fused occupancy maps with loop closure disabled and enabled, true obstacles in faint red; "
               f"occupied cells farther than 0.2 m from any true surface: {ghosts}; "
               + "; ".join(f"{p.label}: {scores_text(p.metrics, p.agents)}" for p in panels))
    return [FigureRef("fig12", path, caption)]


def scene_maps(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    refs = []
    chosen = of_experiment(sweeps, "agents_scene")
    for key, scene, paper in (("fig4", "basic", "Fig. 4"), ("fig7", "extended", "Fig. 7")):
        panels: list[MapPanel] = []
        for sweep in chosen:
            if sweep.x in sweep.summary:
                panels += maps_of(sweep, sweep.summary[sweep.x].astype(str).str.startswith(scene))
        if not panels:
            notes.add(f"{paper} ({scene} scene fused map): no agents_scene run with map/fused.yaml")
            continue
        path = _grid(panels, out / f"{key}_{scene}_fused_maps.png",
                     f"{paper}: cloud-side fused map, {scene} scene (true obstacles in faint red)")
        scores = "; ".join(f"{p.label}: {scores_text(p.metrics, p.agents)}" for p in panels)
        refs.append(FigureRef(key, path, f"{paper}: cloud-side fused occupancy map of the {scene} scene over the "
                                         f"true obstacles ({scores})"))
    return refs
