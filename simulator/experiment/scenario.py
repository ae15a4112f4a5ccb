"""The scenario file: one typed schema that rejects unknown keys, with units in every name."""

import copy
import hashlib
import json
import re
import unicodedata
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator

from simulator.config_errors import validated
from simulator.config_types import DurationS, NonNegativeDurationS, Seed, StrictModel, in_range
from simulator.errors import ConfigError
from simulator.input_files import read_yaml_mapping
from simulator.paths import resolve_input_path
from simulator.slam.backend_config import Anchoring, BackendConfig
from simulator.slam.frontend_config import FrontendConfig
from simulator.system.config import (
    CloudConfig,
    EdgeConfig,
    EurocSourceConfig,
    LinkConfig,
    MemoryConfig,
    Mode,
    NetworkConfig,
    OutputConfig,
    ProtocolConfig,
    RobotReplayConfig,
    SourceKind,
    SyntheticSourceConfig,
    TimingConfig,
    Transport,
    TumSourceConfig,
)
from simulator.world.config import WorldConfig

MAX_AGENTS = 1_000_000  # (a run of many agents is also held to the pre-flight size limit)
MAX_NAME_CHARS = 200


def check_name(value: str) -> str:
    """A scenario or sweep name: 1-200 printable characters (it becomes part of folder names)."""
    if not value.strip():
        raise ValueError("must be a non-empty name")
    if len(value) > MAX_NAME_CHARS:
        raise ValueError(f"must be at most {MAX_NAME_CHARS} characters (it has {len(value)})")
    if any(unicodedata.category(c).startswith("C") for c in value):
        raise ValueError("must not hold control characters (NUL, newline, ...)")
    return value


class Scenario(StrictModel):
    name: str
    description: str = ""
    seed: Seed = 0
    duration_s: DurationS
    drain_s: NonNegativeDurationS = 30.0  # after the sources stop, let queues drain (ends early when empty)
    agents: Annotated[int, in_range(1, MAX_AGENTS)] = 2
    source: SourceKind = SourceKind.SYNTHETIC
    synthetic: SyntheticSourceConfig = Field(default_factory=SyntheticSourceConfig)
    link: NetworkConfig = Field(default_factory=NetworkConfig)
    protocol: ProtocolConfig = Field(default_factory=ProtocolConfig)
    memory: MemoryConfig = Field(default_factory=MemoryConfig)
    cloud: CloudConfig = Field(default_factory=CloudConfig)
    output: OutputConfig = Field(default_factory=OutputConfig)
    mode: Mode = Mode.CLOUD_EDGE
    timing: TimingConfig = Field(default_factory=TimingConfig)  # model (default) | measured | {model: PATH}
    edge: EdgeConfig = Field(default_factory=EdgeConfig)
    world: WorldConfig | None = None  # source: world (rendered frames)
    robot_replay: RobotReplayConfig | None = None  # more agents than world.robots: they replay recordings
    tum: TumSourceConfig | None = None  # source: tum (real sequences)
    euroc: EurocSourceConfig | None = None  # source: euroc (real stereo sequences)
    frontend: FrontendConfig = Field(default_factory=FrontendConfig)  # the edge's visual odometry
    backend: BackendConfig = Field(default_factory=BackendConfig)  # the cloud's loop closure, graph, maps

    @field_validator("name")
    @classmethod
    def _name(cls, value: str) -> str:
        return check_name(value)

    @model_validator(mode="after")
    def _cells(self) -> "Scenario":
        if self.world is not None and "agents" not in self.model_fields_set:
            self.__dict__["agents"] = len(self.world.robots)  # one agent per robot
        if self.source is SourceKind.WORLD and self.world is None:
            raise ValueError("source: world needs a world section")
        recorded = {SourceKind.TUM: self.tum, SourceKind.EUROC: self.euroc}
        if self.source in recorded:
            section = recorded[self.source]
            if section is None:
                raise ValueError(f"source: {self.source} needs a {self.source} section with sequences")
            if "agents" not in self.model_fields_set:
                self.__dict__["agents"] = len(section.sequences)
            if self.agents != len(section.sequences):
                raise ValueError(
                    f"agents ({self.agents}) must equal the number of {self.source}.sequences "
                    f"({len(section.sequences)})"
                )
        if self.mode is Mode.LOCAL and self.source is SourceKind.SYNTHETIC:
            raise ValueError(
                f"mode: local runs the real backend: it needs source world, tum or euroc, got source: {self.source}"
            )
        robots = len(self.world.robots) if self.world is not None else self.agents
        if self.agents != robots and self.robot_replay is None:
            raise ValueError(f"agents ({self.agents}) must equal the number of world.robots ({robots}) "
                             "(or give a robot_replay section)")
        if self.backend.anchoring is Anchoring.KNOWN_INITIAL_POSES and self.source is not SourceKind.WORLD:
            raise ValueError(
                "backend.anchoring known_initial_poses needs source: world (the robots' start poses), "
                f"got source: {self.source}"
            )
        cell = self.link.agents_per_cell
        if cell is not None and cell > self.agents:
            raise ValueError(f"link.agents_per_cell ({cell}) is larger than agents ({self.agents})")
        if self.link.transport is Transport.TCP:
            return self  # TCP sends segments: a keyframe larger than the queue still gets through
        if self.source is SourceKind.SYNTHETIC and self.synthetic.size_distribution == "constant":
            _must_fit("link.uplink", self.link.uplink, int(self.synthetic.mean_size_mb * 1e6), "a keyframe")
        _must_fit("link.downlink", self.link.downlink, self.protocol.ack_size_bytes, "an ACK")
        return self


def _must_fit(where: str, link: LinkConfig, size_bytes: int, what: str) -> None:
    """A message larger than a rate-limited link's drop-tail queue is refused every time it is sent:
    the run would 'complete' having delivered nothing, so such a scenario is an error."""
    if not link.rate_limited:
        return
    packets = -(-size_bytes // link.mtu_bytes)
    limit = link.queue.limit_packets
    if limit is not None and packets > limit:
        raise ValueError(
            f"{what} of {size_bytes:,} bytes is {packets:,} packets of {where}.mtu_bytes, more than its queue holds "
            f"({where}.queue.packets: {limit:,}): it could never be sent; raise the queue limit"
        )
    if link.queue.bytes is not None and size_bytes > link.queue.bytes:
        raise ValueError(
            f"{what} of {size_bytes:,} bytes is larger than {where}.queue.bytes ({link.queue.bytes:,}): it could "
            "never be sent; raise the queue limit"
        )


def set_dotted(data: dict[str, Any], dotted: str, value: Any, where: Path | str = "overrides") -> None:
    """Set `link.uplink.bandwidth_mbps` in a nested dict, creating mappings on the way (errors name
    `where`, the file that asked for it)."""
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        child = node.get(key)
        if child is None:
            child = node[key] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"{where}: cannot set {dotted}: {key} is not a mapping")
        node = child
    node[keys[-1]] = value


def _resolve_relative_paths(raw: dict[str, Any], base_dir: Path) -> None:
    """Trace paths are relative to the scenario file, else to the project root (resolve_input_path)."""
    for direction in ("uplink", "downlink"):
        trace = raw.get("link", {}).get(direction, {}) if isinstance(raw.get("link"), dict) else {}
        if isinstance(trace, dict) and isinstance(trace.get("trace"), dict):
            path = trace["trace"].get("path")
            if isinstance(path, str):
                trace["trace"]["path"] = str(resolve_input_path(path, base_dir))


def _resolve_data_paths(raw: dict[str, Any], base_dir: Path) -> None:
    """TUM and EuRoC sequence, calibration (`timing.model`) and vocabulary paths: as trace paths
    (resolve_input_path)."""

    def resolve(value: Any) -> Any:
        return str(resolve_input_path(value, base_dir)) if isinstance(value, str) else value

    for kind in ("tum", "euroc"):
        section = raw.get(kind)
        if isinstance(section, dict) and isinstance(section.get("sequences"), list):
            section["sequences"] = [resolve(v) for v in section["sequences"]]
    timing = raw.get("timing")
    if isinstance(timing, dict) and "model" in timing:
        timing["model"] = resolve(timing["model"])
    vocabulary = raw.get("backend", {}).get("vocabulary") if isinstance(raw.get("backend"), dict) else None
    if isinstance(vocabulary, dict):
        for key in ("dbow2_path", "trained_path"):
            if key in vocabulary:
                vocabulary[key] = resolve(vocabulary[key])


def scenario_from_dict(raw: dict[str, Any], source: str | Path = "<scenario>") -> Scenario:
    return validated(Scenario, raw, source)


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None, seed: int | None = None) -> Scenario:
    """Load and validate a scenario file; `overrides` maps dotted paths to values (sweeps)."""
    path = Path(path)
    raw = load_raw_scenario(path, overrides, seed)
    return scenario_from_dict(raw, path)


def load_raw_scenario(
    path: Path, overrides: dict[str, Any] | None = None, seed: int | None = None, where: Path | str | None = None
) -> dict[str, Any]:
    """The scenario file's mapping with `overrides` (dotted path -> value, from `where`) applied."""
    raw = copy.deepcopy(read_yaml_mapping(path))
    for dotted, value in (overrides or {}).items():
        set_dotted(raw, dotted, value, where if where is not None else path)
    if seed is not None:
        raw["seed"] = seed
    _resolve_relative_paths(raw, path.parent)
    _resolve_data_paths(raw, path.parent)
    return raw


def resolved_config(scenario: Scenario) -> dict[str, Any]:
    return scenario.model_dump(mode="json")


FOLDER_NAME_CHARS = 80  # of the name part; the config hash keeps folder names unique


def safe_name(name: str) -> str:
    """`name` made safe as part of a folder name on any file system: only letters, digits and ._+=-
    (anything else, path separators and NUL included, becomes '_'), no leading dot, at most
    FOLDER_NAME_CHARS characters. `name: ../../x` cannot leave the results folder."""
    return re.sub(r"[^A-Za-z0-9._+=-]+", "_", name).lstrip(".")[:FOLDER_NAME_CHARS] or "run"


def folder_name(name: str, config_hash: str) -> str:
    """`<safe name>-<hash>`: a run's folder."""
    return f"{safe_name(name)}-{config_hash}"


def run_folder_name(scenario: Scenario) -> str:
    return folder_name(scenario.name, config_hash(scenario))


def config_hash(scenario: Scenario) -> str:
    """Hash of the resolved config (every default filled in): names a run folder and keys caches."""
    blob = json.dumps(resolved_config(scenario), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
