"""Shared checks of the experiment tests."""

import time
from collections.abc import Callable
from typing import Any

import pytest

from simulator.errors import SlamsimError


def assert_one_line_error(call: Callable[[], Any], message: str, within_s: float = 5.0,
                          error: type[SlamsimError] = SlamsimError) -> str:
    """`call()` raises `error` matching `message`, on one line, within `within_s` (refused, not run)."""
    started = time.perf_counter()
    with pytest.raises(error, match=message) as info:
        call()
    assert "\n" not in str(info.value)
    assert time.perf_counter() - started < within_s
    return str(info.value)
