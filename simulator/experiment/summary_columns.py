"""The columns of a sweep's summary.parquet, so a sweep file's axis names can be checked against them
(an axis called `q_max` would otherwise be overwritten by the metric of that name)."""

import re

POINT_COLUMNS = (
    "sweep", "experiment", "point", "repeat", "scenario", "source", "seed", "config_hash", "run_dir", "status",
    "failure_cause", "error", "wall_time_s",
)
CORE_METRICS = (
    "keyframes_generated", "keyframes_inserted", "keyframes_acked", "keyframes_dropped",
    "keyframes_queued_at_end", "duplicates_inserted", "cloud_input_kf_ratio", "q_max", "q_p99",
    "m_edge_max_bytes", "retransmissions", "sim_end_s",
)
LATENCY_KEYS = ("mean", "p50", "p99", "max")
LATENCY_COLUMNS = tuple(f"upload_latency_{key}_s" for key in LATENCY_KEYS)
DERIVED_COLUMNS = ("offered_load_mbps",)
OPTIONAL_METRICS = (
    "ape_rmse_cloud_m", "ape_rmse_edge_m", "rpe_rmse_cloud_m", "rpe_rmse_edge_m", "loops_intra", "loops_inter",
    "loops_rejected", "loops_inter_pending", "batch_optimizations", "incremental_loop_updates",
    "keyframes_processed",
    "tracking_time_median_s", "tracking_time_mean_s", "total_runtime_s", "frames_processed", "frames_skipped",
    "edge_status", "edge_agents_failed", "attempts", "timeouts",
    "cloud_ack_latency_p50_s", "cloud_ack_latency_p99_s", "cloud_ack_latency_max_s", "cloud_backlog_max",
    "cloud_backlog_mean", "cloud_backlog_at_end", "cloud_inserted_per_s", "cloud_processed_per_s",
    "cloud_backend_delay_p50_s", "cloud_backend_delay_p99_s", "cloud_backend_delay_max_s",
    "loop_detection_delay_p50_s", "loop_detection_delay_p99_s", "loop_detection_delay_max_s",
    "ape_rmse_collab_m", "collab_agents",
)
AGENT_METRICS = (
    "keyframes_generated", "keyframes_processed", "cloud_input_kf_ratio", "q_max", "q_p99", "ape_rmse_cloud_m",
    "ape_rmse_edge_m", "rpe_rmse_cloud_m", "rpe_rmse_edge_m", "total_runtime_s", "tracking_time_median_s",
    "tracking_time_mean_s", "frames_processed", "frames_skipped", "frames_lost", "edge_status", "lost_share",
    "ape_rmse_collab_m", "anchored_in_global_frame", "camera_type",
)
# metrics.map (the fused map against the scene's ground truth) as map_<key> columns
MAP_METRICS = ("coverage", "free_precision", "occupied_precision", "occupied_recall", "ghost_share", "agents_fused")
MAP_COLUMNS = tuple(f"map_{key}" for key in MAP_METRICS)
SUMMARY_COLUMNS = frozenset(
    (*POINT_COLUMNS, *CORE_METRICS, *LATENCY_COLUMNS, *DERIVED_COLUMNS, *OPTIONAL_METRICS, *MAP_COLUMNS)
)
_AGENT_COLUMN = re.compile(r"agent\d+_.+")


def is_summary_column(name: str) -> bool:
    """True for a column that summary.parquet fills itself (point fields, metrics, per-agent metrics)."""
    return name in SUMMARY_COLUMNS or _AGENT_COLUMN.fullmatch(name) is not None
