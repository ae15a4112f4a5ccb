"""Temporary folders a run writes before it renames them into place, and their cleanup.

A run fills `.<name>.partial-<host>-<pid>` beside its final folder (a folder that exists under its
final name is complete). SIGINT and SIGTERM unwind and remove it; `kill -9`, a power cut or a lost
machine cannot, so the next run into the same folder removes what processes that are gone left:
those of this host whose PID no longer runs.

Each temporary folder is claimed first by a marker file beside it, `<folder name>.claim` (written
before the folder is made, removed after it is renamed or deleted), so there is no moment at which
a killed process leaves a folder that looks like nothing of ours; only claimed folders are ever
removed, so nothing a user made is touched. Folders of other hosts (a Dask cluster on a shared file
system) are left to their own host's next run. Temporary files (`.<name>.tmp-<host>-<pid>`) are
named the same way and removed by `remove_stale_files`.
"""

from __future__ import annotations

import glob
import logging
import os
import shutil
import socket
from pathlib import Path

log = logging.getLogger(__name__)

CLAIM_SUFFIX = ".claim"


def _host() -> str:
    return socket.gethostname().replace("-", "_").replace(".", "_") or "host"


def temporary_prefix(final_name: str, kind: str = "partial") -> str:
    """What the name of every temporary of `final_name` starts with (any host, any process)."""
    return f".{final_name}.{kind}-"


def temporary_sibling(final: Path, kind: str = "partial") -> Path:
    """`.<name>.<kind>-<host>-<pid>` beside `final`."""
    return final.with_name(f"{temporary_prefix(final.name, kind)}{_host()}-{os.getpid()}")


def _claim_of(folder: Path) -> Path:
    return folder.with_name(folder.name + CLAIM_SUFFIX)


def claim(folder: Path) -> Path:
    """Mark `folder` (not made yet) as a temporary of this process; returns `folder`."""
    _claim_of(folder).write_text(f"{_host()} {os.getpid()}\n")
    return folder


def release(folder: Path) -> None:
    """`folder` was renamed into place (or removed): drop its claim."""
    _claim_of(folder).unlink(missing_ok=True)


def discard(folder: Path) -> None:
    """Remove a claimed temporary folder, then its claim."""
    shutil.rmtree(folder, ignore_errors=True)
    release(folder)


def make_partial_folder(final: Path) -> Path:
    """A fresh, claimed partial folder for `final` (stale ones of gone processes are removed first)."""
    remove_stale_partials(final.parent, final.name)
    tmp = claim(temporary_sibling(final))
    try:
        if tmp.exists():  # our own, from an earlier call of this process that could not clean up
            shutil.rmtree(tmp)
        tmp.mkdir()
    except BaseException:
        discard(tmp)
        raise
    return tmp


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _gone(name: str) -> bool:
    """`name` ends in `-<host>-<pid>` of this host and a PID that no longer runs."""
    head, _, pid = name.rpartition("-")
    host = head.rpartition(".")[2].partition("-")[2]
    return pid.isdigit() and host == _host() and int(pid) != os.getpid() and not pid_alive(int(pid))


def remove_stale_partials(parent: Path, name: str | None = None) -> list[Path]:
    """Remove the claimed temporary folders in `parent` (of the final folder `name`, or of any)
    whose process ran on this host and no longer does. Returns the folders removed."""
    removed: list[Path] = []
    pattern = f".{glob.escape(name)}.*-*{CLAIM_SUFFIX}" if name is not None else f".*.*-*{CLAIM_SUFFIX}"
    try:
        claims = list(Path(parent).glob(pattern))
    except OSError:
        return removed
    for claim_file in claims:
        folder = claim_file.with_name(claim_file.name.removesuffix(CLAIM_SUFFIX))
        if not _gone(folder.name):
            continue
        if folder.is_dir() and not folder.is_symlink():
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
        if not folder.exists():
            claim_file.unlink(missing_ok=True)
    if removed:
        log.info("removed %d partial folder(s) of stopped runs in %s", len(removed), parent)
    return removed


def remove_stale_files(parent: Path, names: tuple[str, ...]) -> None:
    """Remove `.<name>.tmp-<host>-<pid>` files (for each of `names`) of gone processes of this host."""
    for name in names:
        try:
            candidates = list(Path(parent).glob(f".{glob.escape(name)}.tmp-*-*"))
        except OSError:
            return
        for path in candidates:
            if path.is_file() and not path.is_symlink() and _gone(path.name):
                path.unlink(missing_ok=True)
