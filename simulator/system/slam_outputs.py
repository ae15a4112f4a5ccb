"""What a SLAM run leaves: per-agent trajectory metrics (evo), TUM trajectories and ROS maps."""

import logging
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from simulator.slam.backend import LoopCorrection, LoopOutcome
from simulator.slam.map_io import map_from_probability, write_map
from simulator.slam.trajectory_eval import ape_rmse, collaborative_ape, combined_rmse, rpe_rmse, trajectory
from simulator.system.edge_metrics import EdgeStatus, edge_agent_metrics, overall_edge_metrics
from simulator.system.map_evaluation import evaluate_maps
from simulator.world.sequences import open_sequence, sequence_groundtruth
from simulator.world.tum import write_tum_trajectory

if TYPE_CHECKING:
    from simulator.system.slam_run import SlamRun
    from simulator.world.groundtruth import GroundTruth

log = logging.getLogger(__name__)


def loop_metrics(hosts: list[Any]) -> dict[str, int]:
    """Loop counts, summed from the hosts' per-keyframe outcomes (`LoopOutcome`): the only count."""
    total: Counter[LoopOutcome] = Counter()
    for host in hosts:
        total.update(host.loop_outcomes)
    return {
        "loops_intra": total[LoopOutcome.INTRA_ACCEPTED],
        "loops_inter": total[LoopOutcome.INTER_ACCEPTED],
        "loops_rejected": total[LoopOutcome.INTRA_REJECTED] + total[LoopOutcome.INTER_REJECTED],
        "loops_inter_pending": total[LoopOutcome.INTER_PENDING],  # verified, waited for an anchor
    }


def edge_frame_counts(tracked: np.ndarray, frames_done: int) -> dict[str, int]:
    """Of the first `frames_done` frames (those the edge processed), how many got a tracked pose."""
    lost = int(np.count_nonzero(~tracked[:frames_done]))
    return {"frames_processed": frames_done, "frames_tracked_by_edge": frames_done - lost, "frames_lost": lost}


def write_groundtruth(traj_dir: Path, agent: int, gt: "GroundTruth") -> None:
    """The ground truth beside the estimates: a TUM file is copied as published; a body's ground truth
    (EuRoC) is written in TUM format, with the camera's trajectory (body x mount) beside it, which is what
    the edge and cloud trajectories estimate."""
    if gt.source.suffix != ".csv":
        (traj_dir / f"agent{agent}_groundtruth.tum").write_text(gt.source.read_text())
        return
    write_tum_trajectory(traj_dir / f"agent{agent}_groundtruth.tum", gt.timestamps_s, gt.poses)
    write_tum_trajectory(traj_dir / f"agent{agent}_groundtruth_camera.tum", gt.timestamps_s, gt.camera_poses())


def write_outputs(
    run: "SlamRun", dirs: list[Path], work_dir: Path | None, end_s: float, base_dir: Path | None = None
) -> tuple[dict[int, dict[str, Any]], dict[str, Any]]:
    """Per-agent metrics and overall extras; trajectories and maps into `work_dir` if given."""
    agents: dict[int, dict[str, Any]] = {}
    collab: list[tuple[int, Any, np.ndarray, np.ndarray]] = []  # anchored agents' cloud trajectories
    traj_dir = work_dir / "trajectories" if work_dir is not None else None
    if traj_dir is not None:
        traj_dir.mkdir(parents=True, exist_ok=True)
    for agent_run, directory in zip(run.agents, dirs, strict=True):
        a = agent_run.agent
        host = run.hosts[a]
        traj = agent_run.trajectory
        edge_t = np.asarray(traj.timestamps_s, dtype=np.float64)
        edge_poses = np.asarray(traj.poses, dtype=np.float64).reshape(-1, 4, 4)
        cloud = host.backend.optimized_poses(a)
        seqs = sorted(cloud)
        cloud_t = np.array([cloud[s][0] for s in seqs])
        cloud_poses = np.array([cloud[s][1] for s in seqs]).reshape(-1, 4, 4)
        sequence = open_sequence(directory)
        gt = sequence_groundtruth(sequence)  # in its own frame: camera (TUM) or body (EuRoC)
        metrics: dict[str, Any] = {
            "camera_type": sequence.camera_type.value,
            **edge_agent_metrics(agent_run, run.scenario.edge.tracking_failure),
            **edge_frame_counts(np.asarray(traj.tracked, dtype=bool), agent_run.frames_done),
            "keyframes_processed": int(host.processed[a]),
            "anchored_in_global_frame": host.backend.agent_frame_anchored(a),
            "backend_done_s": host.last_done_s.get(a),
            "ape_rmse_edge_m": None,
            "rpe_rmse_edge_m": None,
            "ape_rmse_cloud_m": None,
            "rpe_rmse_cloud_m": None,
        }
        if gt is not None:
            reference = trajectory(gt.timestamps_s, gt.poses)
            edge_in_gt, cloud_in_gt = gt.estimate_in_frame(edge_poses), gt.estimate_in_frame(cloud_poses)
            if metrics["edge_status"] == EdgeStatus.OK:
                metrics["ape_rmse_edge_m"] = ape_rmse(reference, edge_t, edge_in_gt)
                metrics["rpe_rmse_edge_m"] = rpe_rmse(reference, edge_t, edge_in_gt)
            if len(seqs) >= 3:
                metrics["ape_rmse_cloud_m"] = ape_rmse(reference, cloud_t, cloud_in_gt)
                metrics["rpe_rmse_cloud_m"] = rpe_rmse(reference, cloud_t, cloud_in_gt)
                if not run.local and metrics["anchored_in_global_frame"]:
                    collab.append((a, reference, cloud_t, cloud_in_gt))
        agents[a] = metrics
        if traj_dir is not None:
            write_tum_trajectory(traj_dir / f"agent{a}_edge.tum", edge_t, edge_poses)
            write_tum_trajectory(traj_dir / f"agent{a}_cloud.tum", cloud_t, cloud_poses)
            if gt is not None:
                write_groundtruth(traj_dir, a, gt)
    hosts = list(dict.fromkeys(run.hosts.values()))
    extra: dict[str, Any] = {
        "mode": run.scenario.mode.value,
        "ape_rmse_edge_m": combined_rmse([m["ape_rmse_edge_m"] for m in agents.values()]),
        "rpe_rmse_edge_m": combined_rmse([m["rpe_rmse_edge_m"] for m in agents.values()]),
        "ape_rmse_cloud_m": combined_rmse([m["ape_rmse_cloud_m"] for m in agents.values()]),
        "rpe_rmse_cloud_m": combined_rmse([m["rpe_rmse_cloud_m"] for m in agents.values()]),
        **loop_metrics(hosts),
        "batch_optimizations": sum(h.batch_optimizations for h in hosts),
        # keyframes whose accepted loops all fitted the current estimate: one iSAM2 step, no batch
        "incremental_loop_updates": sum(h.loop_corrections[LoopCorrection.INCREMENTAL] for h in hosts),
        "keyframes_processed": sum(m["keyframes_processed"] for m in agents.values()),
        "decode_errors": sum(h.decode_errors for h in hosts),
        **overall_edge_metrics(run.agents, list(agents.values())),
    }
    extra["ape_rmse_collab_m"], collab_agents = _collaborative(collab, agents)
    extra["collab_agents"] = collab_agents
    if not run.local:
        extra.update(hosts[0].stats.metrics(end_s))
    if work_dir is not None:
        _write_maps(run, hosts, work_dir / "map")
    map_overall, map_agents = evaluate_maps(run, dirs, work_dir / "map" if work_dir is not None else None, base_dir)
    for a, values in map_agents.items():
        agents[a]["map"] = values
    if map_overall is not None:
        extra["map"] = map_overall
    return agents, extra


def _collaborative(
    collab: list[tuple[int, Any, np.ndarray, np.ndarray]], agents: dict[int, dict[str, Any]]
) -> tuple[float | None, int]:
    """Collaborative APE over the anchored agents (one alignment for all, in the global frame); sets each
    agent's `ape_rmse_collab_m` (None if it was not anchored). Returns (overall, agents counted)."""
    overall, per_agent = collaborative_ape([(gt, t, poses) for _, gt, t, poses in collab])
    for m in agents.values():
        m["ape_rmse_collab_m"] = None
    for (a, *_), value in zip(collab, per_agent, strict=True):
        agents[a]["ape_rmse_collab_m"] = value
    return overall, sum(v is not None for v in per_agent)


def _write_maps(run: "SlamRun", hosts: list[Any], map_dir: Path) -> None:
    config = run.scenario.backend
    for a in range(len(run.agents)):
        grid = run.hosts[a].backend.agent_grid(a)
        bounds = grid.observed_bounds()
        if bounds is None:
            continue
        prob = grid.probability_grid(config.p_unknown, bounds)
        origin = (bounds[0] * config.resolution_m, bounds[1] * config.resolution_m)
        write_map(map_dir / f"agent{a}", map_from_probability(prob, config.resolution_m, origin, config.p_unknown))
    if not run.local:
        fused = hosts[0].backend.fused_grid()
        if fused.prob.size:
            write_map(map_dir / "fused", fused.to_map(config.p_unknown))
