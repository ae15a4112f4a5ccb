"""Fuzzing g2o files: a mutated graph either loads and optimises to a finite chi², or is one DataError line
naming the file (never a traceback from the parser, numpy or GTSAM)."""

import math
import tempfile
from pathlib import Path

from hypothesis import event, given
from hypothesis import strategies as st

from simulator.errors import DataError
from simulator.slam.g2o_io import read_g2o
from simulator.slam.pgo import optimize_g2o
from tests.fuzz.strategies import EXTREME_FLOATS, EXTREME_INTS, fuzz_settings

VALID_2D = [
    "VERTEX_SE2 0 0 0 0",
    "VERTEX_SE2 1 1 0 0.1",
    "VERTEX_SE2 2 2 0.1 0.2",
    "EDGE_SE2 0 1 1 0 0.1 100 0 0 100 0 400",
    "EDGE_SE2 1 2 1 0.1 0.1 100 5 0 100 0 400",
    "EDGE_SE2 2 0 -2 -0.2 -0.2 50 0 0 50 0 200",
]
VALID_3D = [
    "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1",
    "VERTEX_SE3:QUAT 1 1 0 0 0 0 0.05 0.9987",
    "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0.05 0.9987 100 0 0 0 0 0 100 0 0 0 0 100 0 0 0 400 0 0 400 0 400",
    "EDGE_SE3:QUAT 1 0 -1 0 0 0 0 -0.05 0.9987 100 0 0 0 0 0 100 0 0 0 0 100 0 0 0 400 0 0 400 0 400",
]
tokens = st.one_of(
    st.integers(-3, 5).map(str),
    st.sampled_from([str(v) for v in EXTREME_INTS + EXTREME_FLOATS]),
    st.floats().map(repr),
    st.sampled_from(["", "x", "1e400", "-0", "nan", "inf", "1e-300", "1e300", "EDGE_SE2", "VERTEX_SE3:QUAT", "#"]),
)


@st.composite
def mutated(draw: st.DrawFn) -> str:
    lines = list(draw(st.sampled_from([VALID_2D, VALID_3D])))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        fields = lines[i].split()
        if not fields:
            continue
        action = draw(st.sampled_from(["token", "drop_field", "drop_line", "duplicate", "swap_tag"]))
        if action == "token":
            fields[draw(st.integers(0, len(fields) - 1))] = draw(tokens)
        elif action == "drop_field":
            del fields[draw(st.integers(0, len(fields) - 1))]
        elif action == "drop_line":
            fields = []
        elif action == "duplicate":
            lines.append(lines[i])
        else:
            fields[0] = draw(st.sampled_from(["EDGE_SE2", "EDGE_SE3:QUAT", "VERTEX_SE2", "FIX", "EDGE_XY"]))
        lines[i] = " ".join(fields)
    return "\n".join(lines) + "\n"


@fuzz_settings(200)
@given(mutated())
def test_mutated_g2o_optimises_or_names_the_file(text):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "g.g2o"
        path.write_text(text)
        try:
            result = optimize_g2o(read_g2o(path))
        except DataError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(path)), str(exc)
            event("refused")
            return
    event("optimised")
    assert math.isfinite(result.chi2) and result.chi2 >= 0
    assert all(math.isfinite(float(v)) for pose in result.poses.values() for v in pose.ravel())
