"""The cost model: one fit per stage, its quality stored, costs that grow with the work, and a
`slamsim calibrate` that writes outside the package."""

import hashlib
import json
import socket

import numpy as np
import pytest

from simulator.cli.cmd_calibrate import default_out
from simulator.cli.main import main
from simulator.code_digest import PACKAGE_DIR
from simulator.errors import DataError
from simulator.paths import results_dir
from simulator.slam.stage_log import Stage
from simulator.system.calibration import fit_stage, load_samples, merge_samples
from simulator.system.calibration_workload import StageSample
from simulator.system.cost_model import DEFAULT_CALIBRATION, TRACKING, CostModel, load_cost_model


def _package_digest() -> str:
    h = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            h.update(path.as_posix().encode() + path.read_bytes())
    return h.hexdigest()


def test_a_stage_fit_recovers_its_coefficients_and_reports_its_quality():
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(200):
        nodes = int(rng.integers(10, 2000))
        iterations = int(rng.integers(1, 20))
        seconds = 1e-3 + 2e-6 * nodes * iterations
        samples.append(StageSample("batch", {"calls": 1, "node_iterations": nodes * iterations}, seconds))
    cost = fit_stage(samples)
    assert cost.coefficients_s == pytest.approx({"calls": 1e-3, "node_iterations": 2e-6}, rel=1e-6)
    assert cost.fit is not None and cost.fit.samples == 200 and cost.fit.r2 == pytest.approx(1.0)
    assert cost.fit.median_rel_error < 1e-6 and cost.fit.p95_rel_error < 1e-6


def test_a_product_term_prices_work_whose_unit_cost_grows_with_the_graph():
    # an iSAM2 step: each re-eliminated variable costs 20 us plus 0.2 us per node of the graph
    rng = np.random.default_rng(1)
    samples = []
    for _ in range(200):
        nodes, reeliminated = int(rng.integers(10, 1500)), int(rng.integers(1, 60))
        work = {"calls": 1, "graph_nodes": nodes, "variables_reeliminated": reeliminated}
        samples.append(StageSample("graph_update", work, 2e-4 + 2e-5 * reeliminated + 2e-7 * reeliminated * nodes))
    linear = fit_stage(samples)
    cost = fit_stage(samples, ("variables_reeliminated*graph_nodes",))
    assert cost.coefficients_s == pytest.approx(
        {"calls": 2e-4, "variables_reeliminated": 2e-5, "variables_reeliminated*graph_nodes": 2e-7}, rel=1e-6)
    assert cost.fit.p95_rel_error < 1e-6 < linear.fit.p95_rel_error  # type: ignore[union-attr]
    model = CostModel({"graph_update": cost})
    assert model.seconds("graph_update", {"calls": 1, "graph_nodes": 1000, "variables_reeliminated": 50}) == (
        pytest.approx(2e-4 + 1e-3 + 1e-2))


def test_samples_timed_in_separate_processes_fit_together():
    a = ([StageSample("insert", {"calls": 1, "descriptors": 100}, 1e-3)], {"workload": [{"scenario": "a"}],
                                                                            "machine_load": {"wall_s": 1}})
    b = ([StageSample("insert", {"calls": 1, "descriptors": 300}, 2e-3)], {"workload": [{"scenario": "b"}],
                                                                            "machine_load": {"wall_s": 2}})
    samples, info = merge_samples([a, b])
    assert [s.work["descriptors"] for s in samples] == [100, 300]
    assert [w["scenario"] for w in info["workload"]] == ["a", "b"]
    assert info["machine_load"] == [{"wall_s": 1}, {"wall_s": 2}]
    assert fit_stage(samples).coefficients_s == pytest.approx({"calls": 5e-4, "descriptors": 5e-6})


def _stage(model: CostModel, stage: str, **work: float) -> float:
    return model.seconds(stage, {"calls": 1.0, **work})


def test_the_packaged_calibration_prices_every_stage_with_its_fit_quality():
    model = load_cost_model()
    repriced = set(model.info.get("repriced_without_fit", []))  # scaled by hand after a code change, named
    for stage in (TRACKING, "encode", "decode", *(str(s) for s in Stage)):
        assert stage in model.stages, stage
        fit = model.stages[stage].fit
        if stage in repriced:
            assert fit is None and stage in model.notes, stage
            continue
        assert fit is not None and fit.samples > 0 and np.isfinite([fit.r2, fit.median_rel_error]).all()
    loads = model.info["machine_load"]  # one per calibration process whose timed calls were fitted together
    assert model.info["workload"] and all(m["process_over_thread_cpu"] < 1.2 for m in
                                          (loads if isinstance(loads, list) else [loads]))


def test_calibrated_backend_cost_rises_with_graph_size_and_with_loop_verification():
    model = load_cost_model()
    small = dict(nodes=100, factors=120, iterations=5, node_iterations=500, factor_iterations=600)
    large = dict(nodes=2000, factors=2400, iterations=5, node_iterations=10000, factor_iterations=12000)
    assert _stage(model, Stage.BATCH_OPTIMIZATION, **large) > 2 * _stage(model, Stage.BATCH_OPTIMIZATION, **small)
    # an iSAM2 step re-eliminating the same 60 variables costs more in a larger graph (QR on larger cliques)
    step = dict(new_factors=7, new_values=1, variables_reeliminated=60, variables_relinearized=7)
    assert _stage(model, Stage.GRAPH_UPDATE, graph_nodes=1000, **step) > 1.5 * _stage(
        model, Stage.GRAPH_UPDATE, graph_nodes=100, **step)
    query = dict(bow_words=300, bow_postings=20_000, candidates_scored=200, database_entries=200)
    bigger = dict(bow_words=300, bow_postings=200_000, candidates_scored=2000, database_entries=2000)
    assert _stage(model, Stage.LOOP_QUERY, **bigger) > _stage(model, Stage.LOOP_QUERY, **query)
    one = dict(query_descriptors=1000, candidate_descriptors=1000, descriptor_pairs=8000, matches=200,
               ransac_iterations=60, pnp_inliers=120)
    assert model.seconds(Stage.LOOP_VERIFY, {"calls": 3.0, **{k: 3.0 * v for k, v in one.items()}}) > 0.003
    assert _stage(model, Stage.MAP_REBUILD, keyframes_reintegrated=1000, scan_rays=640_000, cells=10**6,
                  keyframes_checked=1000, agents_rebuilt=1) > _stage(model, Stage.GRID_UPDATE, scan_rays=640,
                                                                     cells=1000)


def test_a_stage_the_calibration_never_saw_is_an_error_naming_it():
    with pytest.raises(DataError, match="no cost for stage 'local_ba'"):
        load_cost_model().seconds("local_ba", {"calls": 1.0})


def test_an_old_calibration_file_is_refused_with_its_format(tmp_path):
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"tracking": {"intercept_s": 0.0, "coefficients_s": {}}}))
    with pytest.raises(DataError, match="not a slamsim-calibration/2 file"):
        load_cost_model(old)


def test_calibrate_writes_outside_the_package_and_leaves_it_unchanged(shared_data, tmp_path, capsys):
    assert default_out() == results_dir() / "calibration" / f"{socket.gethostname()}.json"
    before = _package_digest()
    out = tmp_path / "here.json"
    code = main(["calibrate", str(shared_data / "tum/fr1_desk_9"), "--out", str(out), "--repeats", "1"])
    assert code == 0 and _package_digest() == before
    model = load_cost_model(out)
    assert model.stages[TRACKING].fit.samples == 9  # type: ignore[union-attr]
    assert "wrote" in capsys.readouterr().out
    # the timed calls are kept beside it: a re-fit from them, without timing, gives the same constants
    refit = tmp_path / "refit.json"
    assert main(["calibrate", "--refit", str(out.with_suffix(".samples.parquet")), "--out", str(refit)]) == 0
    assert {k: c.coefficients_s for k, c in load_cost_model(refit).stages.items()} == {
        k: c.coefficients_s for k, c in model.stages.items()}
    # a part timed apart (here: split off the same calls) fits with the other parts' calls to the same model
    samples = out.with_suffix(".samples.parquet")
    front, rest = tmp_path / "front.json", tmp_path / "rest.json"
    assert main(["calibrate", "--refit", str(samples), "--parts", "tracking", "--out", str(front)]) == 0
    assert main(["calibrate", "--refit", str(samples), "--parts", "codecs", "backend", "--out", str(rest)]) == 0
    kept, info = load_samples(front.with_suffix(".samples.parquet"))
    assert {s.stage for s in kept} == {TRACKING} and info["workload"][0]["parts"] == ["tracking"]
    joined = tmp_path / "joined.json"
    assert main(["calibrate", "--refit", str(front.with_suffix(".samples.parquet")),
                 str(rest.with_suffix(".samples.parquet")), "--out", str(joined)]) == 0
    assert {k: c.coefficients_s for k, c in load_cost_model(joined).stages.items()} == {
        k: c.coefficients_s for k, c in model.stages.items()}
    assert main(["calibrate", str(shared_data / "tum/fr1_desk_9"), "--out", str(DEFAULT_CALIBRATION)]) == 2
    assert "does not write into its own package" in capsys.readouterr().err
    assert _package_digest() == before


def test_a_run_records_its_calibration_and_a_sweep_reruns_a_point_once_it_changes(shared_data, tmp_path):
    from simulator.experiment.sweep import load_sweep
    from simulator.experiment.sweep_runner import run_sweep

    calibration = tmp_path / "mine.json"
    calibration.write_text(DEFAULT_CALIBRATION.read_text())
    (tmp_path / "desk.yaml").write_text(
        f"name: desk\nsource: tum\nduration_s: 0.3\ndrain_s: 2\ntum: {{sequences: [{shared_data}/tum/fr1_desk_9]}}\n"
        f"timing: {{model: {calibration}}}\n"
        f"backend: {{vocabulary: {{dbow2_path: {shared_data}/vocabulary/small_voc.yml.gz}}}}\n"
    )
    (tmp_path / "sweep.yaml").write_text("name: cal\nbase: desk.yaml\naxes: {edge.speed: [1.0]}\n")

    def run():
        return run_sweep(load_sweep(tmp_path / "sweep.yaml"), out_dir=tmp_path / "out")

    first = run()
    assert (first.executed, first.skipped) == (1, 0)
    record = json.loads(next((tmp_path / "out/runs").glob("*/run.json")).read_text())
    assert record["calibration"] == {"path": str(calibration), "digest": load_cost_model(calibration).digest()}
    assert (run().executed, run().skipped) == (0, 1)  # same code, same calibration: reused
    data = json.loads(calibration.read_text())
    tracking = data["stages"][TRACKING]["coefficients_s"]
    data["stages"][TRACKING]["coefficients_s"] = {k: 2 * v for k, v in tracking.items()}  # re-calibrated
    calibration.write_text(json.dumps(data))
    assert run().executed == 1
