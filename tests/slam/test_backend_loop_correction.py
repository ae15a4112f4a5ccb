"""When an accepted loop makes the backend re-optimise the whole graph (`BackendConfig.batch_after_loop`):
a significant loop (chi² under the current estimate, with its own information, above the chi² quantile
of its dimension) restarts from a batch; a loop the estimate already satisfies goes into iSAM2."""

import numpy as np
import pytest

import simulator.slam.pose_graph as pose_graph
from simulator.slam.backend import CloudBackend, LoopCorrection, chi2_bound
from simulator.slam.backend_config import BackendConfig, LoopBatch
from tests.slam.test_backend_pipeline import CFG, _drifting_run, frames, kf, voc  # noqa: F401 (fixtures)

# fixed loop sigmas (0.02 rad, 0.05 m): with exact edge poses the loops fit, with 4 mm/frame drift they do not
FIXED = dict(CFG, loop_information="fixed")


@pytest.fixture
def chi2_seen(monkeypatch):
    """Every factor_chi2 answer, in call order."""
    seen: list[list[float]] = []
    original = pose_graph.PoseGraph.factor_chi2

    def spy(self, indices):
        out = original(self, indices)
        seen.append(out)
        return out

    monkeypatch.setattr(pose_graph.PoseGraph, "factor_chi2", spy)
    return seen


def _exact_run(be: CloudBackend, frames) -> list:  # noqa: F811
    origin = frames[0][2]
    return [be.process(kf(frames, i, 0, origin)) for i in sorted(frames)]


def _assert_rule_followed(reports: list, seen: list[list[float]]) -> None:
    """Batch exactly when some new loop's chi² is above the 0.99 quantile of chi²(6) (16.81)."""
    with_loops = [r for r in reports if r.correction is not None]
    assert len(with_loops) == len(seen) and with_loops
    bound = chi2_bound(6, 0.99)
    assert bound == pytest.approx(16.812, abs=1e-3)
    for report, chi2 in zip(with_loops, seen, strict=True):
        assert len(chi2) == report.intra_accepted + report.inter_accepted
        batch = max(chi2) > bound
        assert report.correction is (LoopCorrection.BATCH if batch else LoopCorrection.INCREMENTAL)
        assert report.work.batch_optimization is batch
        assert ("batch_optimization" in report.stages) is batch and ("graph_update" in report.stages) is not batch


def test_loops_that_fit_the_estimate_go_into_isam2(frames, voc, chi2_seen):  # noqa: F811
    reports = _exact_run(CloudBackend(BackendConfig(**FIXED), voc), frames)
    _assert_rule_followed(reports, chi2_seen)
    corrections = [r.correction for r in reports if r.correction]
    # exact edge poses: most loops fit (a few do not, by the PnP's own error against the depth noise)
    incremental = corrections.count(LoopCorrection.INCREMENTAL)
    assert len(corrections) > 5 and incremental >= 2 * len(corrections) / 3


def test_a_loop_that_corrects_drift_restarts_from_a_batch(frames, voc, chi2_seen):  # noqa: F811
    be = CloudBackend(BackendConfig(**FIXED), voc)
    reports = _drifting_run(be, frames)
    _assert_rule_followed(reports, chi2_seen)
    corrections = [r.correction for r in reports if r.correction]
    assert corrections[0] is LoopCorrection.BATCH  # 20+ cm of drift against 5 cm sigmas
    # the loops correct the drift as much as a batch after every loop does
    every = CloudBackend(BackendConfig(**FIXED, batch_after_loop=LoopBatch.EVERY_LOOP), voc)
    _drifting_run(every, frames)
    origin = frames[0][2]
    last = sorted(frames)[-5:]

    def error_m(backend: CloudBackend) -> float:
        poses = backend.optimized_poses(0)
        return float(np.mean([np.linalg.norm(poses[i][1][:3, 3] - (np.linalg.inv(origin) @ frames[i][2])[:3, 3])
                              for i in last]))

    assert error_m(be) < 0.9 * np.mean([0.004 * i for i in last])  # the drift the edge reported
    assert error_m(be) == pytest.approx(error_m(every), rel=0.02)


@pytest.mark.parametrize(("rule", "expected"), [(LoopBatch.EVERY_LOOP, LoopCorrection.BATCH),
                                                (LoopBatch.NEVER, LoopCorrection.INCREMENTAL)])
def test_every_loop_and_never_ignore_the_test(frames, voc, chi2_seen, rule, expected):  # noqa: F811
    reports = _drifting_run(CloudBackend(BackendConfig(**FIXED, batch_after_loop=rule), voc), frames)
    corrections = [r.correction for r in reports if r.correction]
    assert corrections and all(c is expected for c in corrections) and not chi2_seen
    assert all(r.work.batch_optimization is (expected is LoopCorrection.BATCH) for r in reports if r.correction)
