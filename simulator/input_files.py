"""The one door for files a user hands to slamsim (scenarios, sweeps, checks, traces, calibrations,
graphs, sequence lists): whatever is in them ends as one line naming the file, never a traceback.

- `read_text`: a missing, unreadable, oversized, binary or non-UTF-8 file is refused
  (`bad.yaml: not UTF-8 text (byte 0xe9 at line 3, column 7)`).
- `read_yaml`: YAML through a bounded safe loader: at most `MAX_YAML_DEPTH` levels of nesting
  (deeper documents exhaust Python's stack) and `MAX_YAML_NODES` nodes once aliases are expanded
  (an alias bomb is refused after counting, in time linear in the file, never expanded); no
  recursive aliases; syntax errors name the line and column.
- `check_finite`: NaN and infinity (`.inf`, `1e400`) anywhere in a document name their key path
  (`bad.yaml: link.uplink.bandwidth_mbps must be a finite number, got inf`).
- `read_json`: the same for JSON files (nesting, decoding, non-finite numbers).
- `read_opencv_yaml`: an OpenCV FileStorage YAML (`%YAML:1.0` first line, e.g. EuRoC's `sensor.yaml`).
- `text_lines`, `finite_numbers`: line-based formats (traces, g2o graphs, TUM lists) name `file:line`.
- `os_error_message`: an OSError (read-only, full, over-long path ...) as one line.

Every function raises the `error` class it is given (ConfigError for configuration, DataError for
data), so callers keep their own exception type.
"""

from __future__ import annotations

import json
import math
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from simulator.errors import ConfigError, SlamsimError

MAX_TEXT_BYTES = 64 * 2**20  # configuration files (a trace reader passes its own limit)
MAX_YAML_DEPTH = 64
MAX_YAML_NODES = 200_000
_BINARY_PROBE_BYTES = 8192


def os_error_message(exc: OSError, path: Path | str | None = None) -> str:
    """`PATH: No space left on device` (the path the OS names, else `path`)."""
    where = exc.filename if exc.filename is not None else path
    reason = exc.strerror or type(exc).__name__
    if exc.filename2 is not None:
        return f"{where} -> {exc.filename2}: {reason}"
    return f"{where}: {reason}" if where is not None else reason


def read_bytes(path: Path | str, *, error: type[SlamsimError] = ConfigError, max_bytes: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of a regular file (a folder, device or pipe is refused: a pipe would block)."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        if stat.S_ISDIR(mode):
            raise error(f"{path}: is a folder, not a file")
        if not stat.S_ISREG(mode):
            raise error(f"{path}: is a device, pipe or socket, not a regular file")
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or type(exc).__name__}") from None
    if len(data) > max_bytes:
        raise error(f"{path}: larger than {max_bytes:,} bytes, the limit for this kind of file")
    return data


def decode_text(data: bytes, source: Path | str, *, error: type[SlamsimError] = ConfigError) -> str:
    """UTF-8 (with or without a byte-order mark) or a one-line error naming the first bad byte."""
    if b"\0" in data[:_BINARY_PROBE_BYTES]:
        raise error(f"{source}: a binary file (it holds NUL bytes), not text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise error(
            f"{source}: not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}, column {column}); "
            "save the file as UTF-8"
        ) from None


def read_text(path: Path | str, *, error: type[SlamsimError] = ConfigError, max_bytes: int = MAX_TEXT_BYTES) -> str:
    return decode_text(read_bytes(path, error=error, max_bytes=max_bytes), path, error=error)


def text_lines(
    path: Path | str, *, error: type[SlamsimError] = ConfigError, max_bytes: int = MAX_TEXT_BYTES, comment: str = ""
) -> list[tuple[int, str]]:
    """(line number, stripped text) of every line that is not blank (nor a `comment` line), for the
    line-based formats (traces, g2o graphs, TUM lists): a reader then names `path:line` in its errors."""
    text = read_text(path, error=error, max_bytes=max_bytes)
    lines = ((n, line.strip()) for n, line in enumerate(text.splitlines(), start=1))
    return [(n, line) for n, line in lines if line and not (comment and line.startswith(comment))]


def finite_numbers(fields: list[str], where: str, what: str, *, error: type[SlamsimError] = ConfigError) -> list[float]:
    """The fields of one line as finite floats, or `where: expected <what>, got '<line>'` (NaN, inf,
    1e400 and text are all refused, naming the line)."""
    try:
        values = [float(f) for f in fields]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise error(f"{where}: expected {what} (finite numbers), got {' '.join(fields)[:60]!r}")
    return values


class _YamlLimit(yaml.YAMLError):
    def __init__(self, message: str, mark: yaml.Mark | None) -> None:
        super().__init__(message)
        self.message = message
        self.mark = mark


class _BoundedSafeLoader(yaml.SafeLoader):
    """SafeLoader that stops at `MAX_YAML_DEPTH` levels while composing (the composer recurses per
    level) and checks the expanded node count before anything is constructed."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_document(self) -> yaml.Node | None:
        node = super().compose_document()
        if node is not None:
            _check_expanded_size(node)
        return node


# YAML 1.2 floats: PyYAML (YAML 1.1) reads `1e308` or `1e-3` (no dot) as strings, so a number in a
# sweep axis would become a label '1e-3' and a typed field would see text.
_BoundedSafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def _check_expanded_size(root: yaml.Node) -> None:
    """Count the nodes of the document as if every alias were copied out, from the distinct nodes
    (memoised), so a billion-laughs file costs one pass over what is written."""
    sizes: dict[int, int] = {}
    in_progress: set[int] = set()

    def children(node: yaml.Node) -> list[yaml.Node]:
        if isinstance(node, yaml.SequenceNode):
            return list(node.value)
        if isinstance(node, yaml.MappingNode):
            return [n for pair in node.value for n in pair]
        return []

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in in_progress:
            raise _YamlLimit("an alias refers to a node that contains it (a recursive structure)", node.start_mark)
        in_progress.add(key)
        total = 1
        for child in children(node):
            total += size(child)
            if total > MAX_YAML_NODES:
                break
        in_progress.discard(key)
        sizes[key] = total
        return total

    if size(root) > MAX_YAML_NODES:
        raise _YamlLimit(
            f"more than {MAX_YAML_NODES:,} values once its aliases are expanded (an alias bomb?)", None
        )


def _where(source: Path | str, mark: yaml.Mark | None) -> str:
    return f"{source}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(source)


def parse_yaml(text: str, source: Path | str, *, error: type[SlamsimError] = ConfigError) -> Any:
    """The document in `text`, through the bounded loader; errors name `source` and the line."""
    try:
        loader = _BoundedSafeLoader(text)
    except yaml.reader.ReaderError as exc:  # a control character: YAML refuses the text as a whole
        line = text.count("\n", 0, exc.position) + 1
        column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        raise error(f"{source}:{line}:{column}: a character YAML does not allow (U+{exc.character:04X})") from None
    try:
        return loader.get_single_data()
    except _YamlLimit as exc:
        raise error(f"{_where(source, exc.mark)}: {exc.message}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "malformed YAML"
        raise error(f"{_where(source, mark)}: YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise error(f"{source}: YAML error: {exc}") from None
    except ValueError as exc:  # e.g. an integer of more than 4,300 digits (Python's conversion limit)
        raise error(f"{source}: a value cannot be read: {str(exc).split(';')[0]}") from None
    except RecursionError:  # a construct the depth guard does not see (defensive)
        raise error(f"{source}: nested too deeply to read") from None
    finally:
        loader.dispose()


def key_path(keys: tuple[Any, ...]) -> str:
    """("link", "uplink", "outages", "windows_s", 0, 1) -> link.uplink.outages.windows_s[0][1]"""
    text = ""
    for key in keys:
        shown = str(key) if str(key).isprintable() else repr(str(key))[1:-1]  # no newline in a one-line error
        text += f"[{key}]" if isinstance(key, int) else (f".{shown}" if text else shown)
    return text or "(top level)"


def check_finite(data: Any, source: Path | str, *, error: type[SlamsimError] = ConfigError) -> None:
    """Refuse NaN and infinities anywhere in a loaded document, naming the first one's key path."""
    stack: list[tuple[tuple[Any, ...], Any]] = [((), data)]
    seen: set[int] = set()
    while stack:
        keys, value = stack.pop()
        if isinstance(value, float) and not math.isfinite(value):
            raise error(f"{source}: {key_path(keys)} must be a finite number, got {value}")
        if isinstance(value, dict | list) and id(value) not in seen:
            seen.add(id(value))  # an alias shares its object: visit it once
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend(((*keys, k), v) for k, v in reversed(list(items)))


def read_yaml(path: Path | str, *, error: type[SlamsimError] = ConfigError, finite: bool = True) -> Any:
    """A YAML file's document (None if empty); `finite`: refuse NaN and infinities in it."""
    data = parse_yaml(read_text(path, error=error), path, error=error)
    if finite:
        check_finite(data, path, error=error)
    return data


def read_yaml_mapping(path: Path | str, *, error: type[SlamsimError] = ConfigError) -> dict[str, Any]:
    """A YAML file that must hold a mapping at the top level."""
    data = read_yaml(path, error=error)
    if data is None:
        raise error(f"{path}: the file is empty")
    if not isinstance(data, dict):
        raise error(f"{path}: expected a mapping of keys at the top level, got {type(data).__name__}")
    return data


def read_opencv_yaml(path: Path | str, *, error: type[SlamsimError] = ConfigError) -> dict[str, Any]:
    """An OpenCV FileStorage YAML file (EuRoC's `sensor.yaml`, ORB-SLAM's settings) as a mapping: its first
    line `%YAML:1.0` is a directive PyYAML does not accept, so it is dropped; the rest is plain YAML."""
    text = read_text(path, error=error)
    first, _, rest = text.partition("\n")
    if first.startswith("%YAML:"):
        text = "\n" + rest  # keep the line numbers of errors
    data = parse_yaml(text, path, error=error)
    check_finite(data, path, error=error)
    if not isinstance(data, dict):
        raise error(f"{path}: expected a mapping of keys at the top level, got {type(data).__name__}")
    return data


def read_json(path: Path | str, *, error: type[SlamsimError] = ConfigError, max_bytes: int = MAX_TEXT_BYTES) -> Any:
    """A JSON file's value; NaN / Infinity (or 1e400), deep nesting and bad bytes are one-line errors."""
    text = read_text(path, error=error, max_bytes=max_bytes)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{path}:{exc.lineno}:{exc.colno}: JSON syntax error: {exc.msg}") from None
    except RecursionError:
        raise error(f"{path}: nested too deeply to read") from None
    check_finite(data, path, error=error)
    return data
