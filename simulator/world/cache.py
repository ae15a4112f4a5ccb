"""Content-addressed cache entries: staged in a temporary folder, sealed by a manifest, renamed atomically.

An entry `cache_dir()/frames/<key>/` is complete only if its `manifest.json` (written last) lists
every file with its size and SHA-256 and carries a digest of that list (the same bytes for the same
content). `verify_entry` checks it before an entry is reused; anything missing, truncated, altered or
unexpected raises `CacheError`, and the caller discards the entry and renders it again.

Each file's SHA-256 is computed once: when the entry is written (or first verified), and the
modification times of the files found intact then are kept beside the entry, in
`<root>/.verified/<entry>.json` (outside the entry, whose file set stays what the manifest lists).
A later reuse checks the file set, the sizes and those times (a stat per file), and hashes only a
file whose time differs (one touched, copied or altered); if its bytes still match, its new time is
kept, so it is hashed once more at most. `checksums=True` (`slamsim record --verify`) hashes every
file. Not caught without it: bytes altered in place with the modification time set back.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from simulator.errors import CacheError
from simulator.paths import cache_dir

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
VERIFIED = ".verified"  # <root>/.verified/<entry>.json: {"digest": the manifest's, "mtime_ns": {file: time}}
MANIFEST_VERSION = 1
_CHUNK = 1 << 20


def frames_root() -> Path:
    return cache_dir() / "frames"


def cache_key(payload: Mapping[str, Any]) -> str:
    """SHA-256 (first 24 hex digits) of the canonical JSON of everything that defines an entry."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def _listing_digest(files: Mapping[str, Mapping[str, Any]]) -> str:
    lines = "".join(f"{name} {f['size']} {f['sha256']}\n" for name, f in sorted(files.items()))
    return hashlib.sha256(lines.encode()).hexdigest()


def _payload_files(directory: Path) -> list[str]:
    return sorted(
        p.relative_to(directory).as_posix()
        for p in directory.rglob("*")
        if p.is_file() and p.name != MANIFEST
    )


def write_manifest(directory: Path, key: str, meta: Mapping[str, Any]) -> None:
    """Seal a staged entry: checksum every file, then write the manifest (atomically, last)."""
    files = {}
    for name in _payload_files(directory):
        path = directory / name
        files[name] = {"size": path.stat().st_size, "sha256": file_sha256(path)}
    manifest = {
        "version": MANIFEST_VERSION,
        "key": key,
        "meta": dict(meta),
        "files": files,
        "digest": _listing_digest(files),
    }
    tmp = directory / (MANIFEST + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
    os.replace(tmp, directory / MANIFEST)


def verify_entry(directory: Path, key: str | None = None, checksums: bool = False) -> dict[str, Any]:
    """The entry's manifest if every file matches it; `CacheError` naming the first problem otherwise.

    The manifest's own digest, the file set, every size and modification time are checked; a file
    whose time differs from the one kept when it was last found intact (or that has none) is hashed,
    and its time kept if the bytes match. `checksums=True` hashes every file (the full check)."""
    path = directory / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise CacheError(f"{directory}: no {MANIFEST} (partial entry)") from None
    except (OSError, ValueError) as exc:
        raise CacheError(f"{directory}: unreadable {MANIFEST}: {exc}") from exc
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict):
        raise CacheError(f"{directory}: malformed {MANIFEST}")
    if manifest.get("version") != MANIFEST_VERSION:
        raise CacheError(f"{directory}: manifest version {manifest.get('version')}, expected {MANIFEST_VERSION}")
    if key is not None and manifest.get("key") != key:
        raise CacheError(f"{directory}: manifest key {manifest.get('key')} != {key}")
    files: dict[str, Any] = manifest["files"]
    try:
        digest_ok = _listing_digest(files) == manifest.get("digest")
    except (KeyError, TypeError):
        digest_ok = False
    if not digest_ok:
        raise CacheError(f"{directory}: manifest digest mismatch (edited or truncated manifest)")
    present = set(_payload_files(directory))
    extra = present - set(files)
    if extra:
        raise CacheError(f"{directory}: unexpected file {sorted(extra)[0]}")
    verified = _read_verified(directory, manifest["digest"])
    times = dict(verified)
    for name, want in sorted(files.items()):
        fpath = directory / name
        if name not in present:
            raise CacheError(f"{directory}: missing {name}")
        stat = fpath.stat()
        if stat.st_size != want["size"]:
            raise CacheError(f"{directory}: {name} has {stat.st_size} bytes, manifest says {want['size']}")
        if checksums or verified.get(name) != stat.st_mtime_ns:
            if file_sha256(fpath) != want["sha256"]:
                raise CacheError(f"{directory}: {name} checksum mismatch")
            times[name] = stat.st_mtime_ns
    if times != verified:
        _write_verified(directory, manifest["digest"], times)
    return manifest


def verified_path(directory: Path) -> Path:
    """Where the times of an entry's files last found intact are kept."""
    return directory.parent / VERIFIED / f"{directory.name}.json"


def _read_verified(directory: Path, digest: str) -> dict[str, int]:
    """The times of files last found intact, if kept for this manifest (else none)."""
    try:
        data = json.loads(verified_path(directory).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("digest") != digest or not isinstance(data.get("mtime_ns"), dict):
        return {}
    return {str(k): v for k, v in data["mtime_ns"].items() if isinstance(v, int)}


def _write_verified(directory: Path, digest: str, times: Mapping[str, int]) -> None:
    """Keep the times of files just found intact. Best effort: if the cache is read-only they are
    hashed again next time, nothing worse. Atomic: a reader sees the old or the new file."""
    path = verified_path(directory)
    try:
        path.parent.mkdir(exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, prefix=f".{path.name}-", delete=False) as tmp:
            tmp.write(json.dumps({"digest": digest, "mtime_ns": dict(times)}, sort_keys=True))
        os.chmod(tmp.name, 0o644)
        os.replace(tmp.name, path)
    except OSError as exc:
        log.debug("%s: could not keep the verified modification times: %s", directory, exc)


def staging_dir(key: str, root: Path | None = None) -> Path:
    """A fresh folder beside the entries (same file system, so the final rename is atomic)."""
    root = frames_root() if root is None else root
    root.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".staging-{key}-{os.getpid()}-", dir=root))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(root: Path | None = None) -> int:
    """Delete staging and discarded folders left by processes that no longer run (killed renders)."""
    root = frames_root() if root is None else root
    if not root.is_dir():
        return 0
    removed = 0
    for path in root.glob(".*-*"):
        parts = path.name.split("-")
        if parts[0] not in (".staging", ".discard") or len(parts) < 3 or not parts[2].isdigit():
            continue
        if not _pid_alive(int(parts[2])):
            shutil.rmtree(path, ignore_errors=True)
            removed += 1
    if removed:
        log.info("removed %d stale staging folders under %s", removed, root)
    return removed


def discard(directory: Path) -> None:
    """Remove an entry (moved aside first, so a half-deleted entry never sits under its key); an
    entry replaced by a file or a symbolic link is removed too (it would block every rebuild)."""
    if not (directory.exists() or directory.is_symlink()):
        return
    aside = directory.with_name(f".discard-{directory.name}-{os.getpid()}-{time.monotonic_ns()}")
    os.replace(directory, aside)
    if aside.is_dir() and not aside.is_symlink():
        shutil.rmtree(aside, ignore_errors=True)
    else:
        aside.unlink()


def commit(staged: Path, final: Path) -> bool:
    """Rename a sealed staging folder into place. False (and the staging folder removed) if another
    process committed the same key first; its entry is as good as ours."""
    try:
        os.rename(staged, final)
    except OSError:
        if final.is_dir():
            shutil.rmtree(staged, ignore_errors=True)
            log.debug("%s was committed concurrently; keeping that copy", final.name)
            return False
        raise
    # write_manifest has just hashed every file: keep their times, so the first reuse hashes nothing
    manifest = json.loads((final / MANIFEST).read_text())
    _write_verified(final, manifest["digest"], {name: (final / name).stat().st_mtime_ns for name in manifest["files"]})
    return True
