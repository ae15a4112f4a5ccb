"""g2o pose-graph files, read as GTSAM's `readG2o` reads them, and written back with optimised poses.

Lines (one record each; `#` starts a comment line; `FIX id` lines are accepted and ignored, the caller
fixes the gauge itself):

    VERTEX_SE2 id x y theta
    EDGE_SE2 i j dx dy dtheta  I11 I12 I13 I22 I23 I33
    VERTEX_SE3:QUAT id x y z qx qy qz qw
    EDGE_SE3:QUAT i j dx dy dz qx qy qz qw  I11 I12 ... I16 I22 ... I66   (21 values)

The information matrix is the upper triangle, row by row. EDGE_SE2's order (x, y, theta) is GTSAM's
Pose2 tangent order. EDGE_SE3:QUAT's order (translation, rotation) is permuted to GTSAM's (rotation,
translation), and its rotation block is taken as information on the rotation vector, as GTSAM's readG2o
does (g2o itself means the quaternion's vector part, about half the angle, so g2o reports other 3D chi²
values). Quaternions are normalised. A file is 2D or 3D, not both; any other VERTEX_/EDGE_ type is
refused rather than silently dropped.

Initial values (`G2oGraph.initial_poses`), one rule for every file: a node's VERTEX line if it has one;
nodes without one are chained from the edges in file order (GTSAM's load2D rule: the first edge's first
node at the identity when no node is known, then Z composed onto, or inverted back from, the known end),
repeated until every node connected to a known one has a value.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from simulator.errors import DataError
from simulator.input_files import finite_numbers, text_lines

WRITTEN_BY = "# written by slamsim pgo"  # first line of every file `write_g2o` writes
MAX_ID = 1 << 63  # GTSAM keys are 64-bit unsigned; keep ids well inside
MAX_G2O_BYTES = 1 << 30  # the largest graphs in use are tens of MB (city10000: 1.7 MB)

_VERTEX = {"VERTEX_SE2": (2, 3), "VERTEX_SE3:QUAT": (3, 7)}  # tag -> (dim, numbers after the id)
_EDGE = {"EDGE_SE2": (2, 3, 6), "EDGE_SE3:QUAT": (3, 7, 21)}  # tag -> (dim, measurement, information)
_IGNORED = {"FIX"}
# g2o's 3D order is (t, r); GTSAM's tangent is (r, t): information_gtsam = M[_PERM][:, _PERM]
_PERM_SE3 = np.array([3, 4, 5, 0, 1, 2])


@dataclass(frozen=True, eq=False)
class G2oEdge:
    i: int
    j: int
    measured: np.ndarray  # homogeneous Z_ij = T_i^-1 T_j (3x3 in 2D, 4x4 in 3D)
    information: np.ndarray  # GTSAM tangent order: (x, y, theta) in 2D, (rotation, translation) in 3D
    line: int  # 1-based line in the file, for messages


@dataclass
class G2oGraph:
    dim: int  # 2 or 3
    vertices: dict[int, np.ndarray] = field(default_factory=dict)  # VERTEX lines: id -> homogeneous pose
    edges: list[G2oEdge] = field(default_factory=list)
    source: str = ""

    @property
    def nodes(self) -> list[int]:
        ids = set(self.vertices)
        for e in self.edges:
            ids.update((e.i, e.j))
        return sorted(ids)

    def initial_poses(self) -> dict[int, np.ndarray]:
        """Every node's initial pose by the module's rule; DataError if a node is connected to no known one."""
        poses = dict(self.vertices)
        if not poses and self.edges:
            poses[self.edges[0].i] = np.eye(self.dim + 1)
        pending = [e for e in self.edges if e.i not in poses or e.j not in poses]
        while pending:
            left = []
            for e in pending:
                if e.i in poses and e.j not in poses:
                    poses[e.j] = poses[e.i] @ e.measured
                elif e.j in poses and e.i not in poses:
                    poses[e.i] = poses[e.j] @ _inverse(e.measured)
                elif e.i not in poses:
                    left.append(e)
            if len(left) == len(pending):
                e = left[0]
                raise DataError(f"{self.source}: nodes {e.i} and {e.j} (line {e.line}) connect to no node with a pose")
            pending = left
        unreached = [n for n in self.nodes if n not in poses]
        if unreached:
            raise DataError(f"{self.source}: node {unreached[0]} has neither a VERTEX line nor an edge")
        return poses

    def check_connected(self) -> None:
        """DataError unless every node is joined to the first one by edges (else the optimum is not unique)."""
        nodes = self.nodes
        if not nodes:
            raise DataError(f"{self.source}: no VERTEX or EDGE lines")
        parent = {n: n for n in nodes}

        def find(n: int) -> int:
            while parent[n] != n:
                parent[n] = parent[parent[n]]
                n = parent[n]
            return n

        for e in self.edges:
            parent[find(e.i)] = find(e.j)
        root = find(nodes[0])
        loose = next((n for n in nodes if find(n) != root), None)
        if loose is not None:
            raise DataError(f"{self.source}: node {loose} is not connected to node {nodes[0]} by any edge")


def _inverse(t: np.ndarray) -> np.ndarray:
    out = np.eye(len(t))
    r = t[:-1, :-1]
    out[:-1, :-1] = r.T
    out[:-1, -1] = -r.T @ t[:-1, -1]
    return out


def se2_matrices(xyt: np.ndarray) -> np.ndarray:
    """(N, 3) x y theta -> (N, 3, 3) homogeneous."""
    c, s = np.cos(xyt[:, 2]), np.sin(xyt[:, 2])
    out = np.zeros((len(xyt), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = c, -s, xyt[:, 0]
    out[:, 1, 0], out[:, 1, 1], out[:, 1, 2] = s, c, xyt[:, 1]
    out[:, 2, 2] = 1.0
    return out


def se3_matrices(xyzq: np.ndarray) -> np.ndarray:
    """(N, 7) x y z qx qy qz qw -> (N, 4, 4) homogeneous (quaternions normalised, none may be zero)."""
    q = xyzq[:, 3:] / np.linalg.norm(xyzq[:, 3:], axis=1, keepdims=True)
    x, y, z, w = q.T
    out = np.zeros((len(xyzq), 4, 4))
    out[:, 0, :3] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1)
    out[:, 1, :3] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1)
    out[:, 2, :3] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1)
    out[:, :3, 3] = xyzq[:, :3]
    out[:, 3, 3] = 1.0
    return out


@dataclass
class _Rows:
    """The numbers of one record type, gathered before the vectorised conversion."""

    lines: list[int] = field(default_factory=list)
    ids: list[list[int]] = field(default_factory=list)
    nums: list[list[float]] = field(default_factory=list)


def _gather(path: Path) -> tuple[int, _Rows, _Rows]:
    """Split the file into vertex and edge rows, checking tags, counts and numbers line by line."""
    dim = 0
    vertices, edges = _Rows(), _Rows()
    for lineno, line in text_lines(path, error=DataError, max_bytes=MAX_G2O_BYTES, comment="#"):
        fields = line.split()
        if fields[0] in _IGNORED:
            continue
        tag, where = fields[0], f"{path}:{lineno}"
        if tag in _VERTEX:
            tag_dim, count = _VERTEX[tag]
            n_ids, rows = 1, vertices
        elif tag in _EDGE:
            tag_dim, count, n_info = _EDGE[tag]
            n_ids, rows, count = 2, edges, count + n_info
        else:
            raise DataError(f"{where}: unsupported record {tag!r} (EDGE_SE2, EDGE_SE3:QUAT, VERTEX_* only)")
        if dim and dim != tag_dim:
            raise DataError(f"{where}: {tag} in a {dim}D file (2D and 3D records cannot be mixed)")
        dim = tag_dim
        if len(fields) != 1 + n_ids + count:
            raise DataError(f"{where}: {tag} needs {n_ids + count} values, got {len(fields) - 1}")
        try:
            ids = [int(v) for v in fields[1 : 1 + n_ids]]
        except ValueError:
            raise DataError(f"{where}: {tag}: expected integer ids, got {' '.join(fields[1 : 1 + n_ids])!r}") from None
        nums = finite_numbers(fields[1 + n_ids :], where, f"{tag} values", error=DataError)
        if min(ids) < 0 or max(ids) >= MAX_ID:
            bad = min(ids) if min(ids) < 0 else max(ids)
            raise DataError(f"{where}: {tag}: id {bad} outside [0, 2^63)")
        if n_ids == 2 and ids[0] == ids[1]:
            raise DataError(f"{where}: {tag} from node {ids[0]} to itself")
        if dim == 3 and not any(nums[3:7]):
            raise DataError(f"{where}: {tag}: zero quaternion")
        rows.lines.append(lineno)
        rows.ids.append(ids)
        rows.nums.append(nums)
    if dim == 0:
        raise DataError(f"{path}: no VERTEX or EDGE lines")
    return dim, vertices, edges


def read_g2o(path: Path) -> G2oGraph:
    """Parse a 2D or 3D g2o file (DataError naming file, line and value on anything malformed)."""
    path = Path(path)
    dim, vrows, erows = _gather(path)
    to_matrices = se2_matrices if dim == 2 else se3_matrices
    n_pose, n = (3, 3) if dim == 2 else (7, 6)
    graph = G2oGraph(dim=dim, source=str(path))
    if vrows.lines:
        v_pose = to_matrices(np.array(vrows.nums))
        for lineno, (key,), pose in zip(vrows.lines, vrows.ids, v_pose, strict=True):
            if key in graph.vertices:
                raise DataError(f"{path}:{lineno}: duplicate vertex {key}")
            graph.vertices[key] = pose
    if erows.lines:
        nums = np.array(erows.nums)
        e_pose = to_matrices(nums[:, :n_pose])
        info = np.zeros((len(nums), n, n))
        iu = np.triu_indices(n)
        info[:, iu[0], iu[1]] = nums[:, n_pose:]
        info = info + np.triu(info, 1).transpose(0, 2, 1)
        if dim == 3:
            info = info[:, _PERM_SE3][:, :, _PERM_SE3]
        bad = ~_positive_definite(info)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            i, j = erows.ids[k]
            raise DataError(f"{path}:{erows.lines[k]}: edge {i} {j}: information matrix is not positive definite")
        graph.edges = [
            G2oEdge(i, j, z, m, lineno)
            for lineno, (i, j), z, m in zip(erows.lines, erows.ids, e_pose, info, strict=True)
        ]
    graph.check_connected()
    return graph


def _positive_definite(m: np.ndarray) -> np.ndarray:
    """(N,) bool: is each of the stacked symmetric matrices positive definite?"""
    try:
        np.linalg.cholesky(m)
        return np.ones(len(m), dtype=bool)
    except np.linalg.LinAlgError:
        return np.array([np.all(np.linalg.eigvalsh(x) > 0) for x in m], dtype=bool)


def _fmt(values: np.ndarray | list[float]) -> str:
    return " ".join(repr(float(v)) for v in values)


def _quaternion_xyzw(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix, w >= 0 (Shepperd's method)."""
    tr = float(np.trace(r))
    candidates = [tr, r[0, 0], r[1, 1], r[2, 2]]
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * math.sqrt(max(tr + 1.0, 0.0))
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[m, m], 0.0))
        q = [0.0, 0.0, 0.0, (r[m, j] - r[j, m]) / s]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[m] = (r[m, i] + r[i, m]) / s
    out = np.array(q)
    return -out if out[3] < 0 else out


def _pose_fields(dim: int, t: np.ndarray) -> list[float]:
    if dim == 2:
        return [t[0, 2], t[1, 2], math.atan2(t[1, 0], t[0, 0])]
    return [*t[:3, 3], *_quaternion_xyzw(t[:3, :3])]


def write_g2o(path: Path, graph: G2oGraph, poses: dict[int, np.ndarray], note: str = "") -> None:
    """The graph's edges with `poses` as VERTEX lines (exact round trip: floats written with repr)."""
    vtag, etag = ("VERTEX_SE2", "EDGE_SE2") if graph.dim == 2 else ("VERTEX_SE3:QUAT", "EDGE_SE3:QUAT")
    n = 3 if graph.dim == 2 else 6
    iu = np.triu_indices(n)
    inverse_perm = np.argsort(_PERM_SE3)
    lines = [WRITTEN_BY + (f": {note}" if note else "")]
    for key in sorted(poses):
        lines.append(f"{vtag} {key} {_fmt(_pose_fields(graph.dim, poses[key]))}")
    for e in graph.edges:
        info = e.information if graph.dim == 2 else e.information[np.ix_(inverse_perm, inverse_perm)]
        lines.append(f"{etag} {e.i} {e.j} {_fmt(_pose_fields(graph.dim, e.measured))} {_fmt(info[iu])}")
    Path(path).write_text("\n".join(lines) + "\n")


def is_written_by_pgo(path: Path) -> bool:
    """Did `write_g2o` write this file (its first line)?"""
    try:
        with Path(path).open("r", encoding="utf-8", errors="replace") as f:
            return f.readline().startswith(WRITTEN_BY)
    except OSError:
        return False
