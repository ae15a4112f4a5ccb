import json
from pathlib import Path

import pytest

BENCH_DIR = Path(__file__).resolve().parent.parent / "results" / "bench"


@pytest.fixture
def bench_report():
    """Write a benchmark's figures to results/bench/<name>.json and print them."""

    def report(name: str, figures: dict) -> None:
        BENCH_DIR.mkdir(parents=True, exist_ok=True)
        (BENCH_DIR / f"{name}.json").write_text(json.dumps(figures, indent=2) + "\n")
        print(f"\n[{name}] " + json.dumps(figures, indent=2))

    return report
