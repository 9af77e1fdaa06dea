"""The seed contract: which reset seeds are held out for evaluation.

The env draws its initial state from its own generator, seeded by ``reset(seed=...)``, so a
seed names one initial state. Training code uses only seeds below :data:`FIRST_HELD_OUT_SEED`;
the comparison's default seeds :data:`HELD_OUT_SEEDS` are therefore starts no learned policy
has been trained on.
"""

from __future__ import annotations

from typing import Iterable, Tuple

#: Seeds from here on are reserved for evaluation; training uses only seeds below it.
FIRST_HELD_OUT_SEED = 10_000
#: The default evaluation seeds: 20 starts that training never sees.
HELD_OUT_SEEDS: Tuple[int, ...] = tuple(range(FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + 20))


def all_held_out(seeds: Iterable[int]) -> bool:
    """True if every seed is in the held-out range (>= :data:`FIRST_HELD_OUT_SEED`)."""
    return all(int(s) >= FIRST_HELD_OUT_SEED for s in seeds)
