"""`slamsim pgo`: prints chi², iterations and times, writes the optimised graph, refuses bad input and foreign files."""

import re

from simulator.cli.main import main
from simulator.slam.g2o_io import read_g2o


def test_pgo_optimises_writes_and_rewrites_its_own_output(shared_data, tmp_path, capsys):
    out = tmp_path / "sub" / "intel.opt.g2o"
    assert main(["pgo", str(shared_data / "posegraphs/intel.g2o"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "intel.g2o: 2D, 1728 poses, 2512 edges; initial poses from VERTEX lines" in text
    chi2 = float(re.search(r"chi2 \S+ -> ([\d.]+), (\d+) LM iterations \(converged\)", text).group(1))
    assert abs(chi2 - 45.0042) < 45.0042e-3
    assert re.search(r"time: load [\d.]+ s, build [\d.]+ s, optimise [\d.]+ s", text)
    back = read_g2o(out)
    assert len(back.vertices) == 1728 and len(back.edges) == 2512
    assert out.stat().st_mode & 0o044  # readable like any file slamsim writes, not mkstemp's 0600
    # Its own output may be replaced, and starting from the optimum it stays there.
    assert main(["pgo", str(out), "--out", str(out), "--robust", "huber"]) == 0
    text = capsys.readouterr().out
    assert "huber objective" in text and list(tmp_path.joinpath("sub").iterdir()) == [out]


def test_pgo_refuses_foreign_output_and_malformed_input(shared_data, tmp_path, capsys):
    foreign = tmp_path / "notes.g2o"
    foreign.write_text("my notes\n")
    assert main(["pgo", str(shared_data / "posegraphs/intel.g2o"), "--out", str(foreign)]) == 2
    err = capsys.readouterr().err
    assert "is not a g2o file written by slamsim; refusing to replace it" in err
    assert foreign.read_text() == "my notes\n"
    bad = tmp_path / "bad.g2o"
    bad.write_text("EDGE_SE2 0 1 1 0 0\n")
    assert main(["pgo", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.g2o:1: EDGE_SE2 needs 11 values, got 5" in err
    assert main(["pgo", str(bad), "--max-iterations", "0"]) == 2
    assert "must be positive" in capsys.readouterr().err
