"""Fuzzing sweep files: any generated sweep either expands (and, when small, runs to a written
summary whatever its labels) or is a one-line ConfigError; never a traceback after running points."""

import tempfile
from pathlib import Path

import pandas as pd
import yaml
from hypothesis import event, given
from hypothesis import strategies as st

from simulator.errors import ConfigError
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT
from tests.fuzz.strategies import PATHS, fuzz_settings, scalars, typed, values

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"


@st.composite
def sweep_documents(draw: st.DrawFn) -> dict:
    pick = draw(st.randoms(use_true_random=False))
    axes = {}
    for _ in range(draw(st.integers(0, 2))):
        path = pick.choice([*PATHS, "scenario", "x.y"])
        axis_values = draw(st.lists(typed(path) if path in PATHS else values, min_size=0, max_size=3))
        if draw(st.booleans()):
            axes[path] = axis_values
        else:
            axis = {"values": axis_values}
            if draw(st.booleans()):
                axis["labels"] = draw(st.lists(values, min_size=len(axis_values), max_size=len(axis_values)))
            if draw(st.booleans()):
                axis["name"] = draw(st.one_of(st.sampled_from(["q_max", "seed", "agent0_q_max", "b"]), scalars))
            axes[path] = axis
    doc = {"name": draw(st.sampled_from(["s", "../up", "a" * 90, "ok.1"])), "base": str(BASELINE),
           "set": {"duration_s": 2, "drain_s": 1}, "axes": axes}
    for key, strategy in (("repeats", st.one_of(st.integers(0, 3), st.sampled_from([10**12, True, 1.5]))),
                          ("mode", st.sampled_from(["grid", "zip", "x"])),
                          ("experiment", st.sampled_from(["other", "bandwidth", "nope"]))):
        if draw(st.booleans()):
            doc[key] = draw(strategy)
    return doc


@fuzz_settings(100)
@given(sweep_documents())
def test_generated_sweeps_expand_and_summarise_or_are_one_line(doc):
    with tempfile.TemporaryDirectory(prefix="slamsim-fuzz-") as tmp:
        path = Path(tmp) / "s.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        try:
            sweep = load_sweep(path)
        except ConfigError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(path)), str(exc)
            event("refused")
            return
        if len(sweep.points) > 4 or any(p.source != "synthetic" for p in sweep.points):
            event("expanded, not run")
            return
        result = run_sweep(sweep, out_dir=Path(tmp) / "out")
        event("ran")
        summary = pd.read_parquet(Path(tmp) / "out" / "summary.parquet")
        assert len(summary) == len(sweep.points) and set(summary["status"]) <= {"completed", "crashed", "failed"}
        assert result.failed == (summary["status"] == "failed").sum()
