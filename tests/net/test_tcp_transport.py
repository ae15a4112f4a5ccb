"""`link.transport: tcp` in whole runs: the upload-ACK-release protocol on top of TCP streams."""

import numpy as np
import pytest

from simulator.errors import ConfigError
from simulator.net.config import TcpConfig
from simulator.net.tcp_workload import KeyframeStreamCase, run_keyframe_stream
from tests.net.helpers import scenario, simulate

LOSSY_100MS = {
    "uplink": {"bandwidth_mbps": 100, "delay_ms": 100, "loss": {"model": "bernoulli", "rate": 0.01}},
    "downlink": {"bandwidth_mbps": 100, "delay_ms": 0.06},
    "transport": "tcp",
}
# what the ns-3 reference's application does: write every keyframe at once, never resend
NO_APP_RESEND = {"window": 10_000, "ack_timeout_ms": 10**7, "max_timeout_ms": 10**7}


def records_of(out):
    return [r for agent in out.agents.values() for r in agent.records]


def inserted_by(records, t_s: float) -> int:
    return sum(1 for r in records if r.inserted_s is not None and r.inserted_s <= t_s)


@pytest.mark.parametrize("protocol", [NO_APP_RESEND, {}], ids=["tcp_only", "paper_protocol"])
def test_over_tcp_at_100ms_and_1pct_loss_fewer_than_half_the_keyframes_arrive_by_60s(protocol):
    """ns-3 (CUBIC, SACK): 24 of 114 per agent. The message-level drop node of the paper delivers
    them all; real TCP is loss-limited near Mathis' MSS / (RTT sqrt(p)) = 1.4 Mbit/s."""
    s = scenario(
        agents=2, synthetic={"rate_hz": 1.9, "mean_size_mb": 0.5}, link=LOSSY_100MS, protocol=protocol, drain_s=30
    )
    records = records_of(simulate(s))
    assert len(records) == 228
    assert inserted_by(records, 60.0) < 114
    message = scenario(agents=2, synthetic={"rate_hz": 1.9, "mean_size_mb": 0.5},
                       link={**LOSSY_100MS, "transport": "message"}, drain_s=30)
    assert inserted_by(records_of(simulate(message)), 60.0) >= 220


def test_the_run_gives_the_standalone_models_times_exactly():
    """With the application never resending, a run's insert and ACK times are the TCP model's own
    (tcp_workload, the ns-3 reference's workload), float for float: the SimPy coupling adds nothing.
    (The reference's 64-byte ACK has no TCPROS length prefix: 60 + 4 here.)"""
    tcp = {"restart_after_idle": False}
    s = scenario(
        agents=2, seed=4, synthetic={"rate_hz": 1.9, "mean_size_mb": 0.5, "random_phase": False},
        link={**LOSSY_100MS, "uplink": {**LOSSY_100MS["uplink"], "delay_ms": 30}, "tcp": tcp},
        protocol={**NO_APP_RESEND, "ack_size_bytes": 60}, drain_s=30, cloud={"ack_delay_ms": 0},
    )
    out = simulate(s)
    records = sorted(records_of(out), key=lambda r: (r.agent, r.seq))
    created = [[r.created_s for r in records if r.agent == a] for a in range(2)]
    case = KeyframeStreamCase(100, 30, 0.01, created, seed=4, end_s=out.end_s)
    ref = run_keyframe_stream(case, TcpConfig(**tcp))
    got = np.array([r.inserted_s if r.inserted_s is not None else np.nan for r in records])
    acked = np.array([r.acked_s if r.acked_s is not None else np.nan for r in records])
    assert np.array_equal(got, np.array(ref.recv_s), equal_nan=True)
    assert np.array_equal(acked, np.array(ref.acked_s), equal_nan=True)
    assert np.isfinite(got).sum() > 100


def test_app_level_resends_over_tcp_are_extra_copies_in_the_stream():
    s = scenario(agents=1, synthetic={"rate_hz": 1.9, "mean_size_mb": 0.5}, link=LOSSY_100MS, drain_s=30)
    out = simulate(s)
    records = records_of(out)
    resent = sum(len(r.attempt_times) - 1 for r in records if r.attempt_times)
    assert resent > 0  # T_ack = 1 s expires long before TCP delivers
    inbox = out.agents[0].inbox
    assert inbox.duplicates > 0 and inbox.inserted == sum(r.inserted_s is not None for r in records)


def test_flows_of_a_shared_cell_share_its_bottleneck():
    """Three agents' TCP flows on one 10 Mbit/s drop-tail uplink: together they fill it and none
    starves (over 60 s the shares differ, 22-68 keyframes: CUBIC flows on a drop-tail queue
    converge slowly; over 300 s they are 205-267)."""
    s = scenario(
        agents=3, duration_s=60, synthetic={"rate_hz": 1.9, "mean_size_mb": 0.5},
        link={"uplink": {"bandwidth_mbps": 10, "delay_ms": 20}, "downlink": {"delay_ms": 20},
              "agents_per_cell": 3, "transport": "tcp"},
        protocol=NO_APP_RESEND, drain_s=0,
    )
    out = simulate(s)
    assert list(out.uplinks) == ["uplink/cell0"]
    per_agent = [inserted_by(out.agents[a].records, 60.0) for a in range(3)]
    offered_kf_per_s = 10e6 / 8 / 500_000  # 2.5 keyframes/s fit, 3 x 1.9 are offered
    assert sum(per_agent) == pytest.approx(offered_kf_per_s * 60 * 0.95, rel=0.06)
    assert min(per_agent) > 0.25 * max(per_agent)


def test_a_downlink_mtu_smaller_than_the_tcp_header_is_refused():
    with pytest.raises(ConfigError, match=r"downlink.mtu_bytes \(150\) must exceed tcp.header_bytes \(200\)"):
        scenario(link={"downlink": {"mtu_bytes": 150}, "transport": "tcp", "tcp": {"header_bytes": 200}})
