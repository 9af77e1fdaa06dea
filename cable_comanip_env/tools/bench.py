"""Throughput of the env against raw MuJoCo, in one process.

Three loops, each of ``steps`` control steps of ``frame_skip`` physics steps:

* **raw**: ``mujoco.mj_step(model, data, nstep=frame_skip)`` on the env's own ``MjModel`` with a
  fresh ``MjData`` started from the env's reset state (``ctrl = 0``: the robots hover and
  the load swings);
* **parallel**: ``env.step(actions)`` with uniformly random actions generated beforehand (so
  the RNG is not timed);
* **aec**: the AEC env (PettingZoo's ``parallel_to_aec`` of the parallel env, what
  ``cable_comanip_env.env()`` returns) in the usual ``agent_iter`` style,
  ``env.last()`` then ``env.step(action)`` per agent; one cycle of the two agents is one
  physics step and is what the AEC figures count as one step;
* **quadrotor**: the same parallel env with ``robot_model="quadrotor"`` (rigid quadrotors, a
  geometric inner loop at every physics step) on the same actions; its ratio to **parallel** is
  what flying real robots costs over ideal ones;
* **view**: the SlaveOnly Gymnasium view as ``gym.make("CableComanip/SlaveOnly-v0")`` builds it
  (its wrappers included), ``view.step(action)`` with the slave's random actions; the scripted
  admittance master acts inside the step, so its cost is in the figure;
* **baseline_episode**: whole episodes of :data:`BASELINE_EPISODE_SECONDS` (60 s, whatever the
  scenario's time limit) with both robots scripted by the admittance baseline, the loop of
  ``cable-comanip evaluate``: ``policy.act(observations)`` then ``env.step(actions)``, one
  episode per seed ``seed, seed + 1, ...``, as many as make at least ``steps`` control steps. Its
  "x real time" column is the real-time factor: simulated seconds per wall-clock second.

Every loop restarts at episode ends (the time limit, or a termination, which random actions
cause); the restarts (``reset`` or restoring the raw state) are *not* timed, because they are
not what the ratio is about. Raw restarts every ``max_episode_steps`` calls, like the env.
Each loop runs once untimed (warm-up), then ``repeats`` times, interleaved so that a slow
spell of a shared machine hits all three alike; the best (minimum) time of each is reported.
"""

from __future__ import annotations

import os
import platform
from dataclasses import asdict, dataclass
from time import perf_counter
from typing import Any, Callable, Dict, List, Optional, Sequence

import gymnasium as gym
import mujoco
import numba
import numpy as np
import pettingzoo
from pettingzoo.utils.conversions import parallel_to_aec

from baselines import AdmittancePolicy
from cable_comanip_env._version import __version__
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.envs.registration import register_envs
from cable_comanip_env.learning.provenance import cpu_model

#: Upper bound of ``steps`` and ``warmup``: the random actions are drawn beforehand (48 bytes a step).
MAX_STEPS = 10_000_000
#: Length of the baseline loop's episodes [s] (the 60-s episodes of ``cable-comanip evaluate``'s figures).
BASELINE_EPISODE_SECONDS = 60.0
#: The Gymnasium id of the view loop.
VIEW_ID = "CableComanip/SlaveOnly-v0"


@dataclass
class Timing:
    """Best-of-repeats timing of one loop.

    Attributes:
        name: the loop (``raw``, ``parallel``, ``aec``).
        description: what one step is.
        steps: control steps per repeat.
        seconds: wall time of each repeat [s], resets excluded.
        episodes: episodes started per repeat (resets, untimed).
    """

    name: str
    description: str
    steps: int
    seconds: List[float]
    episodes: int

    @property
    def best_seconds(self) -> float:
        """The fastest repeat [s]."""
        return min(self.seconds)

    @property
    def seconds_per_step(self) -> float:
        """[s] per control step in the fastest repeat."""
        return self.best_seconds / self.steps

    @property
    def steps_per_second(self) -> float:
        """Control steps per wall-clock second in the fastest repeat [1/s]."""
        return self.steps / self.best_seconds

    def to_dict(self) -> Dict[str, Any]:
        return {**asdict(self), "best_seconds": self.best_seconds, "seconds_per_step": self.seconds_per_step,
                "steps_per_second": self.steps_per_second}


@dataclass
class BenchReport:
    """All three timings, the settings and the machine.

    Attributes:
        machine: platform, CPU, library versions.
        settings: scenario, steps, repeats, warm-up, frame_skip, physics step [s], control period [s].
        timings: ``raw``, ``parallel``, ``aec``, ``quadrotor``, ``view`` and ``baseline_episode``
            (reports of older versions lack the last ones).
    """

    machine: Dict[str, Any]
    settings: Dict[str, Any]
    timings: Dict[str, Timing]

    def ratio(self, name: str) -> float:
        """Time per step of loop `name` / time per raw ``mj_step(nstep=frame_skip)`` call."""
        return self.timings[name].seconds_per_step / self.timings["raw"].seconds_per_step

    def real_time_factor(self, name: str) -> float:
        """Simulated seconds per wall-clock second of loop `name` (its steps/s times the control period)."""
        return self.timings[name].steps_per_second * self.settings["control_period"]

    def to_dict(self) -> Dict[str, Any]:
        out = {"machine": self.machine, "settings": self.settings,
               "timings": {name: t.to_dict() for name, t in self.timings.items()},
               "ratio_parallel_to_raw": self.ratio("parallel"), "ratio_aec_to_raw": self.ratio("aec")}
        for name in ("quadrotor", "view"):
            if name in self.timings:
                out[f"ratio_{name}_to_raw"] = self.ratio(name)
        if "baseline_episode" in self.timings:
            out["ratio_baseline_episode_to_raw"] = self.ratio("baseline_episode")
            out["real_time_factor_baseline_episode"] = self.real_time_factor("baseline_episode")
        return out


# ---------------------------------------------------------------------------- machine
def machine_info() -> Dict[str, Any]:
    """Where the numbers come from: platform, CPU, core count, Python and library versions."""
    return {
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "pettingzoo": pettingzoo.__version__,
        "numba": numba.__version__,
        "cable_comanip_env": __version__,
    }


# ---------------------------------------------------------------------------- loops
def random_actions(steps: int, seed: int, agents: Sequence[str] = ("master", "slave")) -> List[Dict[str, np.ndarray]]:
    """`steps` action dicts of `agents`, uniform in [-1, 1], float32 like the action space."""
    values = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, len(agents), 3)).astype(np.float32)
    return [{agent: row[i] for i, agent in enumerate(agents)} for row in values]


def time_raw(model: mujoco.MjModel, data: mujoco.MjData, initial: Dict[str, np.ndarray], steps: int,
             nstep: int, episode_steps: int) -> tuple:
    """Time `steps` calls of ``mj_step(model, data, nstep=nstep)``, restoring `initial` (untimed)
    every `episode_steps` calls. Returns (seconds, episodes)."""
    step = mujoco.mj_step
    total, done, episodes = 0.0, 0, 0
    while done < steps:
        _restore(model, data, initial)
        episodes += 1
        chunk = min(episode_steps, steps - done)
        start = perf_counter()
        for _ in range(chunk):
            step(model, data, nstep=nstep)
        total += perf_counter() - start
        done += chunk
    return total, episodes


def time_parallel(env, actions: List[Dict[str, np.ndarray]], seed: int) -> tuple:
    """Time ``env.step`` over `actions`, resetting (untimed) at episode ends. Returns (seconds, episodes)."""
    env.reset(seed=seed)
    step = env.step
    total, i, n, episodes = 0.0, 0, len(actions), 1
    while i < n:
        start = perf_counter()
        while i < n:
            step(actions[i])
            i += 1
            if not env.agents:
                break
        total += perf_counter() - start
        if not env.agents and i < n:
            env.reset()
            episodes += 1
    return total, episodes


def time_aec(aec, actions: List[Dict[str, np.ndarray]], seed: int) -> tuple:
    """Time AEC cycles (``last()`` + ``step()`` for each agent) over `actions`, resetting
    (untimed) at episode ends. Returns (seconds, episodes)."""
    aec.reset(seed=seed)
    total, i, n, episodes = 0.0, 0, len(actions), 1
    while i < n:
        start = perf_counter()
        ended = False
        while i < n and not ended:
            cycle = actions[i]
            for _ in cycle:
                agent = aec.agent_selection
                aec.last()
                aec.step(cycle[agent])
            i += 1
            ended = aec.terminations[aec.agent_selection] or aec.truncations[aec.agent_selection]
        total += perf_counter() - start
        if ended and i < n:
            aec.reset()
            episodes += 1
    return total, episodes


def time_view(view, actions: List[Dict[str, np.ndarray]], seed: int, learner: str = "slave") -> tuple:
    """Time ``view.step`` with the learner's actions of `actions`, resetting (untimed) at episode
    ends. Returns (seconds, episodes)."""
    view.reset(seed=seed)
    step = view.step
    total, i, n, episodes = 0.0, 0, len(actions), 1
    while i < n:
        start = perf_counter()
        while i < n:
            _, _, terminated, truncated, _ = step(actions[i][learner])
            i += 1
            if terminated or truncated:
                break
        total += perf_counter() - start
        if (terminated or truncated) and i < n:
            view.reset()
            episodes += 1
    return total, episodes


def time_baseline_episodes(env, policy: AdmittancePolicy, episodes: int, seed: int) -> tuple:
    """Time `episodes` whole episodes of `env` driven by `policy` (``policy.act`` then
    ``env.step``), seeds ``seed, seed + 1, ...``; the resets are not timed. Returns (seconds,
    control steps)."""
    act, step = policy.act, env.step
    total, steps = 0.0, 0
    for k in range(episodes):
        observations, _ = env.reset(seed=seed + k)
        done = 0
        start = perf_counter()
        while env.agents:
            observations = step(act(observations))[0]
            done += 1
        total += perf_counter() - start
        steps += done
    return total, steps


def _snapshot(data: mujoco.MjData) -> Dict[str, np.ndarray]:
    return {"qpos": data.qpos.copy(), "qvel": data.qvel.copy(), "time": np.array(data.time)}


def _restore(model: mujoco.MjModel, data: mujoco.MjData, state: Dict[str, np.ndarray]) -> None:
    mujoco.mj_resetData(model, data)
    data.qpos[:] = state["qpos"]
    data.qvel[:] = state["qvel"]
    data.time = float(state["time"])
    mujoco.mj_forward(model, data)


# ---------------------------------------------------------------------------- driver
def run_bench(scenario: str = "paper_regulation", steps: int = 20000, repeats: int = 5,
              warmup: Optional[int] = None, seed: int = 0,
              progress: Optional[Callable[[str], None]] = None, **overrides: Any) -> BenchReport:
    """Time the raw, parallel, AEC, quadrotor, view and baseline-episode loops (see the module docstring).

    Args:
        scenario: scenario name or YAML path.
        steps: control steps per repeat and loop (>= 1).
        repeats: timed repeats per loop (>= 1); the best is reported.
        warmup: untimed steps per loop before the repeats; default min(steps, 2000).
        seed: seed of the random actions and of the resets.
        progress: called with a short message before each repeat (e.g. ``print`` to stderr).
        **overrides: config overrides (env keyword form).

    Returns:
        The :class:`BenchReport`.

    Raises:
        ValueError: steps, repeats or warmup out of range.
        ConfigError: unknown scenario or bad override (a ValueError).
    """
    if not 1 <= steps <= MAX_STEPS or repeats < 1:
        raise ValueError(f"steps={steps} must be in 1..{MAX_STEPS:,} and repeats={repeats} >= 1")
    warmup = min(steps, 2000) if warmup is None else warmup
    if not 0 <= warmup <= MAX_STEPS:
        raise ValueError(f"warmup={warmup} must be in 0..{MAX_STEPS:,}")
    parallel = CableComanipEnv(scenario, **overrides)
    aec = parallel_to_aec(CableComanipEnv(scenario, **overrides))
    quadrotor = CableComanipEnv(scenario, **{**overrides, "robot_model": "quadrotor"})
    register_envs()
    # the single-learner views are the two-robot team's
    view = gym.make(VIEW_ID, scenario=scenario, **overrides) if parallel.config.num_robots == 2 else None
    baseline_env = CableComanipEnv(parallel.config, time_limit=BASELINE_EPISODE_SECONDS)
    baseline = AdmittancePolicy(baseline_env)
    parallel.reset(seed=seed)
    model = parallel.model
    data = mujoco.MjData(model)  # a fresh MjData, started from the env's reset state
    initial = _snapshot(parallel.data)
    nstep, episode_steps = parallel.frame_skip, parallel.max_episode_steps
    actions = random_actions(steps, seed, parallel.possible_agents)
    baseline_episodes = -(-steps // baseline_env.max_episode_steps)  # at least `steps` control steps
    baseline_steps: Dict[str, int] = {}

    def run_baseline(acts: List[Dict[str, np.ndarray]]) -> tuple:
        count = baseline_episodes if len(acts) == steps else 1  # one episode for the warm-up
        elapsed, baseline_steps["done"] = time_baseline_episodes(baseline_env, baseline, count, seed)
        return elapsed, count

    loops = {
        "raw": (f"mj_step(nstep={nstep})",
                lambda acts: time_raw(model, data, initial, len(acts), nstep, episode_steps)),
        "parallel": ("parallel env.step, random actions", lambda acts: time_parallel(parallel, acts, seed)),
        "aec": (f"AEC env, {len(parallel.possible_agents)} agent steps (last+step)",
                lambda acts: time_aec(aec, acts, seed)),
        "quadrotor": ("parallel env.step, quadrotor robots", lambda acts: time_parallel(quadrotor, acts, seed)),
        "view": ("SlaveOnly view.step, scripted master", lambda acts: time_view(view, acts, seed)),
        "baseline_episode": (f"{BASELINE_EPISODE_SECONDS:g}-s baseline episode, act+step", run_baseline),
    }
    if view is None:
        del loops["view"]
    if warmup:
        for _, run in loops.values():
            run(actions[:warmup])
    seconds: Dict[str, List[float]] = {name: [] for name in loops}
    episodes: Dict[str, int] = {}
    for repeat in range(repeats):
        for name, (_, run) in loops.items():
            if progress is not None:
                progress(f"bench: {name} repeat {repeat + 1}/{repeats}")
            elapsed, episodes[name] = run(actions)
            seconds[name].append(elapsed)
    for env in (parallel, aec, quadrotor, view, baseline_env):
        if env is not None:
            env.close()
    timings = {name: Timing(name, description, steps, seconds[name], episodes[name])
               for name, (description, _) in loops.items()}
    timings["baseline_episode"].steps = baseline_steps["done"]
    settings = {"scenario": str(scenario), "overrides": overrides, "steps": steps, "repeats": repeats,
                "warmup": warmup, "seed": seed, "frame_skip": nstep, "physics_step": parallel.config.task.physics_step,
                "control_period": parallel.dt, "max_episode_steps": episode_steps,
                "baseline_episode_seconds": BASELINE_EPISODE_SECONDS, "view_id": VIEW_ID}
    return BenchReport(machine_info(), settings, timings)


def format_bench(report: BenchReport) -> str:
    """The report as plain text: machine, settings, one row per loop, the ratio line."""
    m, s = report.machine, report.settings
    lines = [
        f"machine: {m['platform']}; CPU: {m['cpu']} ({m['cpu_count']} logical cores)",
        f"versions: python {m['python']}, mujoco {m['mujoco']}, numpy {m['numpy']}, "
        f"pettingzoo {m['pettingzoo']}, numba {m.get('numba')}, cable_comanip_env {m['cable_comanip_env']}",
        f"settings: {s['scenario']}, {s['steps']} steps per repeat, best of {s['repeats']} repeats "
        f"after {s['warmup']} warm-up steps; frame_skip {s['frame_skip']} x {s['physics_step']:g} s "
        f"= {s['control_period']:g} s per step; resets not timed",
        "",
    ]
    header = ("loop", "one step", "steps/s", "us/step", "x real time", "x raw", "episodes")
    rows = [header]
    for name, t in report.timings.items():
        rows.append((name, t.description, f"{t.steps_per_second:,.0f}", f"{1e6 * t.seconds_per_step:.1f}",
                     f"{t.steps_per_second * s['control_period']:,.0f}", f"{report.ratio(name):.2f}",
                     str(t.episodes)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    for row in rows:
        lines.append("  ".join([row[0].ljust(widths[0]), row[1].ljust(widths[1])]
                               + [cell.rjust(w) for cell, w in zip(row[2:], widths[2:])]).rstrip())
    lines.append("")
    lines.append(f"ratio env/raw = {report.ratio('parallel'):.2f}, AEC/raw = {report.ratio('aec'):.2f} "
                 f"(time per env step / time per raw mj_step(nstep={s['frame_skip']}) call)")
    if "quadrotor" in report.timings:
        quadrotor_over_ideal = report.ratio("quadrotor") / report.ratio("parallel")
        lines.append(f"ratio quadrotor/ideal = {quadrotor_over_ideal:.2f} (quadrotor env step / ideal env step)")
    if "view" in report.timings:
        lines.append(f"ratio view/raw = {report.ratio('view'):.2f} (SlaveOnly view step with its scripted master "
                     "/ raw call)")
    if "baseline_episode" in report.timings:
        lines.append(f"baseline episode = {report.real_time_factor('baseline_episode'):,.0f}x real time "
                     f"({s.get('baseline_episode_seconds', BASELINE_EPISODE_SECONDS):g}-s episodes, both robots "
                     "scripted: policy.act + env.step)")
    return "\n".join(lines)
