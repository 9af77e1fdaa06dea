"""Measurement models of the robots' onboard sensors.

Today: zero-mean Gaussian noise on each robot's measured position, velocity and cable force
(``task.observation_noise``; the values are standard deviations, in m, m/s and N). Every draw
comes from the env's one generator, so a seeded episode is reproducible.
"""

from __future__ import annotations

from typing import Dict, Optional, Sequence

import numpy as np

from cable_comanip_env.core.params import EnvConfig

#: The measured blocks of an observation (3 numbers each), which the noise acts on.
MEASURED_SIZE = 9


class MeasurementNoise:
    """Gaussian noise added to the measured blocks (position, velocity, cable force) of every agent.

    Args:
        config: gives ``task.observation_noise`` (standard deviations [m, m/s, N]).
        agents: the agents, in robot order.
    """

    def __init__(self, config: EnvConfig, agents: Sequence[str]):
        noise = config.task.observation_noise
        self.enabled = noise.enabled
        self.agents = tuple(agents)
        # (N, 9): the standard deviation of each measured number of each robot
        self.std: Optional[np.ndarray] = (
            np.repeat([[noise.position, noise.velocity, noise.force]], len(self.agents), axis=0).repeat(3, axis=1)
            if noise.enabled else None)

    def apply(self, observations: Dict[str, np.ndarray], rng: np.random.Generator) -> None:
        """Add one draw of noise to the measured blocks of each agent's observation, in place."""
        if self.std is None:
            return
        for i, agent in enumerate(self.agents):
            observations[agent][:MEASURED_SIZE] += self.std[i] * rng.standard_normal(MEASURED_SIZE)
