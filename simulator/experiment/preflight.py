"""Pre-flight: what a run would cost, estimated from its scenario before anything is built, and a
refusal of runs beyond a stated size unless the user passes `--allow-large`.

A scenario that asks for `duration_s: 1e9`, `rate_hz: 1e6` or `agents: 1000000` used to run until
killed, growing by gigabytes a minute. The estimate counts what a run keeps until its end:

- link-only: every keyframe's record (1.13 KB each), every agent's edge, uploader, links and
  generators (69 KB each), one sample per uplink and `output.timeseries_interval_s` (120 B), random
  outage windows (16 B each), on top of the interpreter and libraries (270 MB). Measured here with
  `/usr/bin/time -v slamsim run`: 100 agents x 600 / 1800 s at 1.9 Hz, 5 % loss (114,000 / 342,000
  keyframes): 443 / 702 MB max RSS; 5,000 / 20,000 agents x 2 s: 642 / 1,672 MB; 2 agents x 600 s:
  273 MB. Events are about 4 per keyframe (plus a segment and an ACK per MSS with `transport: tcp`),
  the samples, outage windows and an upper bound of the retransmission timeouts (agents x window x
  horizon / T_ack, or keyframes x max_retries; TCP's RTO at most every min_rto_ms).
- rendered worlds: frames = agents x duration_s x camera.rate_hz; each is rendered once (about 14
  frames/s on this 2-core machine), cached (0.68 MB at 640x480) and run through the frontend; the
  cloud keeps about 0.36 MB per keyframe (descriptors, keypoints, depth for the maps, pose-graph
  state) on top of 255 MB (measured with `/usr/bin/time -v slamsim run` of basic_2agents at 20 and
  60 s: 78 / 238 keyframes, 281 / 338 MB max RSS). The frame limit is reached before the memory
  limit (100,000 frames: about 7.5 GB). TUM runs are bounded by their sequences.

Limits: 8 GB of estimated memory, 10^9 events, 100,000 rendered frames.
"""

import math
from dataclasses import dataclass

from simulator.errors import ConfigError
from simulator.experiment.scenario import Scenario, SourceKind
from simulator.system.config import LinkConfig, Transport

BASE_BYTES = 270e6
BYTES_PER_KEYFRAME = 1130.0
BYTES_PER_AGENT = 69e3
BYTES_PER_LINK_SAMPLE = 120.0
BYTES_PER_OUTAGE_WINDOW = 16.0
EVENTS_PER_KEYFRAME = 4.0
FRAME_DISK_BYTES = 0.68e6
SLAM_BASE_BYTES = 255e6
BYTES_PER_SLAM_KEYFRAME = 0.36e6
RENDER_FRAMES_PER_S = 14.0

MAX_MEMORY_BYTES = 8e9
MAX_EVENTS = 1e9
MAX_RENDERED_FRAMES = 100_000


@dataclass(frozen=True)
class RunEstimate:
    keyframes: float  # generated over the run
    events: float
    memory_bytes: float
    rendered_frames: float = 0.0  # world source
    hint: str = "shorten duration_s, lower the rate or agents"  # what to change (the largest cost)


def _count(n: float) -> str:
    """12,345 or 1.72e10: counts as a reader takes them in."""
    if n < 1e6:
        return f"{n:,.0f}"
    mantissa, exponent = f"{n:.3g}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _gigabytes(n: float) -> str:
    return f"{_count(n / 1e9) if n >= 1e9 else f'{n / 1e9:.2g}'} GB"


def _outage_windows(link: LinkConfig, horizon_s: float) -> float:
    random = link.outages.random
    windows = float(len(link.outages.windows_s))
    if random is not None:
        windows += horizon_s / (random.mean_on_s + random.mean_off_s)
    return windows


def estimate(scenario: Scenario) -> RunEstimate:
    """What the run of `scenario` would cost (an estimate: the run may end early once drained)."""
    agents = scenario.agents
    horizon_s = scenario.duration_s + scenario.drain_s
    if scenario.source is SourceKind.WORLD and scenario.world is not None:
        world = scenario.world
        robots = len(world.robots)  # agents beyond the robots (robot_replay) carry their robot's camera
        frames = float(sum(math.ceil(scenario.duration_s * world.camera_of(a % robots).rate_hz) for a in range(agents)))
        keyframes = frames / 5  # about one keyframe every 5 frames (basic scene at 10 Hz: 1.9 Hz)
        memory = SLAM_BASE_BYTES + keyframes * BYTES_PER_SLAM_KEYFRAME
        return RunEstimate(keyframes, keyframes * EVENTS_PER_KEYFRAME, memory, frames)
    if scenario.source in (SourceKind.TUM, SourceKind.EUROC):  # bounded by the sequences' own length
        return RunEstimate(0.0, 0.0, BASE_BYTES)
    cell = scenario.link.agents_per_cell
    uplinks = agents if cell is None else math.ceil(agents / cell)
    keyframes = agents * (scenario.synthetic.rate_hz * scenario.duration_s + 1)
    samples = uplinks * (horizon_s / scenario.output.timeseries_interval_s + 1)
    windows = uplinks * _outage_windows(scenario.link.uplink, horizon_s) + agents * _outage_windows(
        scenario.link.downlink, horizon_s
    )
    memory = (
        BASE_BYTES + keyframes * BYTES_PER_KEYFRAME + agents * BYTES_PER_AGENT + samples * BYTES_PER_LINK_SAMPLE
        + windows * BYTES_PER_OUTAGE_WINDOW
    )
    per_keyframe = EVENTS_PER_KEYFRAME
    if scenario.link.transport is Transport.TCP:  # every segment and its ACK is an event
        mss = max(1, scenario.link.uplink.mtu_bytes - scenario.link.tcp.header_bytes)
        per_keyframe += 2 * math.ceil(scenario.synthetic.mean_size_mb * 1e6 / mss)
    causes = {
        "shorten duration_s, lower the rate or agents": keyframes * per_keyframe,
        "raise output.timeseries_interval_s or shorten the run": samples,
        "raise the random outages' mean_on_s / mean_off_s": windows,
        "raise protocol.ack_timeout_ms (or set max_retries)": _timeouts(scenario),
        "raise link.tcp.min_rto_ms": (  # each connection's RTO fires at most every min_rto_ms
            2 * agents * horizon_s / (scenario.link.tcp.min_rto_ms / 1000)
            if scenario.link.transport is Transport.TCP else 0.0
        ),
    }
    hint = max(causes, key=lambda k: causes[k])
    return RunEstimate(keyframes, sum(causes.values()), memory, hint=hint)


def _timeouts(scenario: Scenario) -> float:
    """At most how many retransmission timeouts can fire: every in-flight keyframe times out at
    most once per T_ack over the run (no backoff assumed), and at most max_retries times. Tiny
    timeouts (`ack_timeout_ms: 1e-9` on a lossy link) would otherwise run trillions of events."""
    protocol = scenario.protocol
    horizon_s = scenario.duration_s + scenario.drain_s
    per_slot = horizon_s / (protocol.ack_timeout_ms / 1000)
    bound = scenario.agents * protocol.window * per_slot
    if protocol.max_retries is not None:
        keyframes = scenario.agents * (scenario.synthetic.rate_hz * scenario.duration_s + 1)
        bound = min(bound, keyframes * protocol.max_retries)
    return bound


def check_run_size(scenario: Scenario, source: object, allow_large: bool = False) -> RunEstimate:
    """The estimate, or a one-line ConfigError naming `source`, what passes its stated limit, and why."""
    cost = estimate(scenario)
    if allow_large:
        return cost
    over = []
    if cost.memory_bytes > MAX_MEMORY_BYTES:
        over.append(f"{_gigabytes(cost.memory_bytes)} of memory (limit {_gigabytes(MAX_MEMORY_BYTES)})")
    if cost.events > MAX_EVENTS:
        over.append(f"{_count(cost.events)} events (limit {_count(MAX_EVENTS)})")
    if cost.rendered_frames > MAX_RENDERED_FRAMES:
        render_h = cost.rendered_frames / RENDER_FRAMES_PER_S / 3600
        disk = _gigabytes(cost.rendered_frames * FRAME_DISK_BYTES)
        over.append(f"{_count(cost.rendered_frames)} rendered frames (limit {_count(MAX_RENDERED_FRAMES)}; "
                    f"about {render_h:,.1f} h to render and {disk} of frame cache)")
    if not over:
        return cost
    raise ConfigError(
        f"{source}: too large to run: about {' and '.join(over)}, from {_count(cost.keyframes)} keyframes of "
        f"{scenario.agents:,} agents over {_count(scenario.duration_s)} s; {cost.hint}, or pass --allow-large to "
        "run it anyway"
    )
