"""Hypothesis strategies of hostile input: values of every kind and size, scenario documents mutated
from a valid one along the schema's own key paths, and the budget of examples (SLAMSIM_FUZZ_SCALE,
1 in `make test`, larger in `make fuzz`)."""

import enum
import os
import types
import typing
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from simulator.experiment.scenario import Scenario

SCALE = float(os.environ.get("SLAMSIM_FUZZ_SCALE", "1"))


def fuzz_settings(examples: int) -> settings:
    """`examples` in `make test` (derandomized: the same cases every run), SCALE times more, random,
    under `make fuzz`."""
    return settings(max_examples=max(1, int(examples * SCALE)), deadline=None, derandomize=SCALE == 1,
                    database=None, suppress_health_check=list(HealthCheck), print_blob=True)


EXTREME_FLOATS = [0.0, -0.0, -1.0, 1e-300, 5e-324, 1e-9, 0.5, 1.9, 1e6, 1e9, 1e9 + 1, 1e12, 1e308, -1e308,
                  float("inf"), float("-inf"), float("nan")]
EXTREME_INTS = [0, -1, 1, 2, 2**31, 2**32 + 1, 2**53 + 1, 2**63 - 1, 2**63, 2**64, -(2**63) - 1, 10**6, 10**12]

numbers = st.one_of(st.sampled_from(EXTREME_FLOATS), st.sampled_from(EXTREME_INTS), st.floats(),
                    st.integers(min_value=-(2**70), max_value=2**70),
                    st.floats(min_value=0, max_value=200, allow_nan=False))
scalars = st.one_of(numbers, st.booleans(), st.none(), st.text(max_size=12),
                    st.sampled_from(["", "fast", "1e3", "inf", "NaN", "\0", "../..", "a" * 300, "true"]))
values = st.one_of(scalars, st.lists(scalars, max_size=3), st.lists(st.lists(numbers, max_size=3), max_size=3),
                   st.dictionaries(st.text(max_size=6), scalars, max_size=3))

# Sections that need a rendered world, real sequences or the SLAM backend: fuzzed as values, never run.
SLAM_ONLY = {"world", "tum", "frontend", "backend", "calibration", "edge"}


def _strip(tp: Any) -> list[Any]:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _strip(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        return [m for a in typing.get_args(tp) if a is not type(None) for m in _strip(a)]
    return [tp]


def leaf_types(model: type[BaseModel] = Scenario, prefix: str = "") -> dict[str, list[Any]]:
    """Every key path of the schema, down to its values (`link.uplink.loss.rate`, ...), with the
    types it may hold."""
    paths: dict[str, list[Any]] = {}
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        members = _strip(field.annotation)
        paths[path] = members
        if not prefix and name in SLAM_ONLY:
            continue
        for member in members:
            if isinstance(member, type) and issubclass(member, BaseModel):
                paths.update(leaf_types(member, f"{path}."))
    return paths


TYPES = leaf_types()
PATHS = sorted(TYPES)
UNIT_INTERVAL = ("rate", ".p", ".r", "loss_in_bad", "loss_in_good", "correlation")


def typed(path: str) -> st.SearchStrategy[Any]:
    """A value of the type the schema expects at `path`, mostly inside its range."""
    options: list[st.SearchStrategy[Any]] = []
    for tp in TYPES[path]:
        if tp is bool:
            options.append(st.booleans())
        elif tp is int:
            options.append(st.integers(0, 64) | st.sampled_from([1, 1000, 65535, 10**6]))
        elif tp is float:
            if path.endswith(UNIT_INTERVAL):
                options.append(st.floats(0, 1))
            else:
                options.append(st.floats(0, 200, allow_nan=False) | st.sampled_from([1e-3, 1e-6, 1e6, 1e9]))
        elif typing.get_origin(tp) is typing.Literal:
            options.append(st.sampled_from([*typing.get_args(tp), "other"]))
        elif isinstance(tp, type) and issubclass(tp, enum.Enum):
            options.append(st.sampled_from([*(m.value for m in tp), "other"]))
        elif isinstance(tp, type) and issubclass(tp, BaseModel):
            options.append(st.just({}))  # the section with its defaults
    return st.one_of(options) if options else values
BASE = {"name": "fuzz", "duration_s": 5, "drain_s": 2, "agents": 2}


def set_path(doc: dict[str, Any], dotted: str, value: Any) -> None:
    node = doc
    keys = dotted.split(".")
    for key in keys[:-1]:
        child = node.get(key)
        if not isinstance(child, dict):
            child = node[key] = {}
        node = child
    node[keys[-1]] = value


@st.composite
def scenario_documents(draw: st.DrawFn, hostile: bool = True) -> dict[str, Any]:
    """A valid small scenario with 1-3 keys set to other values: of the expected type and mostly in
    range, or (`hostile`) of any kind and size; sometimes with a key of its own."""
    doc: dict[str, Any] = {k: v for k, v in BASE.items()}
    pick = draw(st.randoms(use_true_random=False))  # uniform over the paths (sampled_from favours the first)
    for _ in range(draw(st.integers(1, 3))):
        path = pick.choice(PATHS)
        value = draw(st.one_of(typed(path), _plausible(path), values) if hostile else typed(path))
        set_path(doc, path, value)
    if draw(st.integers(0, 9)) == 0:
        set_path(doc, pick.choice(PATHS) + ".extra", 1)
    return doc


def _plausible(path: str) -> st.SearchStrategy[Any]:
    """Values of the right shape, at and around the bounds (most hostile values are refused early)."""
    if path.endswith(".loss"):
        return st.fixed_dictionaries({"model": st.sampled_from(["none", "bernoulli", "gilbert_elliott", "x"])},
                                     optional={"rate": numbers, "p": numbers, "r": numbers, "loss_in_bad": numbers})
    if path.endswith("windows_s"):
        return st.lists(st.lists(st.floats(min_value=-1, max_value=50), min_size=2, max_size=2), max_size=4)
    if path.endswith(".random"):
        return st.fixed_dictionaries({"mean_on_s": numbers, "mean_off_s": numbers})
    if path.endswith(".queue"):
        return st.one_of(st.fixed_dictionaries({"packets": numbers}), st.fixed_dictionaries({"bytes": numbers}))
    return numbers
