"""ns-3 3.44 reference runs of the paper's workload with other TCP variants than the shared CUBIC
grid: NewReno with PRR (ns-3's default recovery) and with classic recovery, and CUBIC with classic
recovery, on a subset of the grid. Writes per-keyframe receive and ACK times (0.1 ms) per run to
`simulator/net/reference_data/ns3_variants.json`, read by `simulator.net.tcp_validation`.

Runs outside slamsim's environment, where the `ns3` wheel is installed (its first import compiles
bindings, about a minute):

    python -m venv /tmp/ns3venv && /tmp/ns3venv/bin/pip install ns3==3.44.post0
    /tmp/ns3venv/bin/python benchmarks/ns3_reference_runs.py --out simulator/net/reference_data/ns3_variants.json

The topology, applications and TCP settings are the shared script's (`../shared/tools/
ns3_tcp_reference/ns3ref.py`, used unchanged: its C++ source gains one line that sets
`ns3::TcpL4Protocol::RecoveryType`). ns-3 assigns random streams in order, so a run depends on the
cases run before it in the same process: the cases run in the order `CASES` lists them.
"""

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "tools" / "ns3_tcp_reference"
VARIANTS = {  # name: (ns-3 TcpL4Protocol::SocketType, RecoveryType)
    "newreno_prr": ("ns3::TcpNewReno", "ns3::TcpPrrRecovery"),
    "newreno_classic": ("ns3::TcpNewReno", "ns3::TcpClassicRecovery"),
    "cubic_classic": ("ns3::TcpCubic", "ns3::TcpClassicRecovery"),
}
RATE_MBPS = 20
DELAYS_MS = (0.25, 100, 300)
LOSSES = (0, 0.01, 0.05)
RUNS = (1, 2, 3)  # RngSeedManager::SetRun; one run without loss (nothing is random then)
SET_RECOVERY = '  Config::SetDefault("ns3::TcpSocketBase::Sack", BooleanValue(true));\n'


def case_name(rate_mbps: float, delay_ms: float, loss: float) -> str:
    return f"r{rate_mbps:g}_d{delay_ms:g}_l{loss:g}"


def cases() -> list[dict]:
    out = []
    for variant, (socket_type, _) in VARIANTS.items():
        for delay in DELAYS_MS:
            for loss in LOSSES:
                for run in RUNS if loss else RUNS[:1]:
                    name = f"{variant}_{case_name(RATE_MBPS, delay, loss)}_run{run}"
                    out.append({"name": name, "variant": variant, "rate_mbps": RATE_MBPS, "delay_ms": delay,
                                "loss": loss, "tcp": socket_type, "run": run})
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    sys.path.insert(0, str(REFERENCE))
    import ns3ref  # type: ignore[import-not-found]

    assert ns3ref.CPP.count(SET_RECOVERY) == 1
    cpp = ns3ref.CPP.replace("static bool g_ssai = false;",
                             "static bool g_ssai = false;\nstatic std::string g_recovery;\n"
                             "void SetRecovery(std::string r) { g_recovery = r; }")
    cpp = cpp.replace(SET_RECOVERY, SET_RECOVERY + '  Config::SetDefault("ns3::TcpL4Protocol::RecoveryType", '
                      "TypeIdValue(TypeId::LookupByName(g_recovery)));\n")
    import cppyy  # type: ignore[import-not-found]
    from ns import ns  # noqa: F401  (loads and compiles the bindings)

    cppyy.cppdef(cpp)
    ref = cppyy.gbl.ref
    created = json.loads((REFERENCE / "created.json").read_text())
    agents = sorted(created, key=int)
    vv = cppyy.gbl.std.vector[cppyy.gbl.std.vector["double"]]()
    for a in agents:
        v = cppyy.gbl.std.vector["double"]()
        for x in created[a]:
            v.push_back(float(x))
        vv.push_back(v)
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for c in cases():
            ref.SetRecovery(VARIANTS[c["variant"]][1])
            csv = os.path.join(tmp, c["name"] + ".csv")
            started = time.time()
            ref.RunCase(len(agents), float(c["rate_mbps"]), float(c["delay_ms"]), 0.06, float(c["loss"]), vv,
                        60.0, 30.0, 5.0, c["tcp"], 200.0, 1 << 20, int(c["run"]), csv, 40.0, False)
            recv: list[list[int]] = [[] for _ in agents]
            acked: list[list[int]] = [[] for _ in agents]
            with open(csv) as fh:
                next(fh)
                for line in fh:
                    agent, _, _, r, a = line.split(",")
                    recv[int(agent)].append(round(float(r) * 1e4) if float(r) >= 0 else -1)
                    acked[int(agent)].append(round(float(a) * 1e4) if float(a) >= 0 else -1)
            runs[c["name"]] = {"recv_1e-4s": recv, "acked_1e-4s": acked}
            print(c["name"], f"{time.time() - started:.1f} s", flush=True)
    out = {
        "what": "ns-3 3.44 (ns3 wheel 3.44.post0) runs of ../shared/tools/ns3_tcp_reference/ns3ref.py with other "
                "TCP variants: per run, per agent, per keyframe (creation times: that directory's created.json) "
                "the time it was fully received at the cloud and its ACK back at the edge, in units of 0.1 ms "
                "(-1: never)",
        "command": "python benchmarks/ns3_reference_runs.py --out simulator/net/reference_data/ns3_variants.json",
        "variants": {k: {"socket_type": s, "recovery_type": r} for k, (s, r) in VARIANTS.items()},
        "runs": runs,
    }
    Path(args.out).write_text(json.dumps(out, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # skip cppyy/ns-3 teardown (double free at interpreter exit)
