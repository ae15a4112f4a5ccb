"""Where the project finds shared data and keeps its caches (both overridable by environment)."""

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def shared_data_dir() -> Path:
    """Real external data (TUM frames, traces, maps, vocabulary): ../shared/data beside the project."""
    env = os.environ.get("SLAMSIM_SHARED_DATA")
    return Path(env) if env else PROJECT_ROOT.parent / "shared" / "data"


def cache_dir() -> Path:
    """Content-addressed caches (rendered frames, frontend replays, vocabularies): ignored by git."""
    env = os.environ.get("SLAMSIM_CACHE")
    return Path(env) if env else PROJECT_ROOT / ".cache"


def results_dir() -> Path:
    """Run folders land under results/runs/ (ignored by git)."""
    return PROJECT_ROOT / "results"
