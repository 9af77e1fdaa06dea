"""The paper's master-slave admittance controller, eq. (3), as a scripted baseline.

Each robot computes, from its own observation only,

    u_Ri = M_Ai^-1 ( -B_Ai dp_Ri/dt - K_Ai p_Ri - f_i + pi_Ai )

with its own position p_Ri, velocity dp_Ri/dt and measured cable force f_i, and the forcing
input pi_Ai it received before the mission. The gains are the controller's design parameters,
taken from the env's config (``gains.<agent>``). The action is u_Ri divided by the robot's
acceleration limit (the env clips it to [-1, 1]; :attr:`AdmittancePolicy.saturated` counts
how often that was needed).
"""

from __future__ import annotations

from typing import Dict, Mapping

import numpy as np

from cable_comanip_env.core.params import EnvConfig


class AdmittanceAgent:
    """Eq. (3) for one robot, from that robot's observation vector."""

    def __init__(self, config: EnvConfig, agent: str, layout: Mapping[str, slice]):
        agents = list(config.agents)
        if agent not in agents:
            raise ValueError(f"unknown agent {str(agent)[:60]!r}; expected one of {agents}")
        index = agents.index(agent)
        gains = config.gains[index]
        self.agent = agent
        self.inverse_inertia = np.linalg.inv(np.asarray(gains.inertia))
        self.damping = np.asarray(gains.damping)
        self.stiffness = np.asarray(gains.stiffness)
        self.scale = 1.0 / config.robots[index].max_acceleration
        self.slices = tuple(layout[name] for name in ("position", "velocity", "cable_force", "forcing_input"))
        self.saturated = 0

    def acceleration(self, observation: np.ndarray) -> np.ndarray:
        """u_Ri [m/s^2], world frame."""
        obs = np.asarray(observation, dtype=np.float64)
        position, velocity, force, forcing = (obs[s] for s in self.slices)
        return self.inverse_inertia @ (-self.damping @ velocity - self.stiffness @ position - force + forcing)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The normalised action, float32 (3,)."""
        action = self.acceleration(observation) * self.scale
        if np.abs(action).max() > 1.0:
            self.saturated += 1
        return action.astype(np.float32)


class AdmittancePolicy:
    """Master-slave admittance control for the parallel env, from observations alone.

    Args:
        env: a :class:`~cable_comanip_env.CableComanipEnv` (its config gives the gains and
            acceleration limits, its layouts the observation slices); or pass ``config`` and
            ``layouts`` directly.

    ``policy.act(observations) -> actions`` maps the parallel env's observation dict to its
    action dict; ``policy(agent, observation)`` acts for one agent.
    """

    def __init__(self, env=None, *, config: EnvConfig | None = None, layouts: Mapping[str, Mapping] | None = None):
        if env is not None:
            env = getattr(env, "unwrapped", env)
            config = env.config
            layouts = {a: env.observation_layout(a) for a in config.agents}
        if config is None or layouts is None:
            raise ValueError("AdmittancePolicy needs an env, or both config= and layouts=")
        self.agents = {a: AdmittanceAgent(config, a, layouts[a]) for a in config.agents}

    def __call__(self, agent: str, observation: np.ndarray) -> np.ndarray:
        if agent not in self.agents:
            raise ValueError(f"unknown agent {str(agent)[:60]!r}; expected one of {list(self.agents)}")
        return self.agents[agent](observation)

    def act(self, observations: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
        return {agent: self.agents[agent](obs) for agent, obs in observations.items()}

    @property
    def saturated(self) -> Dict[str, int]:
        """How many actions per agent exceeded [-1, 1] (and were clipped by the env)."""
        return {a: p.saturated for a, p in self.agents.items()}
