"""Out-of-sample validation of a cost model: run a scenario it was not fitted on under `timing:
measured` (every stage charged the CPU time the real code took), then predict each keyframe's stage
times from its work counts and compare.

Bursty work (a batch optimisation after a loop, a map rebuild) is priced from its own counts (nodes,
factors and iterations the real optimiser reported; keyframes re-integrated), so a burst is predicted
from the size of the burst, not smoothed over keyframes; the keyframes that carried one are reported
apart so the error on them is visible.
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simulator.slam.stage_log import Stage
from simulator.system.cloud_server import KeyframeStages
from simulator.system.cost_model import FLOOR_S, TRACKING, CostModel, tracking_work

BURSTS = (str(Stage.BATCH_OPTIMIZATION), str(Stage.BATCH_GNC), str(Stage.MAP_REBUILD))


@dataclass(frozen=True)
class Errors:
    """Relative errors |predicted - measured| / measured of a set of calls."""

    n: int
    median: float | None
    p95: float | None
    measured_total_s: float
    predicted_total_s: float

    @classmethod
    def of(cls, predicted: list[float], measured: list[float]) -> "Errors":
        p, m = np.asarray(predicted, dtype=np.float64), np.asarray(measured, dtype=np.float64)
        if not m.size:
            return cls(0, None, None, 0.0, 0.0)
        rel = np.abs(p - m) / np.maximum(m, FLOOR_S)
        return cls(int(m.size), float(np.median(rel)), float(np.percentile(rel, 95)), float(m.sum()), float(p.sum()))

    def to_json(self) -> dict[str, Any]:
        return dict(vars(self))


@dataclass
class Validation:
    keyframe_total: Errors  # per keyframe: decode + insert + every backend stage
    bursty_keyframes: Errors  # the keyframes that carried a batch optimisation or a map rebuild
    steady_keyframes: Errors
    stages: dict[str, Errors] = field(default_factory=dict)
    tracking: Errors | None = None  # per frame

    def to_json(self) -> dict[str, Any]:
        return {
            "keyframe_total": self.keyframe_total.to_json(),
            "bursty_keyframes": self.bursty_keyframes.to_json(),
            "steady_keyframes": self.steady_keyframes.to_json(),
            "stages": {k: v.to_json() for k, v in sorted(self.stages.items())},
            "tracking": None if self.tracking is None else self.tracking.to_json(),
        }


def validate(
    model: CostModel, keyframes: list[KeyframeStages], frames: list[tuple[dict[str, float], float]] | None = None
) -> Validation:
    """`keyframes`: measured stages per keyframe (BackendHost.keyframe_stages); `frames`: (tracking work,
    measured seconds) per frame."""
    totals: dict[str, tuple[list[float], list[float]]] = {"all": ([], []), "bursty": ([], []), "steady": ([], [])}
    per_stage: dict[str, tuple[list[float], list[float]]] = {}
    for kf in keyframes:
        predicted = measured = 0.0
        for stage, run in kf.stages.items():
            p = model.seconds(stage, {k: float(v) for k, v in run.work.items()})
            predicted += p
            measured += run.cpu_s
            pairs = per_stage.setdefault(stage, ([], []))
            pairs[0].append(p)
            pairs[1].append(run.cpu_s)
        kind = "bursty" if any(s in kf.stages for s in BURSTS) else "steady"
        for key in ("all", kind):
            totals[key][0].append(predicted)
            totals[key][1].append(measured)
    tracking = None
    if frames:
        tracking = Errors.of([model.seconds(TRACKING, tracking_work(w)) for w, _ in frames], [s for _, s in frames])
    return Validation(
        keyframe_total=Errors.of(*totals["all"]),
        bursty_keyframes=Errors.of(*totals["bursty"]),
        steady_keyframes=Errors.of(*totals["steady"]),
        stages={k: Errors.of(*v) for k, v in per_stage.items()},
        tracking=tracking,
    )


def measured_run(spec: Any) -> tuple[list[KeyframeStages], list[tuple[dict[str, float], float]]]:
    """Run `spec` (a SystemSpec with `timing: measured`) and return every keyframe's measured stages and
    every frame's tracking work and measured time."""
    from simulator.system.replay_cache import frontend_replays
    from simulator.system.run_vocabulary import run_vocabulary
    from simulator.system.slam_run import SlamRun, seeded_frontend_config, sequence_dirs

    if not spec.timing.measured:
        raise ValueError(f"{spec.name}: validation needs timing: measured")
    dirs = sequence_dirs(spec, None)
    run = SlamRun(spec, frontend_replays(dirs, seeded_frontend_config(spec)), run_vocabulary(spec, dirs))
    run.run()
    hosts = list(dict.fromkeys(run.hosts.values()))
    return [k for h in hosts for k in h.keyframe_stages], [f for a in run.agents for f in a.frame_work]
