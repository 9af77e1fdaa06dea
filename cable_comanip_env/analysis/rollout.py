"""One rollout implementation: run a policy for an episode of the parallel env and measure it.

A *policy* is any callable ``observations -> actions`` on the parallel env's dicts
(``{"master": obs, "slave": obs} -> {"master": action, "slave": action}``), e.g.
``AdmittancePolicy(env).act`` or a wrapper around a trained network. :func:`rollout` runs one
episode and returns an :class:`~cable_comanip_env.analysis.episode.EpisodeResult`;
:func:`rollouts` runs one per seed. The evaluation, the comparison and the periodic evaluation
during training all use these.

    >>> from cable_comanip_env.envs.parallel import CableComanipEnv
    >>> from cable_comanip_env.analysis.rollout import admittance_policy_factory, rollout
    >>> env = CableComanipEnv(task__time_limit=1.0)
    >>> result = rollout(env, admittance_policy_factory(env), seed=0)
    >>> result.steps
    50
"""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from baselines import AdmittancePolicy
from cable_comanip_env.analysis.episode import EpisodeResult, EpisodeTrace
from cable_comanip_env.analysis.metrics import convergence_time, nan_reduce
from cable_comanip_env.task.rewards import effort
from cable_comanip_env.task.kernels import clip_finite_commands
from cable_comanip_env.envs.client_options import require_readable_infos

#: ``observations -> actions`` on the parallel env's per-agent dicts.
Policy = Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]]
#: Builds a policy for a given (parallel) env; called once per episode so stateful policies
#: (e.g. recurrent ones) start fresh.
PolicyFactory = Callable[[Any], Policy]

_TRACE_KEYS = ("load_position_error", "load_attitude_error", "load_pitch_yaw_error")


class TraceRecorder:
    """Collects the per-step infos into lists (cheap next to a ~0.1 ms env step)."""

    def __init__(self, agents: Sequence[str]) -> None:
        self.agents = tuple(agents)
        self.columns: Dict[str, List[float]] = {key: [] for key in ("time", *_TRACE_KEYS)}
        self.tensions: List[Tuple[float, ...]] = []

    def add(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        """Record one sample from the env's infos (the shared metrics are read from the master's)."""
        shared = infos[self.agents[0]]
        # A metric missing from the infos (e.g. a wrapper dropped it) is recorded as NaN.
        for key, column in self.columns.items():
            column.append(float(shared.get(key, math.nan)))
        self.tensions.append(tuple(float(infos[a].get("cable_tension", math.nan)) for a in self.agents))

    def trace(self) -> EpisodeTrace:
        """The samples so far as arrays."""
        c = self.columns
        return EpisodeTrace(
            time=np.array(c["time"]), position_error=np.array(c["load_position_error"]),
            attitude_error=np.array(c["load_attitude_error"]), pitch_yaw_error=np.array(c["load_pitch_yaw_error"]),
            cable_tension=np.array(self.tensions, dtype=float).reshape(-1, len(self.agents)), agents=self.agents)


def step_effort(actions: Mapping[str, Any]) -> float:
    """:func:`cable_comanip_env.task.rewards.effort` of the robots' actions, clipped to [-1, 1]
    as the env applies them: the mean over robots of |a_i|² [-]."""
    clipped = np.array(list(actions.values()), dtype=np.float64)  # a new array
    clip_finite_commands(clipped)  # the env's clip (a non-finite action stays as it is: NaN effort)
    return effort(clipped)


def rollout(env: Any, policy: Policy, seed: Optional[int], options: Optional[dict] = None,
            label: Optional[str] = None) -> EpisodeResult:
    """Run one episode of the parallel env with `policy` and measure it.

    Args:
        env: a :class:`~cable_comanip_env.envs.parallel.CableComanipEnv` (or a wrapper of it
            with the same parallel API).
        policy: ``observations -> actions`` (see :data:`Policy`).
        seed: passed to ``env.reset``.
        options: passed to ``env.reset`` (e.g. ``{"initial_state": {...}}``).
        label: the start's name in tables (default: the seed).

    Returns:
        The episode's :class:`~cable_comanip_env.analysis.episode.EpisodeResult`: the return
        sums the master's rewards, the effort is the mean over steps of :func:`step_effort`.

    Raises:
        ValueError: from the env, for invalid actions or reset options.
    """
    require_readable_infos(env, "analysis.rollout")
    config = getattr(env, "unwrapped", env).config
    task, master = config.task, config.agents[0]
    observations, infos = env.reset(seed=seed, options=options)
    recorder = TraceRecorder(config.agents)
    recorder.add(infos)
    total_reward = effort_sum = 0.0
    steps = 0
    terminated = False
    while env.agents:
        actions = policy(observations)
        observations, rewards, terminations, _, infos = env.step(actions)
        steps += 1
        total_reward += float(rewards[master])
        effort_sum += step_effort(actions)
        terminated = any(terminations.values())
        recorder.add(infos)
    trace = recorder.trace()
    final = infos[master]
    converged_at = None if terminated else convergence_time(
        trace.time, trace.position_error, trace.attitude_error,
        task.success_position_tolerance, task.success_attitude_tolerance)
    return EpisodeResult(
        seed=seed,
        label=label if label is not None else str(seed),
        success=bool(final.get("is_success", False)) and not terminated,
        final_position_error=float(trace.position_error[-1]),
        final_attitude_error=float(trace.attitude_error[-1]),
        final_pitch_yaw_error=float(trace.pitch_yaw_error[-1]),
        convergence_time=converged_at,
        peak_tension=nan_reduce(np.nanmax, trace.cable_tension),
        termination_reason=final.get("termination_reason") if terminated else None,
        episode_return=total_reward,
        control_effort=effort_sum / steps if steps else 0.0,
        steps=steps,
        trace=trace,
    )


def rollouts(env: Any, policy_factory: PolicyFactory, seeds: Iterable[Optional[int]],
             options: Union[dict, Callable[[Optional[int]], dict], None] = None,
             on_episode: Optional[Callable[[EpisodeResult], None]] = None) -> List[EpisodeResult]:
    """One :func:`rollout` per seed, each with a fresh ``policy_factory(env)``.

    Args:
        env: the parallel env (reused: each episode starts with ``reset(seed=seed)``).
        policy_factory: ``env -> policy`` (see :data:`PolicyFactory`).
        seeds: reset seeds, in order.
        options: ``env.reset`` options for every episode, or ``seed -> options`` (e.g. an
            explicit start per seed, :func:`~cable_comanip_env.analysis.seeds.ood_start`).
        on_episode: called with each result as soon as its episode ends (e.g. to count it on a
            progress bar).

    Returns:
        The results, in seed order.
    """
    results = []
    for seed in seeds:
        results.append(rollout(env, policy_factory(env), seed, options(seed) if callable(options) else options))
        if on_episode is not None:
            on_episode(results[-1])
    return results


def admittance_policy_factory(env: Any) -> Policy:
    """The paper's master-slave admittance baseline (``baselines.AdmittancePolicy``)."""
    return AdmittancePolicy(env).act
