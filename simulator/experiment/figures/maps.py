"""Fused occupancy maps from the run folders: Fig. 12 (loop closure off / on side by side), Fig. 4
(basic scene) and Fig. 7 (extended scene). Runs without map/fused.png (link-only) are skipped."""

from pathlib import Path

import pandas as pd
from matplotlib.axes import Axes
from matplotlib.image import imread

from simulator.experiment.figures.common import FigureRef, Notes, SweepData, new_figure, of_experiment, save

FUSED = Path("map/fused.png")


def show_map(ax: Axes, png: Path, title: str) -> None:
    ax.imshow(imread(str(png)), cmap="gray", interpolation="nearest")
    ax.set_title(title, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])


def maps_of(sweep: SweepData, keep: pd.Series | None = None) -> list[tuple[str, Path]]:
    """(title, fused.png) of every finished point that has a fused map."""
    frame = sweep.done if keep is None else sweep.done[keep.reindex(sweep.done.index, fill_value=False)]
    found = []
    for _, row in frame.iterrows():
        png = sweep.run_dir(row) / FUSED
        if png.exists():
            found.append((f"{sweep.x} = {row[sweep.x]}" if sweep.x in row else str(row["point"]), png))
    return found


def _grid(maps: list[tuple[str, Path]], out: Path, title: str) -> Path:
    fig, axes = new_figure(1, len(maps), width=4.5, height=4.5)
    for ax, (label, png) in zip(axes[0], maps, strict=True):
        show_map(ax, png, label)
    fig.suptitle(title)
    return save(fig, out)


def figure_12(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    chosen = of_experiment(sweeps, "loop_closure")
    maps = [m for s in chosen for m in maps_of(s)]
    if not maps:
        notes.add("Fig. 12 (loop-closure ablation maps): no loop_closure sweep run with map/fused.png")
        return []
    maps = [(t.replace("loop_closure = False", "loop closure off").replace("loop_closure = True", "loop closure on"),
             p) for t, p in maps]
    path = _grid(maps, out / "fig12_loop_closure_maps.png", "Fig. 12: fused map without / with loop closure")
    caption = "Fig. 12: fused occupancy maps with loop closure disabled and enabled, side by side"
    return [FigureRef("fig12", path, caption)]


def scene_maps(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    refs = []
    chosen = of_experiment(sweeps, "agents_scene")
    for key, scene, paper in (("fig4", "basic", "Fig. 4"), ("fig7", "extended", "Fig. 7")):
        maps = []
        for sweep in chosen:
            if sweep.x in sweep.summary:
                maps += maps_of(sweep, sweep.summary[sweep.x].astype(str).str.startswith(scene))
        if not maps:
            notes.add(f"{paper} ({scene} scene fused map): no agents_scene run with map/fused.png")
            continue
        path = _grid(maps, out / f"{key}_{scene}_fused_maps.png", f"{paper}: cloud-side fused map, {scene} scene")
        refs.append(FigureRef(key, path, f"{paper}: cloud-side fused occupancy map of the {scene} scene "
                                         f"({', '.join(t for t, _ in maps)})"))
    return refs
