"""Turn a pydantic ValidationError into one line that names the file, the key path and the value:
`bad.yaml: link.uplink.loss.rate must be in [0, 1], got 1.5`. Used for every YAML the simulator
reads (scenarios, sweeps, checks, scenes), so a user sees one style of error."""

import difflib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar, Union

from pydantic import BaseModel, ValidationError

from simulator.errors import ConfigError

_TYPE_MESSAGES = {
    "float_parsing": "must be a number",
    "float_type": "must be a number",
    "int_parsing": "must be an integer",
    "int_type": "must be an integer",
    "int_from_float": "must be an integer",
    "bool_parsing": "must be true or false",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
    "model_type": "must be a mapping",
    "model_attributes_type": "must be a mapping",
    "dict_type": "must be a mapping",
    "list_type": "must be a list",
    "tuple_type": "must be a list",
    "missing": "is required",
    "finite_number": "must be a finite number",
    "path_type": "must be a file path (text)",
    "int_parsing_size": "must be an integer of at most 4,300 digits",
    "string_too_long": "is too long",
}

_BOUND_MESSAGES = {
    "greater_than": (">", "gt"),
    "greater_than_equal": (">=", "ge"),
    "less_than": ("<", "lt"),
    "less_than_equal": ("<=", "le"),
}


def _strip_optional(tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _strip_optional(args[0])
    if origin is typing.Annotated:
        return _strip_optional(typing.get_args(tp)[0])
    return tp


def _union_member_for_tag(tp: Any, tag: str) -> Any | None:
    for member in typing.get_args(tp):
        member = _strip_optional(member)
        if isinstance(member, type) and issubclass(member, BaseModel):
            for field in member.model_fields.values():
                if typing.get_origin(field.annotation) is typing.Literal and tag in typing.get_args(field.annotation):
                    return member
    return None


def resolve_location(root: type[BaseModel], loc: tuple[Any, ...]) -> tuple[list[str], Any]:
    """Walk `loc` through the model types: the displayed path (without pydantic's union tags)
    and the type found at its end (for 'did you mean' suggestions)."""
    shown: list[str] = []
    tp: Any = root
    for element in loc:
        tp = _strip_optional(tp)
        origin = typing.get_origin(tp)
        if origin in (Union, types.UnionType) and isinstance(element, str):
            member = _union_member_for_tag(tp, element)
            if member is not None:
                tp = member
                continue  # a discriminated union's tag, not a key of the file
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(str(element))
            shown.append(str(element))
            tp = field.annotation if field is not None else None
        elif origin in (list, tuple, set):
            shown[-1:] = [f"{shown[-1]}[{element}]"] if shown else [f"[{element}]"]
            args = typing.get_args(tp)
            if origin is tuple:
                tp = args[element] if isinstance(element, int) and element < len(args) else None
            else:
                tp = args[0]
        elif origin is dict:
            shown.append(str(element))
            tp = typing.get_args(tp)[1]
        else:
            shown.append(str(element))
            tp = None
    return shown, _strip_optional(tp)


MAX_SHOWN_CHARS = 60


def shown_value(value: Any) -> str:
    """A value as the error line shows it: short ones as written, long ones summarised (a
    100,000-item list or a 5,000-digit integer must not become a 5 MB error line)."""
    text = repr(value) if isinstance(value, str) else str(value)
    if len(text) <= MAX_SHOWN_CHARS:
        return text
    if isinstance(value, list | tuple):
        return f"a list of {len(value):,} items"
    if isinstance(value, dict):
        return f"a mapping of {len(value):,} keys"
    if isinstance(value, int):
        return f"{text[:12]}... (an integer of {len(text.lstrip('-')):,} digits)"
    return text[: MAX_SHOWN_CHARS - 3] + "..."


def printable(text: object) -> str:
    """`text` with newlines, NUL and other control characters escaped (a key or file name from the
    input must not break the one-line error)."""
    value = str(text)
    return value if value.isprintable() else repr(value)[1:-1]


def format_error(file: Path | str, root: type[BaseModel], error: dict[str, Any], prefix: tuple[Any, ...] = ()) -> str:
    loc = tuple(error.get("loc", ()))
    kind = error.get("type", "")
    shown, _ = resolve_location(root, loc)
    shown = [printable(part) for part in shown]
    file = printable(file)
    path = ".".join(str(p) for p in (*prefix, *shown)) if (prefix or shown) else "(top level)"
    if kind == "extra_forbidden":
        key = shown[-1] if shown else "?"
        parent = ".".join(str(p) for p in (*prefix, *shown[:-1])) or "(top level)"
        hint = ""
        _, parent_type = resolve_location(root, loc[:-1])
        if isinstance(parent_type, type) and issubclass(parent_type, BaseModel):
            names = list(parent_type.model_fields)
            close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
            if close:
                hint = f" (did you mean '{close[0]}'?)"
            elif names:
                hint = f" (valid keys: {', '.join(names)})"
        return f"{file}: {parent}: unknown key '{key}'{hint}"
    message = str(error.get("msg", ""))
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
    elif kind in _TYPE_MESSAGES:
        message = _TYPE_MESSAGES[kind]
    elif kind in ("literal_error", "enum"):
        expected = error.get("ctx", {}).get("expected", "")
        message = f"must be one of {expected}"
    elif kind == "union_tag_not_found":
        message = f"must be a mapping with a {error.get('ctx', {}).get('discriminator', 'kind')} key"
    elif kind == "union_tag_invalid":
        ctx = error.get("ctx", {})
        message = f"{ctx.get('discriminator', 'kind')} must be one of {ctx.get('expected_tags', '')}"
        message += f", got {ctx.get('tag')!r}"
    elif kind in _BOUND_MESSAGES:
        ctx = error.get("ctx", {})
        symbol, key = _BOUND_MESSAGES[kind]
        message = f"must be {symbol} {ctx.get(key)}"
    elif kind == "too_short" and "min_length" in error.get("ctx", {}):
        n = error["ctx"]["min_length"]
        message = f"must have at least {n} item{'s' if n != 1 else ''}"
    elif kind == "too_long" and "max_length" in error.get("ctx", {}):
        n = error["ctx"]["max_length"]
        message = f"must have at most {n:,} item{'s' if n != 1 else ''}"
    elif kind in ("too_short", "too_long"):
        message = "has the wrong number of items"
    if message.startswith(("must", "is ", "has ")) and kind not in ("union_tag_invalid",):
        text = f"{file}: {path} {message}"
        if kind != "missing" and "input" in error:
            text += f", got {shown_value(error['input'])}"
        return text
    return f"{file}: {path}: {message}"


SHOWN_ERRORS = 3  # on the one line; the count of the rest follows


def format_validation_error(
    file: Path | str, root: type[BaseModel], exc: ValidationError, prefix: tuple[str, ...] = ()
) -> str:
    """One line: the first few problems, each naming its key and value, then how many more.
    `prefix`: the keys above `root` in the file (a section validated on its own, e.g. ("world",))."""
    errors = exc.errors()
    file_prefix = f"{printable(file)}: "
    shown = [format_error(file, root, dict(e), prefix) for e in errors[:SHOWN_ERRORS]]
    line = "; ".join([shown[0], *(m.removeprefix(file_prefix) for m in shown[1:])])
    return line if len(errors) <= SHOWN_ERRORS else f"{line} (and {len(errors) - SHOWN_ERRORS} more)"


ModelT = TypeVar("ModelT", bound=BaseModel)


def validated(model: type[ModelT], raw: Any, source: Path | str, prefix: tuple[str, ...] = ()) -> ModelT:
    """`model.model_validate(raw)`, its errors as a one-line ConfigError naming `source` (and the keys
    above `model` in the file, `prefix`)."""
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, model, exc, prefix)) from None
