"""The standard pose-graph benchmarks (shared posegraphs/): the reference optima of their README, the loader
against GTSAM's readG2o, files without VERTEX lines, the g2o round trip and malformed input."""

import re

import gtsam
import numpy as np
import pytest

from simulator.errors import DataError
from simulator.slam.backend_config import RobustKernel
from simulator.slam.g2o_io import G2oEdge, read_g2o, write_g2o
from simulator.slam.pgo import PgoSettings, build_pose_graph, optimize_g2o
from simulator.slam.pose_graph import sigmas_information

FILES = ["intel.g2o", "manhattan.g2o", "city10000.g2o", "sphere2500.g2o", "parking-garage.g2o"]
REL_TOL = 1e-3  # the bar: within 0.1 % of the reference chi²


@pytest.fixture(scope="module")
def references(shared_data) -> dict[str, tuple[int, int, int, float]]:
    """file -> (dim, poses, edges, reference chi²), parsed from the data's own README table."""
    text = (shared_data / "posegraphs/README.md").read_text()
    rows = re.findall(r"^\| (\S+\.g2o)[^|]*\| (\d)D \| (\d+) \| (\d+) \| ([\d.]+) \|$", text, re.M)
    out = {name: (int(d), int(p), int(e), float(c)) for name, d, p, e, c in rows}
    assert sorted(out) == sorted(FILES)
    return out


@pytest.fixture(scope="module")
def graphs(shared_data):
    return {name: read_g2o(shared_data / "posegraphs" / name) for name in FILES}


class _Optima(dict):
    """file -> PgoResult of the plain optimisation, computed once per module run."""

    def __init__(self, graphs):
        super().__init__()
        self.graphs = graphs

    def __missing__(self, name):
        self[name] = optimize_g2o(self.graphs[name])
        return self[name]


@pytest.fixture(scope="module")
def optima(graphs):
    return _Optima(graphs)


@pytest.mark.parametrize("name", FILES)
def test_benchmark_reaches_reference_chi2(name, graphs, references, optima):
    dim, poses, edges, chi2_ref = references[name]
    g = graphs[name]
    assert (g.dim, len(g.nodes), len(g.edges)) == (dim, poses, edges)
    result = optima[name]
    assert result.stats.converged and 1 <= result.stats.iterations < 20
    assert result.chi2_initial > 10 * chi2_ref
    assert result.chi2 == pytest.approx(chi2_ref, rel=REL_TOL)


def test_m3500_diagonal_information_misses_the_optimum(graphs, references):
    # The control: the same graph with six (here three) standard deviations per factor, the marginal sigmas
    # sqrt(diag(Omega^-1)) that GTSAM's noiseModel().sigmas() gives and the pose graph stored before, lands
    # far from the reference when judged by the full information (68.9x, the figure).
    g = graphs["manhattan.g2o"]
    chi2_ref = references["manhattan.g2o"][3]
    diagonal = type(g)(g.dim, dict(g.vertices), source=g.source)
    diagonal.edges = [
        G2oEdge(e.i, e.j, e.measured, sigmas_information(np.sqrt(np.diag(np.linalg.inv(e.information)))), e.line) for e in g.edges
    ]
    poses = optimize_g2o(diagonal).poses
    full = build_pose_graph(g)
    values = gtsam.Values()
    for key, pose in poses.items():
        values.insert(key, gtsam.Pose2(pose[0, 2], pose[1, 2], np.arctan2(pose[1, 0], pose[0, 0])))
    graph, _ = full.full_graph()
    assert 2 * graph.error(values) > 50 * chi2_ref


@pytest.mark.parametrize("name", FILES)
def test_loader_agrees_with_gtsam_readg2o(name, graphs, shared_data):
    # Same factors as GTSAM's readG2o: its graph's error at our initial poses equals ours (information
    # permutation, quaternion normalisation, and the chaining of nodes without VERTEX lines).
    g = graphs[name]
    theirs, their_values = gtsam.readG2o(str(shared_data / "posegraphs" / name), g.dim == 3)
    ours = build_pose_graph(g)
    values = ours.current_values()
    ours_graph, order = ours.full_graph()
    between = gtsam.NonlinearFactorGraph()
    for pos, i in enumerate(order):
        if ours.specs[i].kind != "prior":
            between.add(ours_graph.at(pos))
    assert theirs.size() == between.size() == len(g.edges)
    assert between.error(values) == pytest.approx(theirs.error(values), rel=1e-9)
    if g.vertices:
        assert their_values.size() == len(g.vertices)
    else:  # readG2o chains 2D files without VERTEX lines: our initial poses are its initial values
        assert theirs.error(their_values) == pytest.approx(between.error(values), rel=1e-9)


@pytest.mark.parametrize("name", ["intel.g2o", "parking-garage.g2o"])
def test_without_vertex_lines_the_chained_start_reaches_the_optimum(name, shared_data, tmp_path, references):
    lines = (shared_data / "posegraphs" / name).read_text().splitlines()
    stripped = tmp_path / name
    stripped.write_text("\n".join(line for line in lines if not line.startswith("VERTEX")) + "\n")
    g = read_g2o(stripped)
    assert not g.vertices and len(g.nodes) == references[name][1]
    result = optimize_g2o(g)
    assert result.chi2 == pytest.approx(references[name][3], rel=REL_TOL)


@pytest.mark.parametrize("name", ["manhattan.g2o", "sphere2500.g2o"])
def test_written_graph_reads_back_at_the_optimum(name, graphs, optima, tmp_path):
    g = graphs[name]
    result = optima[name]
    out = tmp_path / "out.g2o"
    write_g2o(out, g, result.poses)
    back = read_g2o(out)
    assert sorted(back.vertices) == g.nodes and len(back.edges) == len(g.edges)
    for a, b in zip(g.edges[:50], back.edges[:50], strict=True):
        np.testing.assert_allclose(b.information, a.information, rtol=1e-12)
        np.testing.assert_allclose(b.measured, a.measured, atol=1e-12)
    again = optimize_g2o(back)
    assert again.chi2_initial == pytest.approx(result.chi2, rel=1e-9)
    assert again.stats.iterations <= 2


def test_robust_kernels_run_on_a_benchmark(graphs, references):
    # Intel has no wrong loops: GNC keeps every loop (weights 1) and lands on the reference optimum.
    result = optimize_g2o(graphs["intel.g2o"], PgoSettings(RobustKernel.GNC))
    assert result.stats.loop_weights and min(result.stats.loop_weights.values()) > 0.99
    assert result.stats.iterations > 0 and result.stats.converged
    assert result.chi2 == pytest.approx(references["intel.g2o"][3], rel=REL_TOL)
    cauchy = optimize_g2o(graphs["intel.g2o"], PgoSettings(RobustKernel.CAUCHY))
    assert cauchy.stats.error_after < 0.5 * cauchy.chi2  # the kernel discounts the largest residuals


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0\n", r"x\.g2o:2: EDGE_SE2 needs 11 values, got 10"),
        ("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 zero 1 0 0 1 0 1\n", r"x\.g2o:2: expected EDGE_SE2 values \(finite numbers\), got '1 0 zero"),
        ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 -1\n", r"x\.g2o:1: edge 0 1: information matrix is not positive definite"),
        ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nEDGE_SE3:QUAT 1 2" + " 0" * 28 + "\n", r"x\.g2o:2: EDGE_SE3:QUAT in a 2D"),
        ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nEDGE_SE2_XY 1 5 1 1 1 0 1\n", r"x\.g2o:2: unsupported record 'EDGE_SE2_XY'"),
        ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nEDGE_SE2 2 3 1 0 0 1 0 0 1 0 1\n", r"node 2 is not connected to node 0"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 0 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n", r"x\.g2o:2: duplicate vertex 0"),
        ("EDGE_SE2 0 0 1 0 0 1 0 0 1 0 1\n", r"x\.g2o:1: EDGE_SE2 from node 0 to itself"),
        ("VERTEX_SE2 0 0 nan 0\n", r"x\.g2o:1: expected VERTEX_SE2 values \(finite numbers\), got '0 nan 0'"),
        ("EDGE_SE2 0 18446744073709551616 1 0 0 1 0 0 1 0 1\n", r"x\.g2o:1: EDGE_SE2: id 18446744073709551616 outside"),
        ("VERTEX_SE2 x 0 0 0\n", r"x\.g2o:1: VERTEX_SE2: expected integer ids, got 'x'"),
        ("# nothing\n", r"x\.g2o: no VERTEX or EDGE lines"),
        ("VERTEX_SE2 0 0 0 0\n\x00", r"x\.g2o: a binary file"),
    ],
)
def test_malformed_g2o_is_refused_naming_file_and_line(tmp_path, text, message):
    path = tmp_path / "x.g2o"
    path.write_text(text)
    with pytest.raises(DataError, match=message):
        read_g2o(path)
