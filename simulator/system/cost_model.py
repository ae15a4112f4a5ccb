"""Deterministic compute time: seconds = intercept + sum(coefficient x operation count).

The coefficients are fitted by `slamsim calibrate` from timing the real code on this machine
(non-negative least squares over per-call operation counts) and stored as JSON. A side's time is
divided by its speed (edge 0.3 = an embedded board three times slower than the calibration host).
"""

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simulator.errors import DataError
from simulator.input_files import read_json

DEFAULT_CALIBRATION = Path(__file__).with_name("default_calibration.json")


@dataclass(frozen=True)
class LinearCost:
    """One operation's cost: `intercept_s + sum(coef[k] * work[k])` over the named counts."""

    intercept_s: float
    coefficients_s: dict[str, float] = field(default_factory=dict)

    def seconds(self, work: dict[str, float]) -> float:
        total = self.intercept_s
        for key, coef in self.coefficients_s.items():
            total += coef * float(work.get(key, 0.0))
        return total

    def to_json(self) -> dict[str, Any]:
        return {"intercept_s": self.intercept_s, "coefficients_s": self.coefficients_s}


@dataclass(frozen=True)
class CostModel:
    """Costs of the operations the simulator charges time for, on the calibration host."""

    tracking: LinearCost  # Frontend.track per frame, from TrackingWork counts
    encode: LinearCost  # keyframe packet encode, from raw_bytes
    decode: LinearCost  # keyframe packet decode, from packet_bytes
    backend: LinearCost  # CloudBackend.process per keyframe, from BackendWork counts
    insert: LinearCost  # CloudBackend.insert per keyframe (BoW transform, depth scan)
    host: str = ""
    notes: str = ""

    OPERATIONS = ("tracking", "encode", "decode", "backend", "insert")

    def to_json(self) -> dict[str, Any]:
        data: dict[str, Any] = {op: getattr(self, op).to_json() for op in self.OPERATIONS}
        data["host"] = self.host
        data["notes"] = self.notes
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str = "calibration") -> "CostModel":
        try:
            costs = {
                op: LinearCost(
                    float(data[op]["intercept_s"]), {k: float(v) for k, v in data[op]["coefficients_s"].items()}
                )
                for op in cls.OPERATIONS
            }
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{source}: not a slamsim calibration file ({exc})") from None
        for op, cost in costs.items():
            if cost.intercept_s < 0 or any(c < 0 for c in cost.coefficients_s.values()):
                raise DataError(f"{source}: {op} has a negative cost")
        return cls(**costs, host=str(data.get("host", "")), notes=str(data.get("notes", "")))

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")


def load_cost_model(path: Path | None = None) -> CostModel:
    path = Path(path) if path is not None else DEFAULT_CALIBRATION
    if not path.exists():
        raise DataError(f"{path}: no such calibration file (run `slamsim calibrate`)")
    data = read_json(path, error=DataError)  # decoding, nesting, non-finite numbers: one line
    return CostModel.from_json(data, str(path))
