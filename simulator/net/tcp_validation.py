"""slamsim's TCP model against the ns-3 reference runs (`../shared/tools/ns3_tcp_reference`).

Per case of the reference grid (bandwidth x one-way delay x packet loss, 2 agents, 0.5 MB
keyframes at 1.9 Hz for 60 s) the same workload runs through `tcp.TcpConnection` for several
seeds; the mean of each metric is compared with the mean of ns-3's runs (run 1 in the shared
reference; runs 2 and 3 of the lossy cases, made with the same script, in
reference_data/ns3_extra_runs.json: one ns-3 run of a lossy case moves by up to 40 %):

- keyframes received by 60 s per agent and the goodput they make: within 15 %, or within one
  keyframe when ns-3's count is single-digit;
- median upload latency (creation to fully received): within 15 %, or, when ns-3's count is
  single-digit, within the time one more keyframe takes at ns-3's goodput (the median of a
  handful of keyframes moves by that much with one keyframe more or less);
- most keyframes waiting at the edge (created, not yet acknowledged): within 15 % (at least 1).

The model runs with ns-3's loss-recovery rules (`stack: ns3`, `tcp_ns3`) and without restart
after idle, which ns-3 3.44 lacks. The NewReno and classic-recovery runs (reference_data/
ns3_variants.json, per keyframe, from benchmarks/ns3_reference_runs.py) are compared the same way.
"""

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simulator.net.config import CongestionControl, Recovery, TcpConfig, TcpStack
from simulator.net.tcp_cc import mathis_goodput_bps
from simulator.net.tcp_workload import KeyframeStreamCase, KeyframeTimes, run_keyframe_stream, stream_metrics
from simulator.paths import shared_data_dir

RATES_MBPS = (100, 20, 10)
DELAYS_MS = (0.25, 100, 300)
LOSSES = (0, 0.01, 0.05, 0.1)
TOLERANCE = 0.15
KEYFRAME_BITS = 500_000 * 8
MSS_BYTES = 1448
ACK_DELAY_MS = 0.06


def reference_dir() -> Path:
    return shared_data_dir().parent / "tools" / "ns3_tcp_reference"


def case_name(rate_mbps: float, delay_ms: float, loss: float) -> str:
    return f"r{rate_mbps:g}_d{delay_ms:g}_l{loss:g}"


def validation_config(congestion_control: CongestionControl = CongestionControl.CUBIC,
                      recovery: Recovery = Recovery.PRR) -> TcpConfig:
    """The settings of the reference runs (ns3ref.py): CUBIC (or NewReno) with SACK, MSS 1448, 1 MB
    buffers, min RTO 200 ms, delayed ACK 2 segments / 40 ms, initial window 10, no restart after
    idle, and ns-3's loss-recovery rules (`tcp_ns3`)."""
    return TcpConfig(restart_after_idle=False, stack=TcpStack.NS3, congestion_control=congestion_control,
                     recovery=recovery)


def created_times() -> list[list[float]]:
    raw = json.loads((reference_dir() / "created.json").read_text())
    return [list(map(float, raw[k])) for k in sorted(raw, key=int)]


EXTRA_RUNS = Path(__file__).parent / "reference_data" / "ns3_extra_runs.json"
VARIANT_RUNS = Path(__file__).parent / "reference_data" / "ns3_variants.json"  # benchmarks/ns3_reference_runs.py
CUBIC_PRR = "cubic_prr"  # the shared reference grid's variant (ns-3's defaults)
VARIANTS = {  # name: (congestion control, recovery): ns-3's TcpNewReno / TcpCubic, TcpPrrRecovery / TcpClassicRecovery
    CUBIC_PRR: (CongestionControl.CUBIC, Recovery.PRR),
    "newreno_prr": (CongestionControl.NEWRENO, Recovery.PRR),
    "newreno_classic": (CongestionControl.NEWRENO, Recovery.CLASSIC),
    "cubic_classic": (CongestionControl.CUBIC, Recovery.CLASSIC),
}


def variant_grid() -> list[tuple[str, float, float, float]]:
    """(variant, Mbit/s, delay ms, loss) of the cases in reference_data/ns3_variants.json."""
    cases = set()
    for name in json.loads(VARIANT_RUNS.read_text())["runs"]:
        variant, rest = name.split("_r", 1)
        rate, delay, loss = rest.rsplit("_run", 1)[0].split("_")
        cases.add((variant, float(rate), float(delay[1:]), float(loss[1:])))
    return sorted(cases)


def ns3_variant_runs(variant: str, rate_mbps: float, delay_ms: float, loss: float) -> list[dict]:
    """ns-3's metrics per run of a variant, from the per-keyframe times in ns3_variants.json."""
    raw = json.loads(VARIANT_RUNS.read_text())["runs"]
    prefix = f"{variant}_{case_name(rate_mbps, delay_ms, loss)}_run"
    created = created_times()
    runs = []
    for name in sorted(k for k in raw if k.startswith(prefix)):
        times = KeyframeTimes()
        for agent, created_s in enumerate(created):
            for seq, t in enumerate(created_s):
                recv, acked = raw[name]["recv_1e-4s"][agent][seq], raw[name]["acked_1e-4s"][agent][seq]
                times.agent.append(agent)
                times.seq.append(seq)
                times.created_s.append(t)
                times.recv_s.append(recv / 1e4 if recv >= 0 else float("nan"))
                times.acked_s.append(acked / 1e4 if acked >= 0 else float("nan"))
        runs.append(stream_metrics(times))
    if not runs:
        raise KeyError(f"no ns-3 runs of {prefix}* in {VARIANT_RUNS}")
    return runs


def ns3_runs(rate_mbps: float, delay_ms: float, loss: float) -> list[dict]:
    """ns-3's metrics per run: run 1 from the shared reference, runs 2 and 3 (lossy cases) from
    reference_data/ns3_extra_runs.json (the same script, other RngRun numbers)."""
    name = case_name(rate_mbps, delay_ms, loss)
    runs = [ns3_run1_metrics(rate_mbps, delay_ms, loss)]
    extra = json.loads(EXTRA_RUNS.read_text())["runs"]
    runs += [extra[k] for k in sorted(extra) if k.rsplit("_run", 1)[0] == name]
    return runs


def ns3_metrics(rate_mbps: float, delay_ms: float, loss: float, variant: str = CUBIC_PRR) -> dict:
    """The mean over ns-3's runs, with each metric's spread (max - min) under `<metric>_spread`."""
    if variant == CUBIC_PRR:
        runs = ns3_runs(rate_mbps, delay_ms, loss)
    else:
        runs = ns3_variant_runs(variant, rate_mbps, delay_ms, loss)
    out: dict = {"runs": len(runs)}
    for k in runs[0]:
        values = [float(r[k]) for r in runs]
        out[k] = float(np.nanmean(values))
        out[f"{k}_spread"] = float(np.nanmax(values) - np.nanmin(values))
    return out


def ns3_run1_metrics(rate_mbps: float, delay_ms: float, loss: float) -> dict:
    import pandas as pd  # only the validation reads CSV

    df = pd.read_csv(reference_dir() / "results" / f"{case_name(rate_mbps, delay_ms, loss)}.csv")
    recv, acked = df.recv_s.where(df.recv_s >= 0), df.acked_s.where(df.acked_s >= 0)  # -1: never
    times = KeyframeTimes(
        agent=df.agent.tolist(), seq=df.seq.tolist(), created_s=df.created_s.tolist(),
        recv_s=recv.tolist(), acked_s=acked.tolist(),
    )
    return stream_metrics(times)


def model_metrics(rate_mbps: float, delay_ms: float, loss: float, seeds: int, config: TcpConfig) -> dict:
    created = created_times()
    if loss == 0:
        seeds = 1  # nothing random without loss: every seed gives the same run
    runs = [
        stream_metrics(run_keyframe_stream(KeyframeStreamCase(rate_mbps, delay_ms, loss, created, seed=s), config))
        for s in range(1, seeds + 1)
    ]
    return {k: float(np.nanmean([r[k] for r in runs])) for k in runs[0]}


@dataclass
class CaseComparison:
    rate_mbps: float
    delay_ms: float
    loss: float
    ns3: dict
    model: dict
    variant: str = CUBIC_PRR

    @property
    def single_digit(self) -> bool:
        return self.ns3["received_by_60s"] < 10

    def count_ok(self) -> bool:
        a, b = self.model["received_by_60s"], self.ns3["received_by_60s"]
        return abs(a - b) <= 1.0 if self.single_digit else abs(a - b) <= TOLERANCE * b

    def latency_ok(self) -> bool:
        a, b = self.model["p50_s"], self.ns3["p50_s"]
        slack = TOLERANCE * b
        if self.single_digit:
            slack = max(slack, KEYFRAME_BITS / (self.ns3["goodput_mbps"] * 1e6))
        return abs(a - b) <= slack

    def waiting_ok(self) -> bool:
        a, b = self.model["max_waiting"], self.ns3["max_waiting"]
        return abs(a - b) <= max(1.0, TOLERANCE * b)

    @property
    def passed(self) -> bool:
        return self.count_ok() and self.latency_ok() and self.waiting_ok()

    @property
    def mathis_mbps(self) -> float:
        rtt = (self.delay_ms + ACK_DELAY_MS) / 1000.0
        return min(float(self.rate_mbps), mathis_goodput_bps(MSS_BYTES, rtt, self.loss) / 1e6)


def compare(rate_mbps: float, delay_ms: float, loss: float, seeds: int = 5, variant: str = CUBIC_PRR) -> CaseComparison:
    return CaseComparison(
        rate_mbps, delay_ms, loss, ns3_metrics(rate_mbps, delay_ms, loss, variant),
        model_metrics(rate_mbps, delay_ms, loss, seeds, validation_config(*VARIANTS[variant])), variant,
    )


def grid() -> list[tuple[float, float, float]]:
    return [(r, d, p) for r in RATES_MBPS for d in DELAYS_MS for p in LOSSES]


def table_rows(cases: list[CaseComparison]) -> list[dict]:
    rows = []
    for c in cases:
        rows.append({
            "variant": c.variant, "rate_mbps": c.rate_mbps, "delay_ms": c.delay_ms, "loss": c.loss,
            "ns3_runs": c.ns3["runs"], "ns3_received_by_60s": c.ns3["received_by_60s"],
            "ns3_received_by_60s_spread": c.ns3["received_by_60s_spread"],
            "model_received_by_60s": c.model["received_by_60s"],
            "ns3_goodput_mbps": c.ns3["goodput_mbps"], "model_goodput_mbps": c.model["goodput_mbps"],
            "mathis_mbps": c.mathis_mbps,
            "ns3_p50_s": c.ns3["p50_s"], "model_p50_s": c.model["p50_s"],
            "ns3_max_waiting": c.ns3["max_waiting"], "model_max_waiting": c.model["max_waiting"],
            "count_ok": c.count_ok(), "latency_ok": c.latency_ok(), "waiting_ok": c.waiting_ok(), "passed": c.passed,
        })
    return rows


def markdown_table(rows: list[dict], seeds: int) -> str:
    def fmt(x: float) -> str:
        return "–" if isinstance(x, float) and math.isnan(x) else f"{x:.3g}"

    passed = sum(r["passed"] for r in rows)
    variants = sorted({r["variant"] for r in rows})
    by_variant = variants != [CUBIC_PRR]
    if by_variant:
        sources = "`simulator/net/reference_data/ns3_variants.json` (`benchmarks/ns3_reference_runs.py`)"
    else:
        sources = "`../shared/tools/ns3_tcp_reference` and `simulator/net/reference_data/ns3_extra_runs.json`"
    lines = [
        f"# slamsim's TCP model against ns-3 3.44: {', '.join(variants)} "
        f"({passed} of {len(rows)} cases within the criteria)",
        "",
        f"Model (`stack: ns3`): mean of {seeds} seeds (1 without loss: nothing is random then); ns-3: mean of "
        f"its runs ({sources}; the spread of its runs in brackets). Criteria in "
        "`simulator/net/tcp_validation.py`. Regenerate: `pytest benchmarks/bench_tcp.py -m bench -s -k grid`.",
        "",
        ("| variant " if by_variant else "") + "| Mbit/s | delay ms | loss | KF by 60 s ns-3 / model "
        "| goodput Mbit/s ns-3 / model (Mathis) | p50 s ns-3 / model | max waiting ns-3 / model | ok |",
        ("|---" if by_variant else "") + "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        checks = (("n", r["count_ok"]), ("l", r["latency_ok"]), ("w", r["waiting_ok"]))
        flags = "".join(name for name, ok in checks if not ok)
        lines.append(
            (f"| {r['variant']} " if by_variant else "")
            + f"| {r['rate_mbps']:g} | {r['delay_ms']:g} | {r['loss'] * 100:g} % "
            f"| {fmt(r['ns3_received_by_60s'])} (±{fmt(r['ns3_received_by_60s_spread'] / 2)}) / "
            f"{fmt(r['model_received_by_60s'])} "
            f"| {fmt(r['ns3_goodput_mbps'])} / {fmt(r['model_goodput_mbps'])} ({fmt(r['mathis_mbps'])}) "
            f"| {fmt(r['ns3_p50_s'])} / {fmt(r['model_p50_s'])} "
            f"| {fmt(r['ns3_max_waiting'])} / {fmt(r['model_max_waiting'])} "
            f"| {'yes' if r['passed'] else 'no (' + flags + ')'} |"
        )
    lines += ["", "ok: n = keyframes by 60 s (and goodput), l = median latency, w = most waiting."]
    return "\n".join(lines) + "\n"
