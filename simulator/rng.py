"""One seeded generator per component, derived from the run seed and the component's name.

Never the global `random` or `np.random.*` functions: two components that draw in a different order
must not perturb each other, so each gets an independent stream from `SeedSequence`.
"""

import zlib

import numpy as np


def component_seed(run_seed: int, *names: str | int) -> np.random.SeedSequence:
    """A SeedSequence for the component named by `names` (stable across Python processes)."""
    words = [int(run_seed) & 0xFFFFFFFF]
    for name in names:
        words.append(zlib.crc32(str(name).encode()) & 0xFFFFFFFF)
    return np.random.SeedSequence(words)


def component_rng(run_seed: int, *names: str | int) -> np.random.Generator:
    """The generator of one component, e.g. `component_rng(seed, "uplink", agent_id, "loss")`."""
    return np.random.default_rng(component_seed(run_seed, *names))


def derived_seed(run_seed: int, *names: str | int) -> int:
    """An integer seed for a child run or process (sweep repeats, renderer processes)."""
    return int(component_seed(run_seed, *names).generate_state(1, dtype=np.uint32)[0])
