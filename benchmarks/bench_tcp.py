"""TCP transport: the model against ns-3 3.44's whole 36-case grid (the table into
results/tcp_validation/), and the link-only fleet's round trips per second over TCP.

    pytest benchmarks/bench_tcp.py -m bench -s -k grid    # ~1-2 min CPU: ns3_comparison.{md,csv}, ns3_variants_comparison.{md,csv}
    pytest benchmarks/bench_tcp.py -m bench -s -k fleet   # the bench fleet's first 60 s, message vs tcp
"""

import copy
import time

import pandas as pd
import pytest
from bench_net import FLEET

from simulator.experiment.scenario import scenario_from_dict
from simulator.net import tcp_validation as v
from simulator.paths import PROJECT_ROOT
from simulator.system.link_only import run_link_only

TABLE_DIR = PROJECT_ROOT / "results" / "tcp_validation"
SEEDS = 5


def _compare_and_write(name: str, cases: list[tuple[str, float, float, float]], bench_report) -> list[dict]:
    """The model against ns-3 on `cases` (variant, Mbit/s, delay ms, loss): the table into
    results/tcp_validation/<name>.{md,csv}, the counts into the bench report."""
    started = time.process_time()
    rows = v.table_rows([v.compare(r, d, p, seeds=SEEDS, variant=variant) for variant, r, d, p in cases])
    TABLE_DIR.mkdir(parents=True, exist_ok=True)
    (TABLE_DIR / f"{name}.md").write_text(v.markdown_table(rows, SEEDS))
    pd.DataFrame(rows).to_csv(TABLE_DIR / f"{name}.csv", index=False)
    print("\n" + v.markdown_table(rows, SEEDS))
    bench_report(name, {
        "cases": len(rows),
        "passed": sum(r["passed"] for r in rows),
        "failed": [f"{r['variant']}_{v.case_name(r['rate_mbps'], r['delay_ms'], r['loss'])}" for r in rows if not r["passed"]],
        "seeds": SEEDS,
        "cpu_s": round(time.process_time() - started, 1),
    })
    return rows


@pytest.mark.bench
def test_tcp_grid_against_ns3(bench_report):
    rows = _compare_and_write("ns3_comparison", [(v.CUBIC_PRR, *case) for case in v.grid()], bench_report)
    assert all(r["passed"] for r in rows if r["loss"] == 0)  # without loss nothing is random: all agree


@pytest.mark.bench
def test_tcp_variants_against_ns3(bench_report):
    """NewReno with PRR and with classic recovery, CUBIC with classic recovery: the subset of the
    grid in reference_data/ns3_variants.json (benchmarks/ns3_reference_runs.py)."""
    rows = _compare_and_write("ns3_variants_comparison", v.variant_grid(), bench_report)
    assert all(r["passed"] for r in rows if r["loss"] == 0)


def _fleet(transport: str, duration_s: float, lossless: bool = False) -> dict:
    raw = copy.deepcopy(FLEET)
    raw["duration_s"] = duration_s
    raw["link"]["transport"] = transport
    if lossless:
        for direction in ("uplink", "downlink"):
            raw["link"][direction].pop("loss")
    s = scenario_from_dict(raw)
    started = time.process_time()
    out = run_link_only(s)
    cpu = time.process_time() - started
    acked = sum(a.uploader.acked for a in out.agents.values())
    return {"keyframes": sum(a.uploader.generated for a in out.agents.values()), "acked": acked,
            "wall_s": round(out.wall_time_s, 2), "cpu_s": round(cpu, 2),
            "round_trips_per_wall_s": round(acked / out.wall_time_s, 1)}


@pytest.mark.bench
def test_tcp_fleet_round_trips_per_second(bench_report):
    """The bench fleet (100 agents, 50 Mbit/s, 50 ms +/- 20 ms, 5 % loss both ways) for its first 60
    simulated seconds, over the message transport and over TCP (where 5 % packet loss at a 100 ms
    RTT leaves CUBIC far below the offered 7.6 Mbit/s: most keyframes are still queued at the end)."""
    message = _fleet("message", 60.0)
    tcp = _fleet("tcp", 60.0)
    tcp_lossless = _fleet("tcp", 10.0, lossless=True)  # every keyframe's ~350 segments go through
    bench_report("tcp_fleet", {"duration_s": 60.0, "agents": FLEET["agents"], "message": message, "tcp": tcp,
                               "tcp_without_loss_10s": tcp_lossless})
