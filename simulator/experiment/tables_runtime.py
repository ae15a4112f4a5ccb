"""Paper Tables 1-3 (section 4.2): runtime, APE and RPE, local single-device vs cloud-edge, ours beside
the paper's, from the `runtime` sweeps (every TUM-layout sequence and the rendered agents' sequences).

Table 1 is read from the points whose frame queue blocks (every frame is tracked, so total runtime
grows when the edge is slower than its camera: what the paper's Table 1 measures); Tables 2 and 3
from the real-time points (`{size: 1, policy: drop_oldest}`: a robot that skips frames when it falls
behind), where a failed edge trajectory is "Fail" as in the paper. APE/RPE are the backend's optimised
keyframe trajectory (the cloud's, or the device's own in local mode); the edge's is shown beside.
"""

from pathlib import Path
from typing import Any

import pandas as pd

from simulator.experiment.figures.common import FigureRef, Notes, SweepData, of_experiment
from simulator.experiment.tables import _value, _write, markdown

# Table 1: runtime on TUM sequences, (dataset, mode, total runtime s, median tracking s, mean tracking s).
PAPER_TABLE_1 = [
    ("freiburg1_desk", "cloud", 23.9218, 0.0163, 0.0170), ("freiburg1_desk", "local", 43.8943, 0.0236, 0.0254),
    ("freiburg1_desk2", "cloud", 25.7752, 0.0138, 0.0144), ("freiburg1_desk2", "local", 42.3488, 0.0226, 0.0234),
    ("freiburg1_room", "cloud", 55.3761, 0.0139, 0.0154), ("freiburg1_room", "local", 151.327, 0.0197, 0.0208),
    ("freiburg2_rpy", "cloud", 132.515, 0.0235, 0.0232), ("freiburg2_rpy", "local", 281.557, 0.0301, 0.0295),
    ("freiburg2_xyz", "cloud", 145.695, 0.0148, 0.0154), ("freiburg2_xyz", "local", 230.095, 0.0217, 0.0231),
    ("freiburg2_pioneer_slam3", "cloud", 135.001, 0.0130, 0.0162),
    ("freiburg2_pioneer_slam3", "local", 192.120, 0.0260, 0.0238),
]
# Tables 2 and 3: (dataset, cloud RMSE m, local RMSE m); None = "Fail".
PAPER_TABLE_2 = [
    ("freiburg1_desk", 0.064, 0.205), ("freiburg1_desk2", 2.572, 4.127), ("freiburg1_room", 0.107, 0.205),
    ("freiburg2_rpy", 0.081, None), ("freiburg2_xyz", 0.147, 0.406), ("freiburg2_pioneer_slam3", 1.396, None),
]
PAPER_TABLE_3 = [
    ("freiburg1_desk", 0.027368, 0.028778), ("freiburg1_desk2", 0.082179, 0.226273),
    ("freiburg1_room", 0.031086, 0.043682), ("freiburg2_rpy", 0.054521, None),
    ("freiburg2_xyz", 0.080208, 0.090762), ("freiburg2_pioneer_slam3", 0.154111, None),
]
FRAMES_AXIS = "frames"  # the runtime sweeps' frame-queue axis: labels block | realtime
CODEC_AXIS = "codec"  # optional: the keyframe codec (cloud-edge's edge encodes, local mode does not)
MAX_AGENTS = 64


def _sequence(sweep: SweepData, row: pd.Series, agent: int) -> str:
    """The row's sequence, with the keyframe codec when the sweep varies it (`codec` axis)."""
    codec = _value(row, CODEC_AXIS)
    suffix = f" ({codec})" if codec is not None else ""
    if _value(row, "sequence") is not None:
        return f"{row['sequence']}{suffix}"
    robots = (sweep.record(row).get("config", {}).get("world") or {}).get("robots") or []
    name = robots[agent]["name"] if agent < len(robots) else f"agent{agent}"
    return f"{row['scenario']}:{name}{suffix}"


def runtime_rows(sweeps: list[SweepData]) -> pd.DataFrame:
    """One row per (run, agent) of every runtime sweep: what Tables 1-3 show."""
    rows = []
    for sweep in of_experiment(sweeps, "runtime"):
        for _, row in sweep.done.iterrows():
            for agent in range(MAX_AGENTS):
                prefix = f"agent{agent}_"
                if _value(row, prefix + "frames_processed") is None:
                    continue
                rows.append({
                    "sequence": _sequence(sweep, row, agent),
                    "mode": str(row.get("mode", "-")),
                    "frames": str(row.get(FRAMES_AXIS, "-")),
                    **{k: _value(row, prefix + k) for k in (
                        "total_runtime_s", "tracking_time_median_s", "tracking_time_mean_s", "frames_processed",
                        "frames_skipped", "edge_status", "ape_rmse_cloud_m", "ape_rmse_edge_m", "rpe_rmse_cloud_m",
                        "rpe_rmse_edge_m",
                    )},
                })
    return pd.DataFrame(rows)


def _of_policy(rows: pd.DataFrame, policy: str) -> pd.DataFrame:
    if rows.empty or not (rows["frames"] == policy).any():
        return rows
    return rows[rows["frames"] == policy]


def _side_by_side(rows: pd.DataFrame, column: str) -> pd.DataFrame:
    """sequence | cloud-edge | local (the backend's optimised trajectory; "Fail" where the edge failed)."""
    out = []
    for sequence, group in rows.groupby("sequence", sort=False):
        cells: dict[str, Any] = {"sequence": sequence}
        for mode in ("cloud_edge", "local"):
            picked = group[group["mode"] == mode]
            if picked.empty:
                cells[mode] = None
                continue
            first = picked.iloc[0]
            failed = first["edge_status"] == "failed"
            cells[mode] = "Fail" if failed else first[column]
            cells[f"{mode}_edge"] = "Fail" if failed else first[column.replace("cloud", "edge")]
            cells[f"{mode}_skipped"] = first["frames_skipped"]
        out.append(cells)
    return pd.DataFrame(out)


def table_1(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    rows = _of_policy(runtime_rows(sweeps), "block")
    columns = ["sequence", "mode", "total_runtime_s", "tracking_time_median_s", "tracking_time_mean_s",
               "frames_processed"]
    text = "# Table 1: runtime, local single-device vs cloud-edge\n\n"
    text += ("Every frame tracked (frame queue `block`): total runtime is simulated time from the first frame's "
             "arrival to the last frame's pose; tracking time per frame includes sharing the edge's cores "
             "(not the wait in the frame queue).\n\n## Ours\n\n")
    if rows.empty:
        text += "_n/a: no runtime sweep results yet._\n"
        notes.add("Table 1: no runtime results; paper values only")
    else:
        text += markdown(rows[columns], 4)
    paper = pd.DataFrame(PAPER_TABLE_1, columns=["sequence", "mode", "total_runtime_s", "tracking_time_median_s",
                                                 "tracking_time_mean_s"])
    text += "\n## Paper (TUM sequences; cloud total runtime 44.6 % lower on average)\n\n" + markdown(paper, 4)
    both = pd.concat([rows[columns].assign(source="ours") if not rows.empty else pd.DataFrame(),
                      paper.assign(source="paper")], ignore_index=True)
    md, _ = _write(both, text, out, "table1_runtime")
    return [FigureRef("table1", md, "Table 1: total runtime and tracking time per frame, local vs cloud-edge", "table")]


def _accuracy_table(sweeps: list[SweepData], out: Path, notes: Notes, number: int) -> list[FigureRef]:
    metric, paper_rows, what = (
        ("ape_rmse_cloud_m", PAPER_TABLE_2, "APE") if number == 2 else ("rpe_rmse_cloud_m", PAPER_TABLE_3, "RPE")
    )
    rows = _of_policy(runtime_rows(sweeps), "realtime")
    text = f"# Table {number}: {what} RMSE, local single-device vs cloud-edge\n\n"
    text += ("A robot in real time (frame queue `{size: 1, policy: drop_oldest}`): the backend's optimised keyframe "
             "trajectory (`cloud_edge`, `local`), the edge's own beside (`*_edge`), frames skipped; `Fail`: the "
             "edge's tracking was lost over more than the stated share of the run (README).\n\n## Ours\n\n")
    if rows.empty:
        text += f"_n/a: no runtime sweep results with {what} yet._\n"
        notes.add(f"Table {number}: no runtime results; paper values only")
        ours = pd.DataFrame()
    else:
        ours = _side_by_side(rows, metric)
        text += markdown(ours)
    paper = pd.DataFrame([(s, c, "Fail" if loc is None else loc) for s, c, loc in paper_rows],
                         columns=["sequence", "cloud", "local"])
    text += "\n## Paper\n\n" + markdown(paper, 6 if number == 3 else 3)
    both = pd.concat([ours.assign(source="ours") if not ours.empty else pd.DataFrame(), paper.assign(source="paper")],
                     ignore_index=True)
    stem = "table2_ape" if number == 2 else "table3_rpe"
    md, _ = _write(both, text, out, stem)
    return [FigureRef(f"table{number}", md, f"Table {number}: {what} RMSE, local vs cloud-edge (Fail where the "
                      "edge's tracking failed)", "table")]


def table_2(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    return _accuracy_table(sweeps, out, notes, 2)


def table_3(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    return _accuracy_table(sweeps, out, notes, 3)
