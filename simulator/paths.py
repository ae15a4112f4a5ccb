"""Where the project finds shared data and keeps its caches (both overridable by environment)."""

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def resolve_input_path(path: str | Path, base_dir: Path | None = None) -> Path:
    """A path that a user's file names (a trace, a scene, a sequence, a calibration, a vocabulary):
    absolute as is; relative: beside that file (`base_dir`) if it is there, else under the project root.
    The one rule for every input path (scenario.py, net/traces.py, world/scene_spec.py)."""
    path = Path(path)
    if path.is_absolute():
        return path
    if base_dir is not None and _exists(base_dir / path):
        return base_dir / path
    return PROJECT_ROOT / path


def _exists(path: Path) -> bool:
    """exists(), where a name the file system refuses (too long, ...) is simply not there."""
    try:
        return path.exists()
    except OSError:
        return False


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
