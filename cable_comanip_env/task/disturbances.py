"""Disturbances of the plant: what acts on the system beyond the agents' commands.

Configured by the ``disturbances`` and ``randomization`` sections
(:mod:`cable_comanip_env.core.scenario_sections`). Every random draw uses the env's generator.
The default scenario has none, and then nothing here runs in the env's step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import numpy as np

from cable_comanip_env.core.params import EnvConfig, SystemModel
from cable_comanip_env.sim.physics import CablePhysics


@dataclass(frozen=True)
class EpisodeDraw:
    """The random draws of one episode, made before anything is applied (a refused reset
    changes nothing).

    Attributes:
        plant: the episode's plant (the configured one unless randomised).
    """

    plant: SystemModel


class Disturbances:
    """The external wrench on the load, the actuation lag and the plant's randomisation.

    Args:
        config: the scenario.
    """

    def __init__(self, config: EnvConfig):
        self.config = config
        self.plant = config.plant_model()
        #: Whether :meth:`actuate` and :meth:`apply` do anything (else the env skips them).
        self.active = False

    def draw_episode(self, rng: np.random.Generator) -> EpisodeDraw:
        """Draw the episode's plant (and whatever else is random per episode)."""
        return EpisodeDraw(plant=self.plant)

    def begin_episode(self, draw: EpisodeDraw, physics: CablePhysics) -> None:
        """Apply the episode's draws to the physics."""

    def actuate(self, commands: List[float]) -> List[float]:
        """The commands that reach the robots (3N floats)."""
        return commands

    def apply(self, physics: CablePhysics, rng: np.random.Generator, time: float) -> None:
        """Set the external wrench on the load for the coming control period."""
