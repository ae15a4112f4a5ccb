"""Out-of-sample error of the packaged cost model: it was fitted on scenarios/calibration/ (three
robots in the basic scene for 180 s, the TUM frames with and without the frontend's local BA, the
EuRoC stereo clip); here it predicts every keyframe's stage times on another run, the default
two-agent scenario under `timing: measured` (each stage charged the CPU time the real code took).
Goal: median <= 15 %, 95th percentile <= 40 % per keyframe total. The keyframes that carried a burst
(a batch optimisation after a loop, a map rebuild) are reported apart from the steady ones. Timed
with per-thread CPU time, so other processes' load stays out of it; the load is reported."""

import os

import pytest

from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT
from simulator.system.cost_model import load_cost_model
from simulator.system.cost_validation import measured_run, validate

VALIDATION_SCENARIO = PROJECT_ROOT / "scenarios/basic_2agents.yaml"


@pytest.mark.bench
@pytest.mark.timeout(7200)  # a measured two-agent run: minutes of real SLAM work, more on a loaded machine
def test_cost_model_predicts_another_run(bench_report):
    model = load_cost_model()
    spec = load_scenario(VALIDATION_SCENARIO, overrides={"timing": "measured"})
    load_before = os.getloadavg()
    keyframes, frames = measured_run(spec)
    result = validate(model, keyframes, frames)
    total = result.keyframe_total
    bench_report("cost_model", {
        "calibration": [w["scenario"] for w in model.info.get("workload", [])],
        "calibrated": model.info.get("created"),
        "validation_run": spec.name,
        "keyframes": total.n,
        "frames": 0 if result.tracking is None else result.tracking.n,
        **result.to_json(),
        "goal": {"median": 0.15, "p95": 0.40},
        "loadavg_before": list(load_before),
        "loadavg_after": list(os.getloadavg()),
    })
    assert total.n > 100
