"""A digest of the simulator's own files (code and the data it ships, like the default calibration).

Run folders record it: a result is a function of the config *and* of the code that produced it, so
a sweep re-runs a point whose folder another version of the code wrote, instead of reusing it.
"""

import functools
import hashlib
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


@functools.cache
def simulator_code_digest() -> str:
    digest = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
            digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode() + b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]
