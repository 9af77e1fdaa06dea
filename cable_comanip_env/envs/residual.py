"""Residual actions: each robot's action is a bounded learned correction to its own admittance command.

For the residual learners (``cable-comanip train --env residual-shared``, ``residual-slave-only``,
``residual-master-only``): robot i, at every step, commands

    a_i = clip(u_adm,i(o_i) + scale * clip(r_i, -1, 1), -1, 1)

where u_adm,i(o_i) is the paper's admittance controller (``baselines``) on robot i's own local
observation o_i, normalised by its acceleration limit as the env's actions are, and r_i the
learner's action for robot i in [-1, 1]. ``scale`` bounds the correction: a fraction of the
robot's acceleration limit (0.3: at most 30 % of it). The correction depends on o_i only, so a
residual policy that acts from local observations stays communication-less; with r_i = 0 the
robots fly the baseline exactly (bit for bit: a test). Robots that are not listed in ``agents``
take their actions as given (the scripted partner of a single-learner view).

:class:`ResidualActions` wraps the parallel env (a PettingZoo ``ParallelEnv``, possibly
reward-wrapped: the reward then sees the composed command a_i); :class:`BatchedResidualActions`
wraps the batched env (``{agent: (N, 3)}`` actions, the controller's ``act_batch``, row i as the
single env's). Observations, rewards and infos pass through unchanged.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from baselines import AdmittancePolicy
from cable_comanip_env.core.validation import quote

#: The largest correction scale (a multiple of the acceleration limit): beyond it the baseline is noise.
MAX_SCALE = 2.0


def check_residual(scale: Any, agents: Sequence[str], possible: Sequence[str]) -> Tuple[float, Tuple[str, ...]]:
    """``(scale, agents)`` validated, or ValueError naming the problem."""
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 < float(scale) <= MAX_SCALE:
        raise ValueError(f"residual scale={quote(scale)} must be a number in (0, {MAX_SCALE:g}] "
                         "(the correction's bound, a fraction of the acceleration limit)")
    agents = tuple(agents)
    unknown = [a for a in agents if a not in possible]
    if unknown or not agents or len(set(agents)) != len(agents):
        raise ValueError(f"residual agents={quote(list(agents))} must be distinct agents of {list(possible)}")
    return float(scale), agents


def residual_command(baseline: Any, learned: Any, scale: float) -> np.ndarray:
    """``clip(baseline + scale * clip(learned, -1, 1), -1, 1)`` in float64: the one composition of
    the wrappers below and of a loaded residual run (``LearnedPolicy``). `baseline` is the
    admittance controller's normalised action (float32), `learned` the policy's."""
    part = np.clip(np.asarray(learned, dtype=np.float64), -1.0, 1.0)
    return np.clip(np.asarray(baseline, dtype=np.float64) + scale * part, -1.0, 1.0)


def _learned_part(agent: str, value: Any, shape: Tuple[int, ...]) -> np.ndarray:
    """The learner's action of `agent` as float64, or ValueError (nothing changes)."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"residual action of {agent!r} is not numeric: {quote(value)}") from None
    if array.shape != shape:
        raise ValueError(f"residual action of {agent!r} has shape {array.shape}; expected {shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"residual action of {agent!r} is not finite: {quote(value)}")
    return array


class ResidualActions(BaseParallelWrapper):
    """The parallel env with residual actions for `agents` (see the module docstring).

    Args:
        env: the parallel env (``observation_format="local"``), possibly wrapped.
        scale: the correction's bound, a fraction of the acceleration limit, in (0, 2].
        agents: the robots that act residually (default: all).

    Raises:
        ValueError: a scale outside (0, 2], unknown agents, an env whose observations are not local.
    """

    def __init__(self, env: Any, scale: float, agents: Optional[Sequence[str]] = None):
        super().__init__(env)
        core = env.unwrapped
        if getattr(core, "observation_format", "local") != "local":
            raise ValueError("residual actions need the env's local observations (observation_format='local')")
        self.scale, self.residual_agents = check_residual(scale, core.possible_agents if agents is None else agents,
                                                          core.possible_agents)
        controller = AdmittancePolicy(core)
        self.controllers = {a: controller.agents[a] for a in self.residual_agents}
        self._observations: Dict[str, np.ndarray] = {}

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self._observations = observations
        return observations, infos

    def step(self, actions: Mapping[str, Any]):
        """The env's step with each residual robot's command composed from its own last observation.

        Raises:
            ValueError: a residual action of the wrong shape, not numeric or not finite (nothing
                changes); the env's own errors for the other actions.
            RuntimeError: before :meth:`reset`.
        """
        if not self._observations:
            raise RuntimeError("step() before reset()")
        composed = dict(actions)
        learned = {a: _learned_part(a, actions[a], (3,)) for a in self.residual_agents if a in actions}
        for agent, part in learned.items():
            composed[agent] = residual_command(self.controllers[agent](self._observations[agent]), part, self.scale)
        observations, rewards, terminations, truncations, infos = self.env.step(composed)
        self._observations = observations
        return observations, rewards, terminations, truncations, infos


class BatchedResidualActions:
    """The batched env (possibly reward-wrapped) with residual actions for `agents`.

    ``step({agent: (N, 3)})`` composes every copy's command from that copy's observation with the
    controller's ``act_batch`` (row i equals the single-observation call); every other attribute is
    the wrapped env's. Args and errors: as :class:`ResidualActions`.
    """

    def __init__(self, env: Any, scale: float, agents: Optional[Sequence[str]] = None):
        self.env = env
        if getattr(env, "observation_format", "local") != "local":
            raise ValueError("residual actions need the env's local observations (observation_format='local')")
        possible = list(env.possible_agents)
        self.scale, self.residual_agents = check_residual(scale, possible if agents is None else agents, possible)
        controller = AdmittancePolicy(config=env.config, layouts={a: env.observation_layout(a) for a in possible})
        self.controllers = {a: controller.agents[a] for a in self.residual_agents}
        self._observations: Dict[str, np.ndarray] = {}

    def __getattr__(self, name: str) -> Any:
        if name in ("env", "_observations"):  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self, seed: Any = None, options: Optional[dict] = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self._observations = observations
        return observations, infos

    def step(self, actions: Mapping[str, Any]):
        """The wrapped env's step with the composed commands (SAME_STEP autoreset: the observations
        kept are the new episodes' first ones where copies reset, as the learner sees them)."""
        if not self._observations:
            raise RuntimeError("step() before reset()")
        composed = dict(actions)
        shape = (self.env.num_envs, 3)
        learned = {a: _learned_part(a, actions[a], shape) for a in self.residual_agents if a in actions}
        for agent, part in learned.items():
            baseline = self.controllers[agent].act_batch(self._observations[agent])
            composed[agent] = residual_command(baseline, part, self.scale)
        observations, rewards, terminations, truncations, infos = self.env.step(composed)
        self._observations = observations
        return observations, rewards, terminations, truncations, infos

    def observation_space(self, agent: str) -> Any:
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        return self.env.action_space(agent)
