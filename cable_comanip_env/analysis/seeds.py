"""The seed contract: which reset seeds are held out for evaluation.

The env draws its initial state from its own generator, seeded by ``reset(seed=...)``, so a
seed names one initial state. Training code uses only seeds below :data:`FIRST_HELD_OUT_SEED`;
the comparison's default seeds :data:`HELD_OUT_SEEDS` are therefore starts no learned policy
has been trained on.

They are drawn from the training distribution (``task.initial_state``), disjoint but in
distribution. The **out-of-distribution** set (:func:`ood_start`, ``compare --starts ood``) draws
every start from the same seeds outside it: the load farther from the target than any training
start and turned further in every angle that training varies.
"""

from __future__ import annotations

from typing import Any, Dict, Iterable, Tuple

import numpy as np

#: Seeds from here on are reserved for evaluation; training uses only seeds below it.
FIRST_HELD_OUT_SEED = 10_000
#: The default evaluation seeds: 20 starts that training never sees.
HELD_OUT_SEEDS: Tuple[int, ...] = tuple(range(FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + 20))


def all_held_out(seeds: Iterable[int]) -> bool:
    """True if every seed is in the held-out range (>= :data:`FIRST_HELD_OUT_SEED`)."""
    return all(int(s) >= FIRST_HELD_OUT_SEED for s in seeds)


#: The start sets ``compare --starts`` names: the training distribution's, or outside it.
START_SETS: Tuple[str, ...] = ("held-out", "ood")
#: The out-of-distribution starts reach this multiple of the training ranges (0.3 m -> 0.5 m, pitch
#: 0.3 -> 0.5 rad, yaw 0.5 -> 0.83 rad for the paper's scenario).
OOD_FACTOR = 5.0 / 3.0


def ood_start(config: Any, seed: int) -> Dict[str, np.ndarray]:
    """An out-of-distribution start of `config`'s task for `seed`: ``reset(options={"initial_state":
    ...})``'s load pose (the robots then start at its equilibrium, as for a drawn start).

    Let r be ``task.initial_state``'s half-widths. The load's offset from the target is uniform in
    the box of half-widths ``OOD_FACTOR r`` but outside the training box r (some coordinate beyond
    its r_i: drawn again until so); each angle with r_i > 0 is off the target by
    ``U(r_i, OOD_FACTOR r_i)`` with a random sign (an angle training never varies stays at the
    target's). Deterministic in `seed` and independent of the env's own draws.

    Raises:
        ValueError: a fixed start (``task.start_position``) or no range to go beyond.
    """
    task = config.task
    if task.start_position is not None:
        raise ValueError("the scenario starts at a fixed pose (task.start_position): it has no distribution to leave")
    dist = task.initial_state
    position_range = np.asarray(dist.position_range, float)
    angle_range = np.array([dist.roll_range, dist.pitch_range, dist.yaw_range], float)
    if not (position_range > 0).any():
        raise ValueError("task.initial_state.position_range is zero: there is no training box to start outside")
    rng = np.random.default_rng([int(seed), 0x00D])  # its own stream: not the env's draw of this seed
    varied = position_range > 0
    while True:
        offset = rng.uniform(-1.0, 1.0, 3) * OOD_FACTOR * position_range
        if (np.abs(offset[varied]) > position_range[varied]).any():
            break
    magnitude = rng.uniform(angle_range, OOD_FACTOR * angle_range)
    angles = np.where(angle_range > 0, rng.choice([-1.0, 1.0], 3) * magnitude, 0.0)
    return {"load_position": np.asarray(task.target_position, float) + offset,
            "load_rpy": np.asarray(task.target_rpy, float) + angles}
