"""Fuzzing scenario files through the whole `slamsim run`: every generated document ends either in a
one-line error (exit 2) or in a run whose run.json is finite and whose keyframes are all accounted
for; never a traceback, and never a run bigger than the pre-flight estimate allows."""

import contextlib
import io
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml
from hypothesis import event, given
from hypothesis import strategies as st

from simulator.cli.main import main
from simulator.errors import ConfigError
from simulator.experiment.preflight import check_run_size
from simulator.experiment.scenario import SourceKind, load_scenario
from tests.fuzz.strategies import fuzz_settings, scenario_documents

SMALL_KEYFRAMES = 3_000  # what the fuzz runs (bigger valid scenarios are only loaded and estimated)
SMALL_EVENTS = 60_000
MAX_RUN_S = 30.0  # a run the estimate calls small must be quick: a slower one is a finding


def run_cli(args: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(args)
    return code, err.getvalue()


def all_finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(all_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(all_finite(v) for v in value)
    return True


def check_accounting(metrics: dict[str, Any]) -> None:
    """No keyframe disappears without a counter; ratios are ratios."""
    generated = metrics["keyframes_generated"]
    assert metrics["keyframes_acked"] + metrics["keyframes_dropped"] + metrics["keyframes_queued_at_end"] == generated
    assert 0 <= metrics["keyframes_inserted"] <= generated
    assert metrics["duplicates_inserted"] == 0
    assert metrics["cloud_input_kf_ratio"] is None or 0.0 <= metrics["cloud_input_kf_ratio"] <= 1.0
    assert metrics["q_max"] >= 0


def fuzz_one(doc_text: str) -> None:
    with tempfile.TemporaryDirectory(prefix="slamsim-fuzz-") as tmp:
        path = Path(tmp) / "s.yaml"
        path.write_text(doc_text)
        try:
            scenario = load_scenario(path)
            cost = check_run_size(scenario, path)
        except ConfigError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(path)), str(exc)
            event("refused while loading")
            return
        if scenario.source is not SourceKind.SYNTHETIC or cost.keyframes > SMALL_KEYFRAMES or (
            cost.events > SMALL_EVENTS or scenario.agents > 200
        ):
            event("valid, not run (large or SLAM)")
            return
        started = time.perf_counter()
        code, err = run_cli(["run", str(path), "--out", str(Path(tmp) / "out")])
        assert time.perf_counter() - started < MAX_RUN_S, f"a small run took {time.perf_counter() - started:.0f} s"
        assert "Traceback" not in err and err.count("\n") <= 1, err
        if code == 2:  # a trace that does not exist, ...: one line
            assert err.startswith("slamsim run: error: "), err
            event("refused while running")
            return
        event("run")
        assert code == 0, (code, err)
        record = json.loads((Path(tmp) / "out" / "run.json").read_text())
        assert record["status"] in ("completed", "crashed") and all_finite(record["metrics"])
        check_accounting(record["metrics"])


@fuzz_settings(150)
@given(scenario_documents(hostile=False))
def test_near_valid_scenarios_end_in_a_sound_run_or_one_line(doc):
    fuzz_one(yaml.safe_dump(doc, sort_keys=False))


@fuzz_settings(100)
@given(scenario_documents())
def test_hostile_scenarios_end_in_a_sound_run_or_one_line(doc):
    fuzz_one(yaml.safe_dump(doc, sort_keys=False))


@st.composite
def mangled_text(draw: st.DrawFn) -> str:
    """A valid scenario's text, cut, spliced with odd bytes, or deepened."""
    text = yaml.safe_dump(draw(scenario_documents()), sort_keys=False)
    kind = draw(st.sampled_from(["cut", "insert", "deepen", "alias"]))
    at = draw(st.integers(0, len(text)))
    if kind == "cut":
        return text[:at]
    if kind == "insert":
        return text[:at] + draw(st.text(alphabet=st.characters(codec="utf-8"), max_size=8)) + text[at:]
    if kind == "deepen":
        depth = draw(st.integers(1, 300))
        return text + "extra: " + "[" * depth + "]" * depth + "\n"
    return "a: &a [x, x]\n" + "".join(f"b{i}: &b{i} [*{'a' if i == 0 else f'b{i - 1}'}, *{'a' if i == 0 else f'b{i - 1}'}]\n"
                                     for i in range(draw(st.integers(1, 40)))) + text


@fuzz_settings(80)
@given(mangled_text())
def test_mangled_scenario_text_ends_in_a_run_or_one_line(text):
    fuzz_one(text)
