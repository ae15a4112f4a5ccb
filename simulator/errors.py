"""Exception hierarchy: known user-facing errors end as a one-line message and exit code 2."""


class SlamsimError(Exception):
    """Base of every error the CLI reports as one line (a user mistake or bad input)."""


class ConfigError(SlamsimError):
    """A scenario, sweep or check file is missing, malformed or holds an invalid value."""


class DataError(SlamsimError):
    """An input sequence, trace, map or vocabulary file is missing or malformed."""


class PacketError(SlamsimError):
    """A keyframe packet is truncated, corrupted, oversized or of an unknown version."""


class CacheError(SlamsimError):
    """A cache entry is corrupt or partial (callers rebuild it)."""
