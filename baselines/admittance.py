"""The paper's master-slave admittance controller, eq. (3), as a scripted baseline.

Each robot computes, from its own observation only,

    u_Ri = M_Ai^-1 ( -B_Ai dp_Ri/dt - K_Ai p_Ri - f_i + pi_Ai )

with its own position p_Ri, velocity dp_Ri/dt and measured cable force f_i, and the forcing
input pi_Ai it received before the mission. The gains are the controller's design parameters,
taken from the env's config (``gains.<agent>``). The action is u_Ri divided by the robot's
acceleration limit (the env clips it to [-1, 1]; :attr:`AdmittancePolicy.saturated` counts
how often that was needed).

``act_batch`` runs the same controller on a batch of observations (one row per env of a batched
env), returning row for row exactly what the one-observation call returns.
"""

from __future__ import annotations

from typing import Dict, List, Mapping, Optional, Tuple

import numpy as np

from cable_comanip_env.core.params import EnvConfig

#: The observation dtypes the diagonal fast path takes (float32, the env's; float64).
_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))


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
        #: The observation size the layout describes (``act_batch`` checks its rows against it).
        self.observation_size = max(s.stop for s in layout.values())
        self.saturated = 0
        # Diagonal M_A^-1, B_A and K_A (the paper's gains): the one-observation call runs on Python
        # floats, which gives what the matrix products give (a diagonal matrix times a vector is
        # one rounded product per component, the zeros add nothing) at a fraction of the cost.
        matrices = (self.inverse_inertia, -self.damping, self.stiffness)
        self._diagonals: Optional[Tuple[List[float], ...]] = None
        if all(np.array_equal(m, np.diag(np.diag(m))) for m in matrices) and all(
                s.step in (None, 1) and s.stop - s.start == 3 for s in self.slices):
            self._diagonals = tuple(np.diag(m).tolist() for m in matrices)
        self._starts = tuple(s.start for s in self.slices)

    def acceleration(self, observation: np.ndarray) -> np.ndarray:
        """u_Ri [m/s^2], world frame."""
        obs = np.asarray(observation, dtype=np.float64)
        position, velocity, force, forcing = (obs[s] for s in self.slices)
        return self.inverse_inertia @ (-self.damping @ velocity - self.stiffness @ position - force + forcing)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The normalised action, float32 (3,)."""
        if (self._diagonals is not None and type(observation) is np.ndarray
                and observation.shape == (self.observation_size,) and observation.dtype in _FLOATS):
            return self._diagonal_action(observation.tolist())
        action = self.acceleration(observation) * self.scale
        if np.abs(action).max() > 1.0:
            self.saturated += 1
        return action.astype(np.float32)

    def diagonal_law(self) -> Optional[Tuple[List[float], List[float], List[float], float, Tuple[int, ...]]]:
        """``(inverse_inertia, damping, stiffness, scale, starts)`` of the one-observation form for
        diagonal gains (``damping`` is ``-B_A``; ``starts``: where position, velocity, cable force
        and forcing input begin in the observation), which a compiled step kernel can run in its
        place (:meth:`CableComanipEnv.bind_scripted_partner
        <cable_comanip_env.envs.parallel.CableComanipEnv.bind_scripted_partner>`); None for other gains."""
        if self._diagonals is None:
            return None
        inverse_inertia, damping, stiffness = self._diagonals
        return list(inverse_inertia), list(damping), list(stiffness), self.scale, self._starts

    def _diagonal_action(self, x: List[float]) -> np.ndarray:
        """``__call__`` for diagonal gains, on the observation's floats: the same operations in the
        same order as the matrix form, u_j = m_j ((-b_j v_j - k_j p_j) - f_j + pi_j), times the scale."""
        inverse_inertia, damping, stiffness = self._diagonals  # type: ignore[misc]  # damping is -B_A
        p, v, f, pi = self._starts
        scale = self.scale
        action = [inverse_inertia[j] * (damping[j] * x[v + j] - stiffness[j] * x[p + j] - x[f + j] + x[pi + j])
                  * scale for j in range(3)]
        if max(abs(action[0]), abs(action[1]), abs(action[2])) > 1.0:
            self.saturated += 1
        return np.fromiter(action, np.float32, 3)

    def acceleration_batch(self, observations: np.ndarray) -> np.ndarray:
        """u_Ri [m/s^2], world frame, for each row of an (n, obs_dim) array: (n, 3) float64.

        Row i equals ``acceleration(observations[i])`` bit for bit: every product is the same
        matrix-vector product (a stack of (3, 3) @ (3, 1) products, not one (n, 3) @ (3, 3)
        product, whose BLAS kernel sums in another order), and the sums are taken in the same order.
        """
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != self.observation_size:
            raise ValueError(f"{self.agent} observations must be an (n, {self.observation_size}) array, "
                             f"got shape {obs.shape}")
        position, velocity, force, forcing = (np.ascontiguousarray(obs[:, s])[:, :, None] for s in self.slices)
        inner = np.matmul(-self.damping, velocity) - np.matmul(self.stiffness, position) - force + forcing
        return np.matmul(self.inverse_inertia, inner)[:, :, 0]

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """The normalised actions of an (n, obs_dim) batch of observations: (n, 3) float32.

        Row i equals ``self(observations[i])``. :attr:`saturated` counts the rows that exceeded
        [-1, 1], as n one-observation calls would.
        """
        return self._finish_batch(self.acceleration_batch(observations) * self.scale)

    def _finish_batch(self, actions: np.ndarray) -> np.ndarray:
        """Count the saturated rows of float64 normalised actions and hand them out as float32."""
        self.saturated += int(np.count_nonzero(np.abs(actions).max(axis=1, initial=0.0) > 1.0))
        return actions.astype(np.float32)


class AdmittancePolicy:
    """Master-slave admittance control for the parallel env, from observations alone.

    Args:
        env: a :class:`~cable_comanip_env.CableComanipEnv` (its config gives the gains and
            acceleration limits, its layouts the observation slices); or pass ``config`` and
            ``layouts`` directly.

    ``policy.act(observations) -> actions`` maps the parallel env's observation dict to its
    action dict; ``policy(agent, observation)`` acts for one agent;
    ``policy.act_batch({agent: (n, obs_dim)}) -> {agent: (n, 3)}`` acts for n envs at once (row i
    as ``act`` on row i; saturation counted per row).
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

    def act_batch(self, observations: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
        """``{agent: (n, obs_dim) observations} -> {agent: (n, 3) float32 actions}``, row by row as :meth:`act`."""
        unknown = [a for a in observations if a not in self.agents]
        if unknown:
            raise ValueError(f"unknown agent {str(unknown[0])[:60]!r}; expected one of {list(self.agents)}")
        # Every batch is checked (acceleration_batch raises) before any saturation is counted.
        raw = {a: self.agents[a].acceleration_batch(obs) * self.agents[a].scale for a, obs in observations.items()}
        return {agent: self.agents[agent]._finish_batch(actions) for agent, actions in raw.items()}

    @property
    def saturated(self) -> Dict[str, int]:
        """How many actions per agent exceeded [-1, 1] (and were clipped by the env)."""
        return {a: p.saturated for a, p in self.agents.items()}
