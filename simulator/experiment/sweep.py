"""Sweep files: a base scenario plus parameter axes by dotted path, expanded into run points.

```yaml
name: link_bandwidth
experiment: bandwidth              # which figure/table reads it (see Experiment)
base: ../link/baseline_2agents.yaml  # relative to the sweep file
set: {duration_s: 60, link.agents_per_cell: 2}   # overrides applied to every point
axes:                              # dotted path -> values (or {name, values, labels})
  link.uplink.bandwidth_mbps: [100, 50, 30]
mode: grid                         # grid: cartesian product in file order; zip: axes side by side
repeats: 1                         # > 1: repeat k runs with seed derived_seed(seed, "repeat", k)
```

The axis named `scenario` takes base scenario files as values (Table 5: one file per scene and
agent count). Every point is validated while expanding, so a typo in an axis path is a `ConfigError`
before anything runs.
"""

import itertools
import json
import math
import re
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator

from simulator.config_errors import validated
from simulator.config_types import StrictModel, in_range
from simulator.errors import ConfigError
from simulator.experiment.preflight import check_run_size
from simulator.experiment.scenario import (
    Scenario,
    config_hash,
    folder_name,
    load_raw_scenario,
    read_yaml_mapping,
    scenario_from_dict,
)
from simulator.experiment.summary_columns import is_summary_column
from simulator.rng import derived_seed

SCENARIO_AXIS = "scenario"
SCENARIO_AXIS_NAME = "scenario_file"  # its summary column ("scenario" holds the scenario's name)
MAX_REPEATS = 1000
MAX_POINTS = 10_000  # every point is validated while expanding, and each is at least one run
_PLAIN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+=-]{0,79}")


class Experiment(StrEnum):
    """What a sweep reproduces; figures and tables find their sweeps by this tag."""

    BANDWIDTH = "bandwidth"  # Fig. 8
    DELAY = "delay"  # Fig. 9 (left)
    JITTER = "jitter"  # Fig. 9 (right)
    LOSS = "loss"  # Fig. 10
    OUTAGE = "outage"  # Fig. 11 and Q_t / M_edge over time
    LOOP_CLOSURE = "loop_closure"  # Fig. 12
    STRESS = "stress"  # Table 6 and Q_t / M_edge over time
    AGENTS_SCENE = "agents_scene"  # Table 5, Fig. 4 and 7
    RUNTIME = "runtime"  # Tables 1-3
    STEREO = "stereo"  # Table 4
    EDGE_SPEED = "edge_speed"  # tracking, frames skipped, APE against edge speed, local vs cloud-edge
    AGENTS_LOAD = "agents_load"  # the cloud under the load of many agents (section 4.4)
    SCALE = "scale"  # fleet runs (no paper figure)
    TCP_DELAY = "tcp_delay"  # Fig. 9 (left) over link.transport tcp
    TCP_JITTER = "tcp_jitter"  # Fig. 9 (right) over link.transport tcp
    TCP_LOSS = "tcp_loss"  # Fig. 10 over link.transport tcp
    TCP_MATHIS = "tcp_mathis"  # TCP's loss-limited goodput across delay and loss
    OTHER = "other"


class SweepMode(StrEnum):
    GRID = "grid"
    ZIP = "zip"


class AxisSpec(StrictModel):
    """One axis: the values set at `path`; `labels` name them in the summary (e.g. outage seconds for a
    list of windows), `name` is the summary column (default: the last key of the path)."""

    values: list[Any] = Field(min_length=1)
    labels: list[Any] | None = None
    name: Annotated[str, Field(min_length=1, max_length=200)] | None = None

    @model_validator(mode="after")
    def _labels_match(self) -> "AxisSpec":
        if self.labels is not None and len(self.labels) != len(self.values):
            raise ValueError(f"has {len(self.labels)} labels for {len(self.values)} values")
        return self


class SweepFile(StrictModel):
    name: str
    description: str = ""
    experiment: Experiment = Experiment.OTHER
    base: Path | None = None
    set: dict[str, Any] = Field(default_factory=dict)
    axes: dict[str, AxisSpec] = Field(default_factory=dict)  # a plain list is its `values`
    mode: SweepMode = SweepMode.GRID
    repeats: Annotated[int, in_range(1, MAX_REPEATS)] = 1

    @field_validator("name")
    @classmethod
    def _name_is_a_folder(cls, value: str) -> str:
        if not _PLAIN_NAME.fullmatch(value):
            raise ValueError("must be a plain folder name: up to 80 letters, digits and . _ + = - (no leading .)")
        return value

    @field_validator("axes", mode="before")
    @classmethod
    def _plain_lists_are_values(cls, value: Any) -> Any:
        if isinstance(value, dict):
            return {k: {"values": v} if isinstance(v, list) else v for k, v in value.items()}
        return value

    @model_validator(mode="after")
    def _check(self) -> "SweepFile":
        if self.base is None and SCENARIO_AXIS not in self.axes:
            raise ValueError(f"needs a base scenario or a '{SCENARIO_AXIS}' axis")
        if self.base is not None and SCENARIO_AXIS in self.axes:
            raise ValueError(f"give either base or a '{SCENARIO_AXIS}' axis, not both")
        lengths = [len(v.values) for v in self.axes.values()]
        if self.mode is SweepMode.ZIP:
            if len(set(lengths)) > 1:
                raise ValueError(f"mode zip needs axes of equal length, got lengths {sorted(set(lengths))}")
            lengths = lengths[:1]
        points = math.prod(lengths) * self.repeats
        if points > MAX_POINTS:
            raise ValueError(f"expands to {points:,} points (axes x repeats), more than the limit of {MAX_POINTS:,}")
        return self


@dataclass(frozen=True)
class Axis:
    path: str
    name: str
    values: tuple[Any, ...]
    labels: tuple[Any, ...]


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: where it comes from, its resolved scenario and the key of its folder."""

    index: int
    repeat: int
    axis_values: dict[str, Any]  # axis name -> label (or the value itself)
    scenario_file: Path
    raw: dict[str, Any]  # the resolved scenario as a mapping (picklable, sent to workers)
    seed: int
    config_hash: str
    scenario_name: str
    source: str  # synthetic (link-only) | world | tum

    @property
    def folder_name(self) -> str:
        return folder_name(self.scenario_name, self.config_hash)


@dataclass(frozen=True)
class Sweep:
    name: str
    description: str
    experiment: Experiment
    source_file: Path
    axes: tuple[Axis, ...]
    mode: SweepMode
    repeats: int
    points: tuple[SweepPoint, ...]

    def describe(self) -> dict[str, Any]:
        """The sweep as written to sweep.json (figures read the experiment tag and axes from it)."""
        return {
            "name": self.name, "description": self.description, "experiment": str(self.experiment),
            "source_file": str(self.source_file), "mode": str(self.mode), "repeats": self.repeats,
            "axes": [{"path": a.path, "name": a.name, "values": list(a.values), "labels": list(a.labels)}
                     for a in self.axes],
            "points": len(self.points),
        }


INT64_MAX = 2**63 - 1


def _label(value: Any) -> Any:
    """A summary cell for an axis value: a scalar as is, anything else (a list of outage windows, a
    mapping, an integer beyond int64) as its JSON text."""
    if value is None or isinstance(value, bool | float | str):
        return value
    if isinstance(value, int) and -INT64_MAX - 1 <= value <= INT64_MAX:
        return value
    return json.dumps(value, sort_keys=True, default=str)


def _axes(spec: SweepFile, source_file: Path) -> list[Axis]:
    sweep_dir = source_file.parent
    axes = []
    for path, axis in spec.axes.items():
        values: list[Any] = list(axis.values)
        default_labels: list[Any] = [_label(v) for v in values]
        if path == SCENARIO_AXIS:
            values = [str((sweep_dir / str(v)).resolve()) for v in values]
            default_labels = [Path(str(v)).stem for v in axis.values]
        labels = [_label(v) for v in axis.labels] if axis.labels is not None else default_labels
        name = axis.name or (SCENARIO_AXIS_NAME if path == SCENARIO_AXIS else path.split(".")[-1])
        if is_summary_column(name):
            raise ConfigError(
                f"{source_file}: axes.{path}: axis name '{name}' is a summary column, give another 'name'"
            )
        axes.append(Axis(path, name, tuple(values), tuple(labels)))
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise ConfigError(f"{source_file}: axes: names repeat: {names} (give the axes distinct 'name's)")
    return axes


def _combinations(axes: list[Axis], mode: SweepMode) -> list[tuple[int, ...]]:
    if not axes:
        return [()]
    if mode is SweepMode.ZIP:
        return [tuple([i] * len(axes)) for i in range(len(axes[0].values))]
    return list(itertools.product(*(range(len(a.values)) for a in axes)))


def load_sweep(path: str | Path, allow_large: bool = False) -> Sweep:
    """Read, validate and expand a sweep file into its points (every point's scenario validated and
    held to the pre-flight size limit unless `allow_large`)."""
    path = Path(path)
    raw = read_yaml_mapping(path)
    return expand_sweep(validated(SweepFile, raw, path), path, allow_large)


def expand_sweep(spec: SweepFile, source_file: Path, allow_large: bool = False) -> Sweep:
    sweep_dir = source_file.parent
    axes = _axes(spec, source_file)
    points: list[SweepPoint] = []
    for combo in _combinations(axes, spec.mode):
        overrides = dict(spec.set)
        scenario_file = (sweep_dir / spec.base).resolve() if spec.base is not None else None
        axis_values: dict[str, Any] = {}
        for axis, i in zip(axes, combo, strict=True):
            axis_values[axis.name] = axis.labels[i]
            if axis.path == SCENARIO_AXIS:
                scenario_file = Path(axis.values[i])
            else:
                overrides[axis.path] = axis.values[i]
        assert scenario_file is not None  # the schema demands a base or a scenario axis
        for repeat in range(spec.repeats):
            points.append(_point(
                len(points), repeat, spec.repeats, axis_values, scenario_file, overrides, source_file, allow_large
            ))
    return Sweep(
        name=spec.name, description=spec.description, experiment=spec.experiment, source_file=source_file,
        axes=tuple(axes), mode=spec.mode, repeats=spec.repeats, points=tuple(points),
    )


def _point(
    index: int, repeat: int, repeats: int, axis_values: dict[str, Any], scenario_file: Path,
    overrides: dict[str, Any], source_file: Path, allow_large: bool,
) -> SweepPoint:
    where = f"{source_file} (point {index}: {_describe(axis_values)})"
    raw = load_raw_scenario(scenario_file, overrides, where=where)
    scenario: Scenario = scenario_from_dict(raw, where)
    if repeats > 1:  # from the validated seed: a bad one is named, never coerced
        raw["seed"] = derived_seed(scenario.seed, "repeat", repeat)
        scenario = scenario_from_dict(raw, where)
    check_run_size(scenario, where, allow_large)
    return SweepPoint(
        index=index, repeat=repeat, axis_values=dict(axis_values), scenario_file=scenario_file, raw=raw,
        seed=scenario.seed, config_hash=config_hash(scenario), scenario_name=scenario.name,
        source=str(scenario.source),
    )


def _describe(axis_values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in axis_values.items()) or "base"


def scenario_of(point: SweepPoint) -> Scenario:
    return scenario_from_dict(point.raw, point.scenario_file)


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
