"""One seeded generator per component, derived from the run seed and the component's name.

Never the global `random` or `np.random.*` functions: two components that draw in a different order
must not perturb each other, so each gets an independent stream from `SeedSequence`.

A run seed is an integer in [0, MAX_SEED] and is used whole: its 32-bit words (least significant
first) are the SeedSequence's entropy, followed by one CRC-32 word per component name. A seed below
2^32 is one word, so seeds in [0, 2^32) give the streams they always gave; seed 1 and seed 2^32 + 1
give different streams.
"""

import operator
import zlib

import numpy as np

MAX_SEED = 2**63 - 1  # stored as int64 in summary tables
_WORD = 0xFFFFFFFF


def seed_words(run_seed: int) -> list[int]:
    """The 32-bit words of `run_seed`, least significant first (one word for seeds below 2^32)."""
    seed = operator.index(run_seed)  # an int (or numpy integer), never a bool-looking float
    if isinstance(run_seed, bool) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {run_seed!r}")
    words = [seed & _WORD]
    seed >>= 32
    while seed:
        words.append(seed & _WORD)
        seed >>= 32
    return words


def component_seed(run_seed: int, *names: str | int) -> np.random.SeedSequence:
    """A SeedSequence for the component named by `names` (stable across Python processes)."""
    words = seed_words(run_seed)
    for name in names:
        words.append(zlib.crc32(str(name).encode()) & _WORD)
    return np.random.SeedSequence(words)


def component_rng(run_seed: int, *names: str | int) -> np.random.Generator:
    """The generator of one component, e.g. `component_rng(seed, "uplink", agent_id, "loss")`."""
    return np.random.default_rng(component_seed(run_seed, *names))


def derived_seed(run_seed: int, *names: str | int) -> int:
    """An integer seed for a child run or process (sweep repeats, renderer processes)."""
    return int(component_seed(run_seed, *names).generate_state(1, dtype=np.uint32)[0])
