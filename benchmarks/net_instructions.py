"""Instructions per link-only keyframe round trip, which the machine's load does not move.

    python benchmarks/net_instructions.py          # about 3 minutes under valgrind

Runs the bench fleet (benchmarks/bench_net.py's FLEET) for 60 and for 120 simulated seconds under
`valgrind --tool=callgrind` and divides the difference in instructions by the difference in
keyframes, so start-up, imports and teardown cancel out. Compare code changes with this, not with
wall time: on this shared machine wall time moves 10-15 % within minutes.
"""

import copy
import re
import subprocess
import sys
from pathlib import Path

SHORT_S, LONG_S = 60.0, 120.0


def fleet_run(duration_s: float) -> int:
    """Run the fleet for `duration_s` in this process; return the keyframes generated."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_net import FLEET

    from simulator.experiment.scenario import scenario_from_dict
    from simulator.system.link_only import run_link_only

    raw = copy.deepcopy(FLEET)
    raw["duration_s"] = duration_s
    out = run_link_only(scenario_from_dict(raw))
    return sum(a.uploader.generated for a in out.agents.values())


def instructions(duration_s: float) -> tuple[int, int]:
    proc = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable, __file__, str(duration_s)],
        capture_output=True, text=True, check=True,
    )
    collected = re.search(r"Collected : (\d+)", proc.stderr)
    keyframes = re.search(r"keyframes (\d+)", proc.stdout)
    if collected is None or keyframes is None:
        raise SystemExit(f"valgrind output not understood:\n{proc.stderr[-2000:]}")
    return int(collected.group(1)), int(keyframes.group(1))


if __name__ == "__main__":
    if len(sys.argv) > 1:  # the child run under valgrind
        print(f"keyframes {fleet_run(float(sys.argv[1]))}")
    else:
        (i_short, k_short), (i_long, k_long) = instructions(SHORT_S), instructions(LONG_S)
        print(f"{(i_long - i_short) / (k_long - k_short):,.0f} instructions per keyframe round trip")
