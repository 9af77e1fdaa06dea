"""Throughput of the batched env against bare ``mujoco.batch``, in one process.

Two loops per configuration (``num_envs`` copies on ``num_threads`` threads), each of ``steps``
batch steps:

* **bare**: ``mujoco.batch.Batch(model, nsim=num_envs, nthread=num_threads).step(nstep=frame_skip)``
  on the env's own ``MjModel``, every copy started from the batched env's reset state, ``ctrl``
  left as it is: MuJoCo's physics of the same system and nothing else. With quadrotors
  (``robot_model="quadrotor"``) the bare loop is what flying them takes at the least: per physics
  substep, the compiled inner loop of every copy (``sim.batched_inner_loop.lee_copies``, one call,
  commands zero: hover) then ``Batch.step(nstep=1)``;
* **batched**: ``env.step(actions)`` of :func:`cable_comanip_env.batched_env` with the same copies
  and threads, on small random actions drawn beforehand in antithetic pairs: each even step's
  uniformly in ``action_scale`` = 0.1 of the range, the next step's their negatives, so that the
  robots' velocities do not random-walk (with independent draws, 2 % of the range was enough for
  six robots to drift into each other within 200 steps): the robots hover and the load swings, and
  episodes do not end within the timed steps, as in the bare loop, which never resets. The loop
  times the physics plus the observations, rewards, termination checks and infos. A reset costs
  0.5 (two robots) to 3 ms (six) per copy (it runs the single env's reset code), so an ended
  episode weighs on the ratio: the ``episodes`` column counts them (0 is the comparison the ratio
  is meant to be).

The loops alternate, once untimed (warm-up), then ``repeats`` times each; the best (minimum) time
of each is reported. The figure of merit is the throughput ratio batched / bare (env-steps per
second), the issue's goal being >= 0.9 (for quadrotors too).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from time import perf_counter
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from mujoco.batch import Batch

from cable_comanip_env.envs.batched import BatchedCableEnv

#: The configurations ``cable-comanip bench`` times by default: (copies, threads).
DEFAULT_CONFIGURATIONS: Tuple[Tuple[int, int], ...] = ((64, 1), (256, 1), (256, 2))
#: The quadrotor configurations ``cable-comanip bench`` times by default (``--batched-quadrotor``).
DEFAULT_QUADROTOR_CONFIGURATIONS: Tuple[Tuple[int, int], ...] = ((64, 1), (256, 2))


@dataclass
class BatchedTiming:
    """Best-of-repeats timings of one configuration.

    Attributes:
        num_envs, num_threads: the configuration.
        steps: batch steps per repeat (each ``num_envs`` env-steps).
        bare_seconds, batched_seconds: wall time of each repeat [s].
        episodes: episodes that ended (and were reset) in the batched env's timed repeats.
        robot_model: the robots (``"quadrotor"``: the bare loop runs their inner loop too).
    """

    num_envs: int
    num_threads: int
    steps: int
    bare_seconds: List[float]
    batched_seconds: List[float]
    episodes: int
    robot_model: str = "double_integrator"

    def env_steps_per_second(self, which: str) -> float:
        """Env-steps per wall-clock second of the best repeat of ``"bare"`` or ``"batched"`` [1/s]."""
        best = min(self.bare_seconds if which == "bare" else self.batched_seconds)
        return self.num_envs * self.steps / best

    @property
    def ratio(self) -> float:
        """Throughput of the batched env / throughput of bare ``mujoco.batch`` (goal: >= 0.9)."""
        return self.env_steps_per_second("batched") / self.env_steps_per_second("bare")

    def to_dict(self) -> Dict[str, Any]:
        return {**asdict(self), "bare_env_steps_per_second": self.env_steps_per_second("bare"),
                "batched_env_steps_per_second": self.env_steps_per_second("batched"), "ratio": self.ratio}


def antithetic_actions(agents: Sequence[str], num_envs: int, steps: int, scale: float,
                       seed: int) -> List[Dict[str, np.ndarray]]:
    """`steps` action dicts ``{agent: (num_envs, 3) float32}``: even steps uniform in [-scale, scale],
    each odd step the negatives of the step before (the robots' velocities stay within one step's
    change instead of random-walking)."""
    rng = np.random.default_rng(seed)
    actions: List[Dict[str, np.ndarray]] = []
    for k in range(steps):
        if k % 2 == 0:
            actions.append({a: rng.uniform(-scale, scale, (num_envs, 3)).astype(np.float32) for a in agents})
        else:
            actions.append({a: -value for a, value in actions[-1].items()})
    return actions


def time_configuration(num_envs: int, num_threads: int, steps: int = 200, repeats: int = 5, seed: int = 0,
                       scenario: str = "paper_regulation", progress: Optional[Callable[[str], None]] = None,
                       action_scale: float = 0.1, **overrides: Any) -> BatchedTiming:
    """Time the bare and batched loops of one configuration (see the module docstring)."""
    if steps < 1 or repeats < 1:
        raise ValueError(f"steps={steps} and repeats={repeats} must be >= 1")
    env = BatchedCableEnv(num_envs, scenario, num_threads=num_threads, **overrides)
    if env.backend != "mujoco.batch":
        raise ValueError(f"scenario {scenario!r} runs on the {env.backend!r} backend ({env.fallback_reason}); "
                         "the batched benchmark needs the mujoco.batch backend")
    env.reset(seed=seed)
    actions = antithetic_actions(env.possible_agents, num_envs, steps, action_scale, seed)
    bare = Batch(env.model, nsim=num_envs, nthread=num_threads)
    assert env.batch is not None and env._physics is not None
    start_state = env.batch.state.copy()  # every copy's reset state
    frame_skip = env.frame_skip
    inner_loop = env._physics.make_inner_loop(bare)  # the quadrotors' compiled inner loop, or None

    def run_bare() -> float:
        bare.state[:] = start_state
        if inner_loop is None:
            begin = perf_counter()
            for _ in range(steps):
                bare.step(nstep=frame_skip)
            return perf_counter() - begin
        inner_loop.restart(range(num_envs))
        state, substep, step = bare.state, inner_loop.substep, bare.step
        begin = perf_counter()
        for _ in range(steps * frame_skip):
            substep(state)
            step(nstep=1)
        return perf_counter() - begin

    def run_batched() -> Tuple[float, int]:
        env.reset(seed=seed)  # untimed: every repeat starts where the bare loop starts
        env_step = env.step
        ended = 0
        begin = perf_counter()
        for batch_actions in actions:
            _, _, terminated, truncated, _ = env_step(batch_actions)
            ended += int(terminated["master"].sum() + truncated["master"].sum())
        return perf_counter() - begin, ended

    run_bare()
    run_batched()
    bare_seconds, batched_seconds, episodes = [], [], 0
    for k in range(repeats):
        if progress is not None:
            progress(f"batched {num_envs} x {num_threads} thread(s): repeat {k + 1}/{repeats}")
        bare_seconds.append(run_bare())
        seconds, ended = run_batched()
        batched_seconds.append(seconds)
        episodes += ended
    env.close()
    return BatchedTiming(num_envs, num_threads, steps, bare_seconds, batched_seconds, episodes,
                         env.config.robot_model.value)


def run_batched_bench(configurations: Sequence[Tuple[int, int]] = DEFAULT_CONFIGURATIONS, steps: int = 200,
                      repeats: int = 5, seed: int = 0, progress: Optional[Callable[[str], None]] = None,
                      scenario: str = "paper_regulation", action_scale: float = 0.1,
                      **overrides: Any) -> List[BatchedTiming]:
    """:func:`time_configuration` of every ``(num_envs, num_threads)`` configuration."""
    return [time_configuration(n, t, steps, repeats, seed, scenario, progress, action_scale, **overrides)
            for n, t in configurations]


def format_batched(timings: Sequence[BatchedTiming]) -> str:
    """A Markdown table of the timings (one row per configuration)."""
    bare = "bare mujoco.batch"
    if any(t.robot_model == "quadrotor" for t in timings):
        bare += " + inner loop"
    rows = [f"| copies | threads | {bare} [env-steps/s] | batched env [env-steps/s] | ratio | episodes ended |",
            "|---:|---:|---:|---:|---:|---:|"]
    for t in timings:
        rows.append(f"| {t.num_envs} | {t.num_threads} | {t.env_steps_per_second('bare'):,.0f} | "
                    f"{t.env_steps_per_second('batched'):,.0f} | {t.ratio:.2f}x | {t.episodes} |")
    return "\n".join(rows)
