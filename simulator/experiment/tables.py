"""Paper Tables 4, 5 and 6 as Markdown and CSV, ours beside the paper's numbers (Tables 1-3: tables_runtime).

Each table is a DataFrame with a `source` column (`ours` / `paper`); the Markdown shows ours first,
then the paper's, with a note when our side has no results yet (e.g. link-only results carry no APE).
"""

import math
from pathlib import Path
from typing import Any

import pandas as pd

from simulator.experiment.figures.common import FigureRef, Notes, SweepData, fmt, of_experiment

# Table 4: APE RMSE [m] on EuRoC Machine Hall, (method, MH01, MH02, MH03, overall); single agent each.
PAPER_TABLE_4 = [
    ("CCM-SLAM", 0.061, 0.081, 0.048, 0.065), ("Swarm-SLAM", 0.145, 0.079, 0.170, 0.136),
    ("Proposed", 0.037, 0.045, 0.039, 0.041),
]
# Published stereo results on the whole V1_01_easy (Campos et al., T-RO 2021, Table II), for context.
PUBLISHED_V1_01 = [("ORB-SLAM2 stereo", 0.035), ("ORB-SLAM3 stereo", 0.035)]
# Table 5: (method, scene, agents, agent 1, agent 2, agent 3, overall) in metres; None = "Fail" or "-".
PAPER_TABLE_5 = [
    ("Proposed", "basic", 2, 0.019, 0.032, None, 0.025), ("Proposed", "basic", 3, 0.026, 0.040, 0.017, 0.028),
    ("Proposed", "extended", 2, 0.041, 0.047, None, 0.044), ("Proposed", "extended", 3, 0.049, 0.042, 0.059, 0.049),
    ("Swarm-SLAM", "basic", 2, 0.116, 0.165, None, 0.138), ("Swarm-SLAM", "basic", 3, 0.044, 0.229, 0.161, 0.134),
    ("Swarm-SLAM", "extended", 2, 0.129, 0.156, None, 0.142),
    ("Swarm-SLAM", "extended", 3, 0.120, 0.127, 0.174, 0.140),
    ("CCM-SLAM", "basic", 2, 0.308, 0.282, None, 0.299), ("CCM-SLAM", "basic", 3, 0.057, 0.119, 0.107, 0.092),
    ("CCM-SLAM", "extended", 2, None, 0.318, None, 0.318), ("CCM-SLAM", "extended", 3, None, None, None, None),
]
# Table 6: (mode, maximum number of keyframes, status, failure cause).
PAPER_TABLE_6 = [("local", 1067, "crashed", "out of memory"), ("cloud_edge", 2511, "completed", None)]


def markdown(frame: pd.DataFrame, digits: int = 3) -> str:
    if frame.empty:
        return "_no rows_\n"
    header = "| " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(fmt(v, digits) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows]) + "\n"


def _write(frame: pd.DataFrame, md_text: str, out: Path, stem: str) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    md, csv = out / f"{stem}.md", out / f"{stem}.csv"
    md.write_text(md_text)
    frame.to_csv(csv, index=False)
    return md, csv


def _value(row: pd.Series, key: str) -> Any:
    value = row.get(key)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return value


def _first(row: pd.Series, keys: tuple[str, ...]) -> Any:
    for key in keys:
        if (value := _value(row, key)) is not None:
            return value
    return None


def _scene_of(label: str) -> str:
    return "extended" if label.startswith("extended") else "basic" if label.startswith("basic") else label


def table_4(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    columns = ["source", "run", "agent", "camera", "frames_lost", "keyframes", "ape_edge_m", "ape_cloud_m",
               "ape_edge_vs_rgbd"]
    ours = []
    for sweep in of_experiment(sweeps, "stereo"):
        for _, row in sweep.done.iterrows():
            label = str(row.get(sweep.x, row["scenario"]))
            agents = [i for i in range(16) if _value(row, f"agent{i}_keyframes_generated") is not None]
            rgbd_edge = [_value(row, f"agent{i}_ape_rmse_edge_m") for i in agents
                         if _value(row, f"agent{i}_camera_type") == "rgbd"]
            for i in agents:
                lost, keyframes = _value(row, f"agent{i}_frames_lost"), _value(row, f"agent{i}_keyframes_generated")
                camera, edge = _value(row, f"agent{i}_camera_type"), _value(row, f"agent{i}_ape_rmse_edge_m")
                # a stereo robot beside an RGB-D one on the same route: its edge APE as a multiple of theirs
                ratio = edge / rgbd_edge[0] if camera == "stereo" and edge is not None and rgbd_edge and rgbd_edge[
                    0] else None
                ours.append(("ours", label, i, camera, None if lost is None else int(lost), int(keyframes), edge,
                             _value(row, f"agent{i}_ape_rmse_cloud_m"), ratio))
    ours_frame = pd.DataFrame(ours, columns=columns)
    paper_columns = ["method", "mh01_m", "mh02_m", "mh03_m", "overall_m"]
    paper = pd.DataFrame(PAPER_TABLE_4, columns=paper_columns)
    text = "# Table 4: stereo APE RMSE\n\n"
    text += ("The paper's Table 4 runs EuRoC Machine Hall MH_01-03; those sequences are not available here. "
             "Ours: the 95-pair clip of EuRoC V1_01_easy (scored in the body frame, as its ground truth is "
             "given; the drone stands on the floor in the clip, so its APE is not comparable to a whole "
             "sequence's) and rendered stereo and RGB-D robots on the same route of the basic scene "
             "(`ape_edge_vs_rgbd`: the stereo robot's edge APE over the RGB-D robot's in the same run; issue 19 "
             "asks for at most 1.5).\n\n")
    text += "## Ours\n\n"
    if ours_frame.empty:
        text += "_n/a: no stereo sweep results._\n"
        notes.add("Table 4: no stereo results; paper values only")
    else:
        text += markdown(ours_frame.drop(columns="source"), 4)
    text += "\n## Paper (EuRoC MH_01-03, single agent)\n\n" + markdown(paper)
    text += "\n## Published, whole V1_01_easy (Campos et al. 2021, Table II), for context\n\n"
    text += markdown(pd.DataFrame(PUBLISHED_V1_01, columns=["method", "v1_01_m"]))
    md, _ = _write(ours_frame, text, out, "table4_stereo")
    return [FigureRef("table4", md, "Table 4: stereo APE RMSE on the EuRoC V1_01 clip and rendered stereo beside "
                                    "RGB-D, with the paper's MH_01-03 rows (not available here)", "table")]


def table_5(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    """Collaborative APE (one SE(3) alignment of all anchored agents' cloud trajectories in the global frame,
    as the paper's "multi-agent collaborative APE RMSE") per agent and overall, beside the per-agent figure
    (each agent aligned on its own, which hides errors between the agents' frames)."""
    columns = ["source", "method", "scene", "agents", "agent_1_m", "agent_2_m", "agent_3_m", "overall_m"]
    ours, per_agent_alignment, anchored = [], [], []
    for sweep in of_experiment(sweeps, "agents_scene"):
        for _, row in sweep.done.iterrows():
            label = str(row.get(sweep.x, row["scenario"]))
            agents = sum(1 for i in range(16) if _value(row, f"agent{i}_keyframes_generated") is not None)
            collab = [_value(row, f"agent{i}_ape_rmse_collab_m") for i in range(3)]
            own = [_value(row, f"agent{i}_ape_rmse_cloud_m") for i in range(3)]
            valid = [a for a in own if a is not None]
            ours.append(("ours", "slamsim", _scene_of(label), agents, *collab, _value(row, "ape_rmse_collab_m")))
            per_agent_alignment.append(math.sqrt(sum(a * a for a in valid) / len(valid)) if valid else None)
            anchored.append(f"{_value(row, 'collab_agents') or 0}/{agents}")
    ours_frame = pd.DataFrame(ours, columns=columns)
    paper = pd.DataFrame([("paper", *r) for r in PAPER_TABLE_5], columns=columns)
    text = "# Table 5: APE RMSE of Gazebo-style collaborative mapping by scene and number of agents\n\n"
    text += ("Collaborative APE (the paper's figure): every agent's cloud trajectory in the global frame, associated "
             "with the ground truth by image timestamp, then one SE(3) alignment for all agents together (evo), so "
             "errors between the agents' frames count; agents never tied into the global frame have none. Overall "
             "= root mean square of the per-agent values (as in the paper). `own_alignment_overall_m`: the same "
             "with every agent aligned on its own.\n\n")
    text += "## Ours beside the paper's (Proposed)\n\n"
    if ours_frame.empty or ours_frame["overall_m"].isna().all():
        text += "_n/a: no agents_scene results with collaborative APE yet (link-only results carry none)._\n\n"
        notes.add("Table 5: no agents_scene results with collaborative APE; paper values only")
    else:
        proposed = {(s, a): o for m, s, a, *_, o in PAPER_TABLE_5 if m == "Proposed"}
        side = ours_frame.drop(columns=["source", "method"]).copy()
        side["agents_in_global_frame"] = anchored
        side["own_alignment_overall_m"] = per_agent_alignment
        side["paper_overall_m"] = [proposed.get((s, a)) for s, a in zip(side["scene"], side["agents"], strict=True)]
        text += markdown(side)
    text += ("\n## Paper (all methods, as reported; '-' = Fail: trajectory interruption in all three repeated "
             "runs, or no such agent)\n\n") + markdown(paper.drop(columns="source"))
    md, _ = _write(pd.concat([ours_frame, paper], ignore_index=True), text, out, "table5_ape")
    return [FigureRef("table5", md, "Table 5: collaborative APE RMSE per agent and overall, basic/extended x 2/3 "
                                    "agents, beside the paper's Proposed, Swarm-SLAM and CCM-SLAM rows", "table")]


def table_6(sweeps: list[SweepData], out: Path, notes: Notes) -> list[FigureRef]:
    columns = ["source", "run", "mode", "max_keyframes", "status", "failure_cause", "q_max", "m_edge_max_mb"]
    ours = []
    for sweep in of_experiment(sweeps, "stress"):
        for _, row in sweep.done.iterrows():
            mode = str(row["mode"]) if "mode" in row and _value(row, "mode") else (
                "cloud_edge (link-only)" if sweep.link_only else "-")
            keyframes = _first(row, ("keyframes_processed", "keyframes_generated"))
            m_edge = _value(row, "m_edge_max_bytes")
            ours.append(("ours", f"{sweep.name} {sweep.x}={row.get(sweep.x)}", mode, keyframes, row["status"],
                         _value(row, "failure_cause"), _value(row, "q_max"),
                         None if m_edge is None else m_edge / 1e6))
    ours_frame = pd.DataFrame(ours, columns=columns)
    paper = pd.DataFrame([("paper", "paper", m, k, s, c, None, None) for m, k, s, c in PAPER_TABLE_6], columns=columns)
    text = "# Table 6: long-horizon stress test under one memory budget\n\n## Ours\n\n"
    if ours_frame.empty:
        text += "_n/a: no stress sweep results._\n"
        notes.add("Table 6: no stress results; paper values only")
    else:
        text += markdown(ours_frame.drop(columns="source"), 1)
    text += "\n## Paper\n\n" + markdown(paper.drop(columns=["source", "run", "q_max", "m_edge_max_mb"]))
    md, _ = _write(pd.concat([ours_frame, paper], ignore_index=True), text, out, "table6_stress")
    caption = ("Table 6: keyframes reached, status and failure cause, local vs cloud-edge "
               "(paper: local crashes out of memory at 1,067, cloud-edge completes 2,511)")
    return [FigureRef("table6", md, caption, "table")]
