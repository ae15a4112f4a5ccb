"""Regression checks of the Q_t bound and the no-loss invariants: `run_checks(checks) -> CheckReport`.

For each listed scenario the check runs it and asserts, per agent (the maximum over agents):

- max Q_t <= bound, where the bound is the stated `q_bound` or, derived from the scenario,
  `ceil(r * (T_out + T_ack + RTT) + W)`:
  r    keyframe rate per agent [Hz]: `synthetic.rate_hz` for synthetic runs; for SLAM runs the measured
       max over agents of keyframes_generated / duration_s (the scenario does not state it);
  T_out the longest outage: the longest interval covered by the union of uplink and downlink windows;
  T_ack the retransmission timeout in force when the outage ends: `max_timeout_ms` if the scenario has
       outages or loss (the timeout has backed off) or an adaptive timeout, else `ack_timeout_ms`;
  RTT  uplink delay + jitter + one keyframe's transmission time behind its cell mates
       (agents_per_cell x size x 8 / bandwidth) + downlink delay + jitter + the ACK's transmission time;
  W    the protocol window (keyframes sent and not yet acknowledged).
  The bound assumes a stable link (offered load below capacity) and deterministic outages; random
  outages and traces have no derived bound, give `q_bound` for them.
- M_edge <= memory.budget_mb (when the scenario sets one);
- every keyframe acked or counted as dropped: keyframes_queued_at_end == 0 and acked + dropped == generated;
- duplicates_inserted == 0.
"""

import logging
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import Field

from simulator.config_errors import validated
from simulator.config_types import PositiveInt, Seed, StrictModel
from simulator.errors import ConfigError
from simulator.experiment.preflight import check_run_size
from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import Scenario, SourceKind, load_scenario, read_yaml_mapping, safe_name
from simulator.output_paths import Replace
from simulator.system.config import GilbertElliottLoss, LinkConfig, NoLoss, TimeoutMode
from simulator.system.outcome import RunStatus

log = logging.getLogger(__name__)
BYTES_PER_MB = 1_000_000


class CheckSpec(StrictModel):
    scenario: Path  # relative to the checks file
    name: str | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)  # dotted path -> value
    seed: Seed | None = None
    q_bound: PositiveInt | None = None  # a stated bound instead of the derived one


class ChecksFile(StrictModel):
    description: str = ""
    checks: list[CheckSpec] = Field(min_length=1)


@dataclass(frozen=True)
class Check:
    name: str
    scenario: Scenario
    scenario_file: Path
    q_bound: int | None


@dataclass(frozen=True)
class Bound:
    value: int
    explanation: str


@dataclass
class CheckRow:
    name: str
    status: str  # pass | FAIL
    q_max: int
    q_bound: int
    bound_explanation: str
    m_edge_max_mb: float
    budget_mb: float | None
    generated: int
    acked: int
    dropped: int
    queued_at_end: int
    duplicates_inserted: int
    run_status: str
    violations: list[str] = field(default_factory=list)


@dataclass
class CheckReport:
    rows: list[CheckRow]

    @property
    def ok(self) -> bool:
        return all(not r.violations for r in self.rows)

    @property
    def violations(self) -> list[str]:
        return [f"{r.name}: {v}" for r in self.rows for v in r.violations]


def load_checks(path: str | Path, allow_large: bool = False) -> list[Check]:
    path = Path(path)
    raw = read_yaml_mapping(path)
    spec = validated(ChecksFile, raw, path)
    checks = []
    for i, item in enumerate(spec.checks):
        scenario_file = (path.parent / item.scenario).resolve()
        scenario = load_scenario(scenario_file, item.overrides, item.seed)
        check_run_size(scenario, f"{path}: checks[{i}]", allow_large)
        checks.append(Check(item.name or f"{i}:{scenario.name}", scenario, scenario_file, item.q_bound))
        if item.q_bound is None:
            _static_parts(scenario, f"{path}: checks[{i}]")  # fail early when no bound can be derived
    return checks


def longest_outage_s(links: list[LinkConfig]) -> float:
    """Longest interval covered by the union of the links' outage windows."""
    windows = sorted(w for link in links for w in link.outages.windows_s)
    longest, start, end = 0.0, None, None
    for w0, w1 in windows:
        if end is None or w0 > end:
            start, end = w0, w1
        else:
            end = max(end, w1)
        assert start is not None
        longest = max(longest, end - start)
    return longest


def _tx_s(size_bytes: float, link: LinkConfig) -> float:
    return 0.0 if link.bandwidth_mbps is None else size_bytes * 8 / (link.bandwidth_mbps * 1e6)


def _static_parts(scenario: Scenario, where: str) -> tuple[float, float, float]:
    """(T_out, T_ack, RTT without the keyframe's transmission) in seconds, or a ConfigError."""
    up, down = scenario.link.uplink, scenario.link.downlink
    for direction, link in (("uplink", up), ("downlink", down)):
        if link.outages.random is not None:
            raise ConfigError(f"{where}: link.{direction}.outages.random has no derived Q_t bound, give q_bound")
        if link.trace is not None:
            raise ConfigError(f"{where}: link.{direction}.trace has no derived Q_t bound, give q_bound")
    outage = longest_outage_s([up, down])
    lossy = any(not isinstance(link.loss, NoLoss) and not _zero_loss(link) for link in (up, down))
    protocol = scenario.protocol
    adaptive = protocol.ack_timeout_mode is not TimeoutMode.FIXED  # the RTO may grow up to max_timeout_ms
    t_ack = (protocol.max_timeout_ms if outage > 0 or lossy or adaptive else protocol.ack_timeout_ms) / 1000.0
    rtt = (up.delay_ms + up.jitter_ms + down.delay_ms + down.jitter_ms) / 1000.0
    rtt += _tx_s(protocol.ack_size_bytes, down)
    return outage, t_ack, rtt


def _zero_loss(link: LinkConfig) -> bool:
    loss = link.loss
    if isinstance(loss, GilbertElliottLoss):
        return loss.loss_in_bad == 0 and loss.loss_in_good == 0
    return getattr(loss, "rate", 0.0) == 0.0


def derived_bound(scenario: Scenario, metrics: dict[str, Any], max_size_bytes: float) -> Bound:
    outage, t_ack, rtt = _static_parts(scenario, scenario.name)
    if scenario.source is SourceKind.SYNTHETIC:
        rate, rate_from = scenario.synthetic.rate_hz, "synthetic.rate_hz"
    else:
        generated = max((a["keyframes_generated"] for a in metrics.get("agents", {}).values()), default=0)
        rate, rate_from = generated / scenario.duration_s, "measured"
    cell = scenario.link.agents_per_cell or 1
    rtt += cell * _tx_s(max_size_bytes, scenario.link.uplink)
    window = scenario.protocol.window
    value = math.ceil(rate * (outage + t_ack + rtt) + window)
    text = f"{rate:.3g} Hz ({rate_from}) x ({outage:g} + {t_ack:g} + {rtt:.3g}) s + {window}"
    return Bound(value, text)


def _max_size_bytes(scenario: Scenario) -> float:
    source = scenario.synthetic
    return (source.mean_size_mb + 3 * source.std_size_mb) * BYTES_PER_MB


def _measured_max_size(run_dir: Path) -> float | None:
    import pyarrow.parquet as pq

    path = run_dir / "messages.parquet"
    if not path.exists():
        return None
    sizes = pq.read_table(path, columns=["size_bytes"]).column("size_bytes").to_pylist()
    return float(max(sizes)) if sizes else None


def evaluate(check: Check, metrics: dict[str, Any], run_status: str, run_dir: Path) -> CheckRow:
    scenario = check.scenario
    if check.q_bound is not None:
        bound = Bound(check.q_bound, "stated")
    else:
        size = _max_size_bytes(scenario) if scenario.source is SourceKind.SYNTHETIC else _measured_max_size(run_dir)
        bound = derived_bound(scenario, metrics, size or 0.0)
    budget = scenario.memory.budget_mb
    row = CheckRow(
        name=check.name, status="pass", q_max=int(metrics["q_max"]), q_bound=bound.value,
        bound_explanation=bound.explanation, m_edge_max_mb=metrics["m_edge_max_bytes"] / BYTES_PER_MB,
        budget_mb=budget, generated=metrics["keyframes_generated"], acked=metrics["keyframes_acked"],
        dropped=metrics["keyframes_dropped"], queued_at_end=metrics["keyframes_queued_at_end"],
        duplicates_inserted=metrics["duplicates_inserted"], run_status=run_status,
    )
    if row.q_max > row.q_bound:
        row.violations.append(f"max Q_t {row.q_max} > bound {row.q_bound}")
    if budget is not None and row.m_edge_max_mb > budget:
        row.violations.append(f"M_edge {row.m_edge_max_mb:.1f} MB > budget {budget:g} MB")
    if row.queued_at_end != 0:
        row.violations.append(f"{row.queued_at_end} keyframes still queued at the end")
    if row.acked + row.dropped + row.queued_at_end != row.generated:
        row.violations.append(f"acked {row.acked} + dropped {row.dropped} != generated {row.generated}")
    if row.duplicates_inserted != 0:
        row.violations.append(f"{row.duplicates_inserted} duplicates inserted")
    if run_status != RunStatus.COMPLETED:
        row.violations.append(f"run {run_status}")
    row.status = "FAIL" if row.violations else "pass"
    return row


def run_checks(checks: list[Check], out_dir: Path | None = None) -> CheckReport:
    """Run every check's scenario (into `out_dir/<i>-<name>`, or a temporary folder) and evaluate it."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="slamsim-check-") as tmp:
        root = Path(out_dir) if out_dir is not None else Path(tmp)
        for i, check in enumerate(checks):
            run_dir = root / f"{i:02d}-{safe_name(check.scenario.name)}"
            result = run_scenario(
                check.scenario, out_dir=run_dir, base_dir=check.scenario_file.parent, replace=Replace.RUN_FOLDER
            )
            row = evaluate(check, result.metrics, result.status, run_dir)
            log.info("check %s: %s (Q_t max %d, bound %d)", check.name, row.status, row.q_max, row.q_bound)
            rows.append(row)
    return CheckReport(rows)
