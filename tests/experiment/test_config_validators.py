"""Every validator branch of the net and system configs and of the scenario's own checks
(simulator/net/config.py, simulator/system/config.py, simulator/experiment/scenario.py) gives a
one-line ConfigError that names the key and the value.

- Every bounded field (`in_range`, probabilities, correlations), found by walking the config models,
  is given a value above its range and one below: the error names the key path, the range and the
  value.
- Every model-level check (`raise ValueError` in a validator) has a case below; a coverage check
  reads the three files and fails if one of their `raise ValueError(...)` messages has no case.
"""

import ast
import inspect
import re
import types
import typing
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from simulator.config_types import (
    _non_negative,
    _positive,
    _probability,
    _unit_interval_open_right,
)
from simulator.errors import ConfigError
from simulator.experiment.scenario import Scenario, scenario_from_dict, set_dotted
from simulator.net.config import BernoulliLoss, GilbertElliottLoss

SOURCE = "bad.yaml"
BASE: dict[str, Any] = {"name": "t", "duration_s": 10}
SIMULATOR = Path(__file__).resolve().parents[2] / "simulator"
VALIDATOR_FILES = ("net/config.py", "system/config.py", "experiment/scenario.py")
# the sections of a scenario the net and system layers define (frontend, backend, world: their own tests)
SECTIONS = ("synthetic", "link", "protocol", "memory", "cloud", "output", "edge")
# a loss model's fields are reached through its tag; a trace's through its required keys
UNION_BASES = {BernoulliLoss: {"model": "bernoulli"}, GilbertElliottLoss: {"model": "gilbert_elliott", "p": 0.1}}


def load(raw: dict[str, Any]) -> Scenario:
    return scenario_from_dict(raw, SOURCE)


# --- every bounded field ------------------------------------------------------------------------
def _bounds(metadata: list[Any]) -> tuple[float, float, bool, str] | None:
    """(low, high, low_open, message) of a field's range validator, if it has one."""
    for item in metadata:
        func = getattr(item, "func", None)
        if func is None:
            continue
        if func is _probability:
            return 0.0, 1.0, False, "must be in [0, 1]"
        if func is _unit_interval_open_right:
            return 0.0, 1.0 - 1e-16, False, "must be in [0, 1)"
        if func in (_positive, _non_negative):
            raise AssertionError("a bare positive/non-negative field: add its case to this test")
        nonlocals = inspect.getclosurevars(func).nonlocals
        if {"low", "high", "low_open", "message"} <= nonlocals.keys():
            return nonlocals["low"], nonlocals["high"], nonlocals["low_open"], nonlocals["message"]
    return None


def _members(annotation: Any) -> list[Any]:
    """The types a field may hold (Optional and unions unpacked, Annotated kept)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return [m for arg in typing.get_args(annotation) for m in _members(arg) if m is not type(None)]
    return [annotation]


def bounded_fields(model: type[BaseModel], prefix: tuple[str, ...], base: dict[str, Any]):
    """(dotted path, enclosing mapping to write, low, high, low_open, message, is_int) for every bounded field."""
    for name, field in model.model_fields.items():
        path = (*prefix, name)
        bounds = _bounds(field.metadata)
        if bounds is not None:
            is_int = field.annotation is int or "int" in str(field.annotation).lower()
            yield ".".join(path), base, *bounds, is_int
        for member in _members(field.annotation):
            inner = typing.get_args(member)[0] if typing.get_origin(member) is typing.Annotated else member
            if isinstance(inner, type) and issubclass(inner, BaseModel):
                member_base = UNION_BASES.get(inner, {})
                if name == "trace":
                    member_base = {"format": "mahimahi", "path": "trace.txt"}
                if name == "random":
                    member_base = {"mean_on_s": 5.0, "mean_off_s": 1.0}
                yield from bounded_fields(inner, path, {**base, ".".join(path): member_base})
            elif typing.get_origin(member) is typing.Annotated:
                bounds = _bounds(list(typing.get_args(member)[1:]))
                if bounds is not None:  # an Optional bounded field: Annotated inside the union
                    yield ".".join(path), base, *bounds, typing.get_args(member)[0] is int


def _top_level_and_sections():
    for name in ("seed", "duration_s", "drain_s", "agents"):
        field = Scenario.model_fields[name]
        yield name, {}, *_bounds(field.metadata), name in ("seed", "agents")
    for section in SECTIONS:
        model = Scenario.model_fields[section].annotation
        yield from bounded_fields(model, (section,), {})


def _range_cases():
    cases = []
    for path, base, low, high, low_open, message, is_int in _top_level_and_sections():
        above = high + 1 if is_int else (high * 10 if high > 0 else 1.0)
        below = low if low_open else (low - 1 if is_int else (low - 1.0 if low <= 0 else low / 10))
        if path.endswith("jitter_correlation"):
            above = 1.0  # [0, 1): 1 itself is out
        for side, value in (("above", above), ("below", below)):
            cases.append(pytest.param(path, base, value, message, id=f"{path}-{side}"))
    return cases


RANGE_CASES = _range_cases()


def test_the_walk_finds_the_bounded_fields():
    paths = {case.values[0] for case in RANGE_CASES}
    assert len(paths) >= 60
    assert {
        "seed",
        "agents",
        "link.uplink.bandwidth_mbps",
        "link.downlink.loss.rate",
        "link.uplink.loss.loss_in_bad",
        "link.uplink.trace.scale",
        "link.uplink.queue.bytes",
        "link.uplink.outages.random.mean_on_s",
        "link.tcp.min_rto_ms",
        "protocol.backoff_factor",
        "protocol.max_retries",
        "protocol.max_queue_keyframes",
        "synthetic.rate_hz",
        "memory.budget_mb",
        "cloud.cores",
        "output.timeseries_interval_s",
        "edge.speed",
    } <= paths


@pytest.mark.parametrize("path,bases,value,message", RANGE_CASES)
def test_every_bounded_field_names_key_range_and_value(path, bases, value, message):
    raw = {**BASE, "agents": 2}
    for where, base in bases.items():  # enclosing sections that need keys of their own (a loss model's tag)
        set_dotted(raw, where, dict(base))
    set_dotted(raw, path, value)
    with pytest.raises(ConfigError, match=f"^{re.escape(f'{SOURCE}: {path} {message}, got {value}')}$"):
        load(raw)


# --- every model-level check --------------------------------------------------------------------
TUM = {"sequences": ["a", "b"]}
MODEL_CASES = [
    # net/config.py
    (
        {"link": {"uplink": {"loss": {"model": "gilbert_elliott", "p": 0, "r": 0}}}},
        r"link.uplink.loss: p \(0.0\) and r \(0.0\) cannot both be 0 \(the chain never moves\)",
    ),
    (
        {"link": {"uplink": {"outages": {"windows_s": [[5, 1]]}}}},
        r"link.uplink.outages: window \[5.0, 1.0\] must end after it starts",
    ),
    (
        {"link": {"downlink": {"outages": {"windows_s": [[1, 5], [4, 8]]}}}},
        r"link.downlink.outages: windows overlap: \[1.0, 5.0\] and \[4.0, 8.0\]",
    ),
    (
        {"link": {"uplink": {"queue": {"packets": 10, "bytes": 5000}}}},
        r"link.uplink.queue: give either packets or bytes, not both \(packets: 10, bytes: 5000\)",
    ),
    (
        {"link": {"uplink": {"bandwidth_mbps": 5, "trace": {"format": "mahimahi", "path": "x.txt"}}}},
        r"link.uplink: give either bandwidth_mbps or trace, not both \(bandwidth_mbps: 5.0, trace: x.txt\)",
    ),
    (
        {"link": {"tcp": {"min_rto_ms": 300, "max_rto_ms": 200}}},
        r"link.tcp: max_rto_ms \(200.0\) must be >= min_rto_ms \(300.0\)",
    ),
    (
        {"link": {"transport": "tcp", "tcp": {"header_bytes": 1500}}},
        r"link: uplink.mtu_bytes \(1500\) must exceed tcp.header_bytes \(1500\)",
    ),
    (
        {"link": {"transport": "tcp", "downlink": {"mtu_bytes": 100}, "tcp": {"header_bytes": 120}}},
        r"link: downlink.mtu_bytes \(100\) must exceed tcp.header_bytes \(120\)",
    ),
    (
        {"protocol": {"ack_timeout_ms": 5000, "max_timeout_ms": 1000}},
        r"protocol: max_timeout_ms \(1000.0\) must be >= ack_timeout_ms \(5000.0\)",
    ),
    # system/config.py: how compute time is charged
    ({"timing": "fast"}, r"timing must be model, measured or \{model: PATH\}, got 'fast'$"),
    ({"timing": {"measured": True, "model": "x.json"}}, r"timing: gives both measured and a model file$"),
    # experiment/scenario.py: the name
    ({"name": " "}, r"name must be a non-empty name, got ' '$"),
    ({"name": "x" * 201}, r"name must be at most 200 characters \(it has 201\), got 'xxx"),
    ({"name": "a\nb"}, r"name must not hold control characters \(NUL, newline, ...\), got 'a\\nb'"),
    # the scenario's cross-section checks
    ({"source": "world"}, r"\(top level\): source: world needs a world section"),
    ({"source": "tum"}, r"\(top level\): source: tum needs a tum section with sequences"),
    ({"source": "tum", "agents": 3, "tum": TUM}, r"agents \(3\) must equal the number of tum.sequences \(2\)"),
    ({"source": "euroc"}, r"\(top level\): source: euroc needs a euroc section with sequences"),
    ({"source": "euroc", "agents": 1, "euroc": TUM}, r"agents \(1\) must equal the number of euroc.sequences \(2\)"),
    (
        {"mode": "local"},
        r"mode: local runs the real backend: it needs source world, tum or euroc, got source: synthetic",
    ),
    (
        {"backend": {"anchoring": "known_initial_poses"}},
        r"backend.anchoring known_initial_poses needs source: world \(the robots' start poses\), got source: synthetic",
    ),
    ({"agents": 2, "link": {"agents_per_cell": 5}}, r"link.agents_per_cell \(5\) is larger than agents \(2\)"),
    (
        {"synthetic": {"mean_size_mb": 2.0}, "link": {"uplink": {"bandwidth_mbps": 10, "queue": {"packets": 100}}}},
        r"a keyframe of 2,000,000 bytes is 1,334 packets of link.uplink.mtu_bytes, more than its queue holds "
        r"\(link.uplink.queue.packets: 100\): it could never be sent; raise the queue limit$",
    ),
    (
        {"synthetic": {"mean_size_mb": 2.0}, "link": {"uplink": {"bandwidth_mbps": 10, "queue": {"bytes": 10**6}}}},
        r"a keyframe of 2,000,000 bytes is larger than link.uplink.queue.bytes \(1,000,000\): it could never be sent",
    ),
    (
        {"protocol": {"ack_size_bytes": 3001}, "link": {"downlink": {"bandwidth_mbps": 1, "queue": {"packets": 2}}}},
        r"an ACK of 3,001 bytes is 3 packets of link.downlink.mtu_bytes, more than its queue holds "
        r"\(link.downlink.queue.packets: 2\)",
    ),
    (
        {"protocol": {"ack_size_bytes": 100}, "link": {"downlink": {"bandwidth_mbps": 1, "queue": {"bytes": 99}}}},
        r"an ACK of 100 bytes is larger than link.downlink.queue.bytes \(99\)",
    ),
]


@pytest.mark.parametrize("body,message", MODEL_CASES, ids=[f"check{i}" for i in range(len(MODEL_CASES))])
def test_every_model_check_names_key_and_value(body, message):
    with pytest.raises(ConfigError, match=f"^{re.escape(SOURCE)}: (\\(top level\\): )?({message})"):
        load({**BASE, **body})


@pytest.mark.parametrize(
    "window,message",
    [
        ([-1, 5], r"link.uplink.outages.windows_s\[0\]\[0\] must be in \[0, 1e9\] s, got -1$"),
        ([1, 2e9], r"link.uplink.outages.windows_s\[0\]\[1\] must be in \[0, 1e9\] s, got 2000000000.0$"),
    ],
)
def test_an_outage_window_out_of_range_names_its_index(window, message):
    """Outage times are list items, which the field walk does not reach."""
    with pytest.raises(ConfigError, match=message):
        load({**BASE, "link": {"uplink": {"outages": {"windows_s": [window]}}}})


WORLD_MESSAGE = r"agents \(3\) must equal the number of world.robots \(2\)"


def test_a_world_whose_robots_do_not_match_agents_names_both():
    """The one check that needs a world section: taken from the shipped default scenario."""
    import yaml

    world = yaml.safe_load((SIMULATOR.parent / "scenarios" / "basic_2agents.yaml").read_text())["world"]
    with pytest.raises(ConfigError, match=WORLD_MESSAGE):
        load({**BASE, "source": "world", "agents": 3, "world": world})


def test_a_bad_override_path_names_it():
    with pytest.raises(ConfigError, match=r"sweep.yaml: cannot set link.uplink.delay_ms: uplink is not a mapping"):
        set_dotted({"link": {"uplink": 5}}, "link.uplink.delay_ms", 1.0, "sweep.yaml")


def _normal(text: str) -> str:
    return " ".join(re.sub(r"[^a-z0-9_]+", " ", text.replace("\\", "").lower()).split())


def _raised_messages(path: Path) -> list[str]:
    """The longest literal piece of every `raise ValueError(...)` message in a file (f-strings: their
    constant parts; a message held in a variable, as in_range's, has none and is left to the walk)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not (isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call)):
            continue
        if getattr(node.exc.func, "id", "") != "ValueError":
            continue
        parts = [
            sub.value
            for arg in node.exc.args
            for sub in ast.walk(arg)
            if isinstance(sub, ast.Constant) and isinstance(sub.value, str)
        ]
        if parts:
            found.append(max(parts, key=len))
    return found


def test_every_raise_in_the_validators_has_a_case():
    """A new check in one of the three files must come with its case in MODEL_CASES."""
    expected = [_normal(message) for _, message in MODEL_CASES] + [_normal(WORLD_MESSAGE)]
    raised = [m for f in VALIDATOR_FILES for m in _raised_messages(SIMULATOR / f)]
    assert len(raised) >= 18
    for literal in raised:
        assert any(_normal(literal) in e for e in expected), f"no case in MODEL_CASES for the check {literal!r}"
