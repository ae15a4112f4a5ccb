"""Read just the world part of a scenario file (`name`, `duration_s`, `seed`, `world:`).

The full scenario schema (links, protocol, frontend, backend) belongs to the experiment layer; this
reader lets `slamsim record` work on any scenario file and ignores the sections it does not own.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from simulator.config_errors import validated
from simulator.errors import ConfigError
from simulator.input_files import read_yaml_mapping
from simulator.rng import MAX_SEED
from simulator.world.config import WorldConfig


@dataclass(frozen=True)
class WorldRequest:
    name: str
    world: WorldConfig
    duration_s: float
    seed: int
    source: Path


def load_world_request(path: Path) -> WorldRequest:
    """Validate the world-related keys of a scenario YAML; errors name the file and the key path."""
    data = read_yaml_mapping(path)  # bounded, UTF-8, finite numbers (simulator.input_files)
    if data.get("world") is None:
        raise ConfigError(f"{path}: no world: section (nothing to record)")
    duration = data.get("duration_s")
    if isinstance(duration, bool) or not isinstance(duration, int | float) or duration <= 0:
        raise ConfigError(f"{path}: duration_s must be a positive number, got {duration!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"{path}: seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    world = validated(WorldConfig, data["world"], path, prefix=("world",))
    return WorldRequest(str(data.get("name", Path(path).stem)), world, float(duration), seed, Path(path))
