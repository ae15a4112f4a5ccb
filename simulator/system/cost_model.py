"""Deterministic compute time: per stage, seconds = sum(coefficient x work count) on the calibration host.

Every piece of work the simulator charges time for is a stage with its own counts (`calls` always):
the frontend's `tracking` (per frame), the packet's `encode` / `decode` (bytes by codec), and the
backend's stages (`simulator.slam.stage_log.Stage`: insert, loop query and verification, iSAM2
steps, batch optimisations, grid updates, map rebuilds). `slamsim calibrate` fits one non-negative
linear model per stage from timing the real code on realistic workloads and stores, per stage, how
well it fits (R², median and 95th-percentile relative error). A device divides the host seconds by
its `speed` (edge 0.3 = an embedded board three times slower than the calibration host).

A term may be a product of counts, named `a*b` (`variables_reeliminated*graph_nodes`): where the cost of
each unit of work grows with the size of what it works on (a re-eliminated clique is larger in a larger,
loopier graph), the model stays linear in its coefficients and the fit stays a least-squares one.

The packaged `default_calibration.json` is only read; `slamsim calibrate` writes elsewhere.
"""

import functools
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simulator.errors import DataError
from simulator.input_files import read_json

DEFAULT_CALIBRATION = Path(__file__).with_name("default_calibration.json")
FORMAT = "slamsim-calibration/2"
TRACKING = "tracking"
ENCODE = "encode"
DECODE = "decode"
FLOOR_S = 20e-6  # relative errors of calls shorter than this are taken against 20 us (timer noise)
PRODUCT = "*"  # a term named `a*b` is priced on count a times count b


def term_value(term: str, work: Mapping[str, float]) -> float:
    """A term's count in `work`: the count itself, or for `a*b` the product of the two."""
    if PRODUCT not in term:
        return float(work.get(term, 0.0))
    value = 1.0
    for part in term.split(PRODUCT):
        value *= float(work.get(part, 0.0))
    return value


def codec_work(codec: str, raw_bytes: int, packet_bytes: int) -> dict[str, float]:
    """Work of encoding or decoding one packet: its sizes, by codec (each codec has its own rates)."""
    return {"calls": 1.0, f"{codec}_raw_bytes": float(raw_bytes), f"{codec}_packet_bytes": float(packet_bytes)}


def tracking_work(counts: Mapping[str, float]) -> dict[str, float]:
    """Work of tracking one frame: the frontend's operation counts (`TrackingWork`) and one call."""
    return {"calls": 1.0, **{k: float(v) for k, v in counts.items()}}


@dataclass(frozen=True)
class FitQuality:
    """How well a stage's linear model reproduces the calls it was fitted on."""

    samples: int
    r2: float
    median_rel_error: float
    p95_rel_error: float
    measured_median_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "r2": self.r2,
            "median_rel_error": self.median_rel_error,
            "p95_rel_error": self.p95_rel_error,
            "measured_median_s": self.measured_median_s,
        }


@dataclass(frozen=True)
class StageCost:
    """One stage's cost: sum of coefficient x count over the named counts (`calls` is the per-call cost)."""

    coefficients_s: dict[str, float]
    fit: FitQuality | None = None

    def seconds(self, work: Mapping[str, float]) -> float:
        return sum(coef * term_value(key, work) for key, coef in self.coefficients_s.items())

    def to_json(self) -> dict[str, Any]:
        data: dict[str, Any] = {"coefficients_s": dict(self.coefficients_s)}
        if self.fit is not None:
            data["fit"] = self.fit.to_json()
        return data


@dataclass(frozen=True)
class CostModel:
    """Costs of every stage the simulator charges time for, in seconds of the calibration host."""

    stages: dict[str, StageCost]
    host: str = ""
    notes: str = ""
    info: dict[str, Any] = field(default_factory=dict)  # workload, clock, machine load while timing
    source: str = "calibration"

    def seconds(self, stage: str, work: Mapping[str, float]) -> float:
        cost = self.stages.get(str(stage))
        if cost is None:
            raise DataError(
                f"{self.source}: no cost for stage '{stage}' (run `slamsim calibrate` with a workload that runs it)"
            )
        return cost.seconds(work)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "host": self.host,
            "notes": self.notes,
            **self.info,
            "stages": {name: cost.to_json() for name, cost in sorted(self.stages.items())},
        }

    def digest(self) -> str:
        """Names the constants (not the file): enters a run's identity and the sweep's reuse key."""
        blob = json.dumps(self.to_json()["stages"], sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @classmethod
    def from_json(cls, data: Any, source: str = "calibration") -> "CostModel":
        if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(data.get("stages"), dict):
            found = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise DataError(f"{source}: not a {FORMAT} file (format: {found}); re-run `slamsim calibrate`")
        stages = {}
        for name, entry in data["stages"].items():
            try:
                coefficients = {str(k): float(v) for k, v in entry["coefficients_s"].items()}
                fit = FitQuality(**entry["fit"]) if "fit" in entry else None
            except (KeyError, TypeError, ValueError, AttributeError) as exc:
                raise DataError(f"{source}: stages.{name}: malformed ({exc})") from None
            negative = [k for k, v in coefficients.items() if v < 0]
            if negative:
                raise DataError(f"{source}: stages.{name}.coefficients_s.{negative[0]} is negative")
            stages[str(name)] = StageCost(coefficients, fit)
        info = {k: v for k, v in data.items() if k not in ("format", "host", "notes", "stages")}
        return cls(stages, str(data.get("host", "")), str(data.get("notes", "")), info, source)

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")


def load_cost_model(path: Path | None = None) -> CostModel:
    """The calibration at `path` (default: the packaged one, read only)."""
    path = Path(path) if path is not None else DEFAULT_CALIBRATION
    if not path.exists():
        raise DataError(f"{path}: no such calibration file (run `slamsim calibrate`)")
    data = read_json(path, error=DataError)  # decoding, nesting, non-finite numbers: one line
    return CostModel.from_json(data, str(path))


def calibration_identity(path: Path | None) -> dict[str, str]:
    """Which calibration a run used: its file and the digest of its constants (a run folder records it;
    a sweep re-runs a point whose calibration changed since)."""
    resolved = Path(path) if path is not None else DEFAULT_CALIBRATION
    return {"path": str(resolved), "digest": _digest_of(str(resolved.resolve()), resolved.stat().st_mtime_ns)}


@functools.lru_cache(maxsize=64)
def _digest_of(path: str, mtime_ns: int) -> str:
    del mtime_ns  # part of the cache key only: a rewritten file is read again
    return load_cost_model(Path(path)).digest()
