"""The paper's master-slave admittance controller, eq. (3), as a scripted baseline.

Each robot computes, from its own observation only,

    u_Ri = M_Ai^-1 ( -B_Ai dp_Ri/dt - K_Ai p_Ri - f_i + pi_Ai )

with its own position p_Ri, velocity dp_Ri/dt and measured cable force f_i, and the forcing
input pi_Ai it received before the mission. The gains are the controller's design parameters,
taken from the env's config (``gains.<agent>``). The action is u_Ri divided by the robot's
acceleration limit (the env clips it to [-1, 1]; :attr:`AdmittancePolicy.saturated` counts
how often that was needed).

One compiled function, :func:`admittance_law`, computes it for one observation or a batch of them
(one row per copy of a batched env): row for row the same numbers.
"""

from __future__ import annotations

from typing import Dict, Mapping

import numpy as np
from numba import njit

from cable_comanip_env.core.params import EnvConfig


@njit(cache=True, nogil=True, error_model="numpy")
def admittance_law(observations, starts, inverse_inertia, damping, stiffness, scale, out):
    """Eq. (3) on each row of an (n, obs_dim) array of one robot's observations, into out (n, 3).

    ``u = M_A^-1 ((-B_A v - K_A p) - f + pi) * scale`` with the robot's position p, velocity v,
    cable force f and forcing input pi read from the row at ``starts`` (4,); the gains are
    (3, 3) matrices [kg, N s/m, N/m] and ``scale`` 1 / u_max [s²/m] (1.0 for the acceleration itself).
    Computed in float64; ``out`` may be float32 (each result rounded once, as ``astype`` rounds).

    Returns:
        How many rows have a component beyond [-1, 1].
    """
    rows = observations.shape[0]
    p, v, f, pi = starts[0], starts[1], starts[2], starts[3]
    saturated = 0
    for n in range(rows):
        x = observations[n]
        inner0 = _net_force(x, 0, p, v, f, pi, damping, stiffness)
        inner1 = _net_force(x, 1, p, v, f, pi, damping, stiffness)
        inner2 = _net_force(x, 2, p, v, f, pi, damping, stiffness)
        beyond = False
        for i in range(3):
            u = ((inverse_inertia[i, 0] * inner0 + inverse_inertia[i, 1] * inner1)
                 + inverse_inertia[i, 2] * inner2) * scale
            out[n, i] = u
            beyond = beyond or abs(u) > 1.0
        if beyond:
            saturated += 1
    return saturated


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _net_force(x, i, p, v, f, pi, damping, stiffness):
    """Component i of eq. (3)'s bracket, (-B_A v - K_A p) - f + pi [N], from an observation row x
    (returned as a scalar, so that the law needs no temporary array per call)."""
    damped = (-damping[i, 0] * x[v] - damping[i, 1] * x[v + 1]) - damping[i, 2] * x[v + 2]
    sprung = (stiffness[i, 0] * x[p] + stiffness[i, 1] * x[p + 1]) + stiffness[i, 2] * x[p + 2]
    return ((damped - sprung) - x[f + i]) + x[pi + i]


class AdmittanceAgent:
    """Eq. (3) for one robot, from that robot's observation vector (:func:`admittance_law`)."""

    def __init__(self, config: EnvConfig, agent: str, layout: Mapping[str, slice]):
        agents = list(config.agents)
        if agent not in agents:
            raise ValueError(f"unknown agent {str(agent)[:60]!r}; expected one of {agents}")
        index = agents.index(agent)
        gains = config.gains[index]
        self.agent = agent
        self.inverse_inertia = np.linalg.inv(np.asarray(gains.inertia, dtype=float))
        self.damping = np.asarray(gains.damping, dtype=float)
        self.stiffness = np.asarray(gains.stiffness, dtype=float)
        self.scale = 1.0 / config.robots[index].max_acceleration
        slices = tuple(layout[name] for name in ("position", "velocity", "cable_force", "forcing_input"))
        if any(s.step not in (None, 1) or s.stop - s.start != 3 for s in slices):
            raise ValueError(f"the layout of {agent!r} must give 3 contiguous numbers per block, got {slices}")
        self.slices = slices
        self._starts = np.array([s.start for s in slices], dtype=np.int64)
        #: The observation size the layout describes (``act_batch`` checks its rows against it).
        self.observation_size = max(s.stop for s in layout.values())
        self.saturated = 0

    def _rows(self, observations) -> np.ndarray:
        """An (n, observation_size) float32 or float64 array, or ValueError (nothing counted)."""
        obs = np.asarray(observations)
        if obs.ndim != 2 or obs.shape[1] != self.observation_size:
            raise ValueError(f"{self.agent} observations must be an (n, {self.observation_size}) array, "
                             f"got shape {obs.shape}")
        return self._floats(obs)

    @staticmethod
    def _floats(obs: np.ndarray) -> np.ndarray:
        if obs.dtype.kind not in "fiu":
            raise ValueError(f"observations must be real numbers, got dtype {obs.dtype}")
        return obs if obs.dtype in _FLOATS else obs.astype(np.float64)

    def _row(self, observation) -> np.ndarray:
        """One observation as a (1, d) array; d may exceed the layout's size (a wrapper that appends
        to the observation, e.g. the communication channel): the law reads only its blocks."""
        obs = np.asarray(observation)
        if obs.ndim != 1 or obs.shape[0] < self.observation_size:
            raise ValueError(f"{self.agent} observation must be a vector of at least {self.observation_size} "
                             f"numbers, got shape {obs.shape}")
        return self._floats(obs)[None]

    def acceleration(self, observation: np.ndarray) -> np.ndarray:
        """u_Ri [m/s^2], world frame, (3,)."""
        return self._law(self._row(observation), 1.0, np.float64)[0]

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The normalised action, float32 (3,)."""
        return self._act(self._row(observation))[0]

    def acceleration_batch(self, observations: np.ndarray) -> np.ndarray:
        """u_Ri [m/s^2], world frame, for each row of an (n, obs_dim) array: (n, 3) float64."""
        return self._law(self._rows(observations), 1.0, np.float64)

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """The normalised actions of an (n, obs_dim) batch of observations: (n, 3) float32.

        Row i is ``self(observations[i])``; :attr:`saturated` counts the rows that exceeded
        [-1, 1] (the env clips them).
        """
        return self._act(self._rows(observations))

    def _act(self, rows: np.ndarray) -> np.ndarray:
        """The normalised float32 actions of checked rows; counts the saturated ones."""
        return self._law(rows, self.scale, np.float32, count=True)

    def _law(self, rows: np.ndarray, scale: float, dtype: type, count: bool = False) -> np.ndarray:
        out: np.ndarray = np.empty((rows.shape[0], 3), dtype)
        saturated = admittance_law(rows, self._starts, self.inverse_inertia, self.damping, self.stiffness, scale, out)
        if count:
            self.saturated += saturated
        return out


#: The observation dtypes the law is compiled for without a conversion (float32, the env's; float64).
_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))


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
        rows = {a: self.agents[a]._rows(obs) for a, obs in observations.items()}  # every batch checked first
        return {agent: self.agents[agent]._act(obs) for agent, obs in rows.items()}

    @property
    def saturated(self) -> Dict[str, int]:
        """How many actions per agent exceeded [-1, 1] (and were clipped by the env)."""
        return {a: p.saturated for a, p in self.agents.items()}
