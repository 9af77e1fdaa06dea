"""Measurement models of the robots' onboard sensors.

Today: zero-mean Gaussian noise on each robot's measured position, velocity and cable force
(``task.observation_noise``; the values are standard deviations, in m, m/s and N). Every draw
comes from the env's one generator, so a seeded episode is reproducible.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence

import numpy as np

from cable_comanip_env.core.params import EnvConfig

#: The measured blocks of an observation (3 numbers each), which the noise acts on.
MEASURED_SIZE = 9


class MeasurementModel:
    """What the robots' sensors make of their true measured blocks (position, velocity, cable force).

    Gaussian noise (``task.observation_noise``, standard deviations [m, m/s, N]) on every
    measured number, drawn from the env's generator at every observation.

    Args:
        config: the scenario.
        agents: the agents, in robot order.
    """

    def __init__(self, config: EnvConfig, agents: Sequence[str]):
        noise = config.task.observation_noise
        self.enabled = noise.enabled
        #: Whether :meth:`apply` changes anything (else the env skips it).
        self.active = self.enabled
        self.agents = tuple(agents)
        # (N, 9): the standard deviation of each measured number of each robot
        self.std: Optional[np.ndarray] = (
            np.repeat([[noise.position, noise.velocity, noise.force]], len(self.agents), axis=0).repeat(3, axis=1)
            if noise.enabled else None)

    def reset(self, draw: Any) -> None:
        """Start an episode with its draws (see :class:`~cable_comanip_env.task.disturbances.EpisodeDraw`)."""

    def apply(self, observations: Dict[str, np.ndarray], rng: np.random.Generator) -> None:
        """Add one draw of noise to the measured blocks of each agent's observation, in place."""
        if self.std is None:
            return
        for i, agent in enumerate(self.agents):
            observations[agent][:MEASURED_SIZE] += self.std[i] * rng.standard_normal(MEASURED_SIZE)
