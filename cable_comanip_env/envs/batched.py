"""The batched env: ``num_envs`` copies of the parallel env stepped together, arrays in and out.

:func:`batched_env` (``cable_comanip_env.batched_env``) builds a :class:`BatchedCableEnv`. It is
the parallel env of :class:`~cable_comanip_env.envs.parallel.CableComanipEnv` with a leading
``num_envs`` axis on everything:

* ``reset(seed=s)`` seeds copy ``i`` with ``s + i`` (or pass one seed per copy) and returns
  ``observations {agent: (N, obs_dim) float32}`` and ``infos {agent: {key: (N,) array}}``;
* ``step({agent: (N, 3) actions})`` returns ``observations``, ``rewards {agent: (N,) float64}``,
  ``terminations`` and ``truncations {agent: (N,) bool}`` and ``infos``;
* the infos are the single env's numeric infos (``info_format="numeric"``: ``termination_code``
  indexes ``cable_comanip_env.TERMINATION_REASONS``, one ``reward_term_<name>`` per term), one
  (N,) array per key.

**Autoreset: Gymnasium's ``SAME_STEP`` mode.** A copy whose episode ends (terminated or
truncated) is reset inside the same ``step`` call, from its own generator (as a single env's
``reset()`` without a seed): the step returns the new episode's first observation and reset
infos for that copy, and its reward and flags of the step that ended the old episode. The old
episode's last observation is in ``infos[agent]["final_obs"]`` (N, obs_dim), its last infos in
``infos[agent]["final_info"]`` ({key: (N,)}) and its last ``state()`` in
``infos[agent]["final_state"]`` (N, state_dim), valid where ``infos[agent]["_final_obs"]`` (N,) is
True (other rows are zeros). Copy ``i`` thus runs exactly the episodes of a single env reset with
seed ``s + i`` and then reset without a seed after each episode; a test checks it step by step.

**Backends.** Scenarios with ideal robots or quadrotors, a constant reference and no disturbance
beyond the sensors' (noise, delays, force bias: the paper's regulation and noise scenarios and
their overrides, with either ``robot_model``) run on ``mujoco.batch``: every copy's physics
substeps in one MuJoCo call on ``num_threads`` threads, and the task's observations, rewards,
terminations and infos as NumPy arrays (:mod:`cable_comanip_env.task.batched_task`; the read-outs
that need more than the state, the anchors, beam axis and cable forces, are computed from it with
MuJoCo's formulas, :mod:`cable_comanip_env.sim.batched_physics`); ``backend == "mujoco.batch"``.
Quadrotors step one MuJoCo call per physics substep, each after the compiled inner loop of every
copy (:mod:`cable_comanip_env.sim.batched_inner_loop`: the single env's Lee law on inputs computed
from the state, equal to the single env's to rounding, so the copies equal single envs to 1e-9
rather than to 1e-10). Each copy's sensor delay buffers and force bias live in the batch's
measurement model, copied from the template's after each reset. Other scenarios (transports; the
load's wrench, gusts and the actuation lag; randomisation) step one single env per copy with the
same interface and results; ``backend == "loop"`` and ``fallback_reason`` says why.

Resets (rare: once per episode and copy) run the single env's own reset code on a template env
and copy the resulting MuJoCo state (and its measurement model's episode state) into the copy's
row, so every start is the single env's.
"""

from __future__ import annotations

from contextlib import nullcontext
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import mujoco
import numpy as np
from gymnasium import spaces
from mujoco.batch import Batch
from numba import njit

from cable_comanip_env.core.config import DEFAULT_SCENARIO
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.client_options import check_choice, require_agent_keys
from cable_comanip_env.envs.episode_config import check_episode_config
from cable_comanip_env.envs.parallel import CableComanipEnv, check_seed, parse_initial_state
from cable_comanip_env.envs.shared_observations import OBSERVATION_FORMATS, pad_and_tag, shared_observation_space
from cable_comanip_env.envs.thread_safety import ThreadGuard, guarded
from cable_comanip_env.sim.batched_physics import BatchedPhysics, default_threads
from cable_comanip_env.sim.row_split import RowSplitter
from cable_comanip_env.task.batched_task import NON_FINITE_CODE, BatchedTask, unsupported_features
from cable_comanip_env.task.kernels import clip_finite_commands

#: The most copies one batched env accepts.
MAX_NUM_ENVS = 65_536
#: The most threads one batched env accepts.
MAX_THREADS = 1_024
#: The autoreset convention (Gymnasium's ``AutoresetMode`` value).
AUTORESET_MODE = "same_step"
#: Keys of the final observation and final infos of episodes that ended (Gymnasium's names).
FINAL_OBS, FINAL_INFO = "final_obs", "final_info"
#: Key of the final ``state()`` rows of episodes that ended (for centralized critics and learners).
FINAL_STATE = "final_state"


def batched_env(num_envs: int, scenario: Any = DEFAULT_SCENARIO, num_threads: Optional[int] = None,
                stagger_starts: bool = False, **overrides: Any) -> "BatchedCableEnv":
    """``num_envs`` copies of ``parallel_env(scenario, **overrides)`` stepped together.

    Args:
        num_envs: copies (1 to 65,536).
        scenario: a shipped scenario name, a YAML path or an ``EnvConfig``.
        num_threads: MuJoCo's threads for the batch (default: one per 4 copies, at most the CPUs
            this process may use).
        stagger_starts: after every ``reset()``, truncate copy ``i``'s first episode after
            :func:`staggered_lengths` steps, so that the copies' episodes are spread evenly over
            the episode's phases instead of all starting together (for learners whose rollouts
            are short windows of many copies; see :class:`BatchedCableEnv`).
        **overrides: config overrides as for ``parallel_env`` (``internal_force=0``), plus
            ``observation_format`` (``"local"`` or ``"shared"``) and ``max_cycles``.

    Raises:
        ValueError: bad counts, an unknown keyword or a bad override (``ConfigError``).
    """
    return BatchedCableEnv(num_envs, scenario, num_threads=num_threads, stagger_starts=stagger_starts, **overrides)


def staggered_lengths(num_envs: int, max_episode_steps: int) -> np.ndarray:
    """The first episodes' lengths under ``stagger_starts``: copy ``i`` (of ``N``) is truncated
    after ``ceil((i + 1) L / N)`` steps (``L = max_episode_steps``), so that from then on the copies'
    episodes are ``L / N`` steps apart; the last copy runs the full length. (N,) int64."""
    copies = np.arange(1, num_envs + 1, dtype=np.int64)
    return -(-copies * int(max_episode_steps) // num_envs)


class BatchedCableEnv:
    """``num_envs`` copies of the cable env, stepped together, with arrays in and out.

    See the module docstring for the API, the autoreset convention and the backends. Spaces are
    per copy (PettingZoo's): ``observation_space(agent)``, ``action_space(agent)``; the arrays add
    a leading ``num_envs`` axis. ``state()`` is (N, state_dim) for centralized critics.

    Attributes:
        num_envs: copies. num_threads: MuJoCo's threads (the ``mujoco.batch`` backend).
        model: the ``MjModel`` every copy simulates. frame_skip: physics substeps per step.
        dt: the control period [s]. max_episode_steps: steps until truncation.
        config: the scenario. backend: ``"mujoco.batch"`` or ``"loop"``; fallback_reason: why a
            loop (None on the batch backend). stagger_starts: whether each ``reset()`` truncates the
            copies' first episodes early (:func:`staggered_lengths`), spreading them over the
            episode's phases.
    """

    metadata: Dict[str, Any] = {"name": "cable_comanip_batched_v0", "autoreset_mode": AUTORESET_MODE}
    #: The batched env does not render (render one copy with a single env of the same seed).
    render_mode = None

    def __init__(self, num_envs: int, scenario: Any = DEFAULT_SCENARIO, num_threads: Optional[int] = None,
                 observation_format: str = "local", max_cycles: Optional[int] = None,
                 stagger_starts: bool = False, **overrides: Any):
        self.num_envs = _count("num_envs", num_envs, MAX_NUM_ENVS)
        if not isinstance(stagger_starts, (bool, np.bool_)):
            raise ValueError(f"stagger_starts={quote(stagger_starts)} must be True or False")
        self.stagger_starts = bool(stagger_starts)
        if num_threads is not None:
            num_threads = _count("num_threads", num_threads, MAX_THREADS)
        self.observation_format = check_choice("observation_format", observation_format, OBSERVATION_FORMATS)
        # The template: the single env whose reset code starts every episode of every copy.
        self._template = CableComanipEnv(scenario, info_format="numeric", max_cycles=max_cycles, **overrides)
        template = self._template
        self.config: EnvConfig = template.config
        self.possible_agents: List[str] = list(template.possible_agents)
        self._agent_set = frozenset(self.possible_agents)
        self.agents: List[str] = []
        self.frame_skip, self.dt = template.frame_skip, template.dt
        self.max_episode_steps = template.max_episode_steps
        self.model: mujoco.MjModel = template.model
        self.state_space, self.state_layout = template.state_space, template.state_layout
        self.action_spaces = dict(template.action_spaces)
        self._local_spaces = dict(template.observation_spaces)
        self._shared_size: Optional[int] = None
        if observation_format == "shared":
            shared = shared_observation_space(self._local_spaces, self.possible_agents)
            self._shared_size = max(s.shape[0] for s in self._local_spaces.values())
            self.observation_spaces = {a: shared for a in self.possible_agents}
        else:
            self.observation_spaces = dict(self._local_spaces)
        missing = unsupported_features(template.task)
        self.fallback_reason: Optional[str] = None
        self._physics: Optional[BatchedPhysics] = None
        self._task: Optional[BatchedTask] = None
        self._envs: List[CableComanipEnv] = []
        if missing:
            self.backend = "loop"
            self.fallback_reason = f"the scenario uses {', '.join(missing)}"
            self.num_threads = 1
            self._envs = [CableComanipEnv(self.config, info_format="numeric", task_class=template.task_class)
                          for _ in range(self.num_envs)]
        else:
            self.backend = "mujoco.batch"
            self.num_threads = num_threads or default_threads(self.num_envs)
            self._physics = BatchedPhysics(template.physics, self.num_envs, self.num_threads)
            self._task = BatchedTask(template.task, self.num_envs)
        #: The read-outs and kernels after each batch step, on the batch's threads (1 or 2).
        self._rows = RowSplitter(self.num_threads)
        n = self.num_envs
        self._rngs: List[np.random.Generator] = [np.random.default_rng() for _ in range(n)]
        self._steps = np.zeros(n, np.int64)
        #: Each copy's step count at which its running episode is truncated (``max_episode_steps``,
        #: or the first episode's :func:`staggered_lengths` under ``stagger_starts``).
        self._limits = np.full(n, self.max_episode_steps, np.int64)
        self._observations: List[np.ndarray] = []
        self._infos: List[Dict[str, np.ndarray]] = []
        #: The last step's clipped actions (N, R, 3), NaN rows after a reset (``action_rate``).
        self._previous = np.full((n, len(self.possible_agents), 3), np.nan)
        self._no_hold = np.zeros(n, np.bool_)  # episode_flags' `held` when no copy is held
        self._closed = False
        self._guard = ThreadGuard(type(self).__name__)  # one thread at a time in step/reset
        #: The config the copies' next episodes start with (:meth:`set_episode_config`).
        self.episode_config: EnvConfig = self.config

    # ------------------------------------------------------------------ API
    def observation_space(self, agent: str) -> spaces.Box:
        """One copy's observation space of `agent`."""
        return self.observation_spaces[self._known(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """One copy's action space of `agent`."""
        return self.action_spaces[self._known(agent)]

    def observation_layout(self, agent: str) -> Dict[str, slice]:
        """Name -> slice of the agent's observation vector (as the parallel env's)."""
        layout = dict(self._template.task.layouts[self._known(agent)])
        if self._shared_size is not None:
            layout["agent_id"] = slice(self._shared_size, self._shared_size + len(self.possible_agents))
        return layout

    @property
    def batch(self) -> Optional[Batch]:
        """The ``mujoco.batch.Batch`` of the copies (None on the loop backend). Its state rows are
        the copies' states: writing them changes the episodes (at your own risk)."""
        return None if self._physics is None else self._physics.batch

    @guarded
    def reset(self, seed: Any = None, options: Optional[dict] = None):
        """Start an episode in every copy.

        Args:
            seed: None (each copy's generator continues; fresh entropy before the first seed), an
                int ``s`` (copy ``i`` gets ``s + i``) or one non-negative int per copy.
            options: as the parallel env's (``{"initial_state": {...}}``), applied to every copy.

        Raises:
            ValueError: a bad seed or options; nothing changes then.
            RuntimeError: a closed env, or another thread is inside this env's step or reset (one
                thread at a time: :mod:`~cable_comanip_env.envs.thread_safety`).
        """
        if self._closed:
            raise RuntimeError("reset() on a closed BatchedCableEnv; build a new one")
        seeds = self._seeds(seed)
        parse_initial_state(options, self.possible_agents)  # refuses bad options before anything changes
        rngs = list(self._rngs) if seeds is None else [np.random.default_rng(s) for s in seeds]
        saved = [rng.bit_generator.state for rng in rngs]
        try:
            starts = [self._start_copy(i, rngs[i], options) for i in range(self.num_envs)]
        except Exception:
            for rng, state in zip(rngs, saved):
                rng.bit_generator.state = state
            raise
        self._rngs = rngs
        self._steps[:] = 0
        self._limits[:] = (staggered_lengths(self.num_envs, self.max_episode_steps) if self.stagger_starts
                           else self.max_episode_steps)
        self._previous[:] = np.nan
        self._observations = [np.stack([start[0][a] for start in starts]) for a in self.possible_agents]
        self._infos = [{key: np.array([start[1][a][key] for start in starts]) for key in starts[0][1][a]}
                       for a in self.possible_agents]
        self._commit_starts(range(self.num_envs), starts)
        self.agents = list(self.possible_agents)
        infos = {a: {k: v.copy() for k, v in info.items()} for a, info in zip(self.possible_agents, self._infos)}
        return self._per_agent(self._observations), infos

    @guarded
    def step(self, actions: Mapping[str, Any], hold: Optional[np.ndarray] = None):
        """Advance every copy one control period; finished copies reset (``SAME_STEP``).

        Args:
            actions: ``{agent: (N, 3)}`` normalised accelerations (clipped to [-1, 1]).
            hold: optional (N,) bool: copies that do not advance this step (their actions are
                ignored; state, generator and episode stay as they were; they report their current
                observations and infos, reward 0, neither terminated nor truncated). The vector
                views' ``NEXT_STEP`` autoreset holds the copies that have just been reset.

        Raises:
            ValueError: a missing or unknown agent, a wrong shape, non-real or non-finite values,
                a `hold` that is not (N,) bool; nothing changes then.
            RuntimeError: before the first :meth:`reset`, or another thread is inside this env's
                step or reset.
        """
        if not self.agents:
            raise RuntimeError("step() before reset(); call reset() first")
        commands = self._parse_actions(actions)
        held = self._held(hold)
        if held is None:
            if self._physics is not None:
                observations, rewards, codes, infos = self._step_batch(commands)
            else:
                observations, rewards, codes, infos = self._step_loop(commands)
        else:
            observations, rewards, codes, infos = self._step_holding(commands, held)
        n = self.num_envs
        terminated, truncated = np.empty(n, np.bool_), np.empty(n, np.bool_)
        ended = episode_flags(codes, self._no_hold if held is None else held, self._steps, self._limits,
                              terminated, truncated)
        self._observations, self._infos = observations, infos
        final: Optional[Tuple[List[np.ndarray], List[Dict[str, np.ndarray]], np.ndarray]] = None
        if ended:
            done = terminated | truncated
            final = self._autoreset(np.flatnonzero(done))
        out_infos = []
        for k, info in enumerate(self._infos):
            out: Dict[str, Any] = dict(info)  # new arrays at every step; the env never writes into them later
            if final is not None:
                out[FINAL_OBS] = self._format(final[0][k], self.possible_agents[k])
                out["_" + FINAL_OBS] = done.copy()
                out[FINAL_INFO] = final[1][k]
                out["_" + FINAL_INFO] = done.copy()
                out[FINAL_STATE] = final[2]
            out_infos.append(out)
        agents = self.possible_agents
        return (self._per_agent(self._observations), {a: r for a, r in zip(agents, rewards)},
                {a: terminated.copy() for a in agents}, {a: truncated.copy() for a in agents},
                {a: info for a, info in zip(agents, out_infos)})

    def set_episode_config(self, config: EnvConfig) -> None:
        """Every copy's episodes from its next reset (or autoreset) on run with `config` (a
        training curriculum's stage); the running episodes are untouched.

        As the parallel env's ``set_episode_config``: `config` may differ from :attr:`config` only
        in ``task.initial_state`` and ``task.internal_force``. On the ``mujoco.batch`` backend the
        copies step one task, so there only the start distribution may change.

        Raises:
            ValueError: another field differs, or ``internal_force`` on the ``mujoco.batch``
                backend; nothing changes then.
        """
        config = check_episode_config(self.config, config)
        if self._physics is not None and config.task.internal_force != self.config.task.internal_force:
            raise ValueError("on the mujoco.batch backend every copy steps one task: only task.initial_state may "
                             "change between episodes, not task.internal_force (the loop backend allows it)")
        for env in self._envs or [self._template]:  # the template starts every copy's episodes
            env.set_episode_config(config)
        self.episode_config = config

    def state(self) -> np.ndarray:
        """Every copy's full state, (N, state_dim) float32 (layout ``state_layout``)."""
        if self._physics is None:
            return np.stack([env.state() for env in self._envs])
        s = self._physics.readouts()
        n = self.num_envs
        target = self._template.task._target_state
        state = np.concatenate([
            s.robot_positions.reshape(n, -1), s.robot_velocities.reshape(n, -1), s.cable_forces.reshape(n, -1),
            s.load_position, s.load_quaternion, s.load_velocity, s.load_angular_velocity,
            np.broadcast_to(target, (n, target.size))], axis=1).astype(np.float32)
        if not np.isfinite(state).all():
            state = np.clip(np.nan_to_num(state, nan=0.0), self.state_space.low, self.state_space.high)
        return state

    def close(self) -> None:
        """Release the copies; the env cannot step afterwards (a closed env refuses reset and step)."""
        self.agents = []
        self._closed = True
        for env in self._envs:
            env.close()
        self._template.close()
        self._rows.close()

    def __repr__(self) -> str:
        return (f"BatchedCableEnv(num_envs={self.num_envs}, backend={self.backend!r}, "
                f"num_threads={self.num_threads})")

    # ------------------------------------------------------------------ stepping
    def _step_batch(self, commands: np.ndarray):
        physics, task = self._physics, self._task
        assert physics is not None and task is not None
        physics.write_commands(commands.reshape(self.num_envs, -1))
        failed = physics.step(self.frame_skip)
        time = (self._steps + 1) * self.dt
        # NumPy code after the kernels (sensor models, extra terms) may meet a diverged copy's NaN, whose
        # numbers are replaced below; the compiled code alone has NumPy's semantics and warns of nothing.
        quiet = np.errstate(all="ignore") if task.sensors.active or task.task.has_extras else nullcontext()
        with quiet:
            numbers, diverged, count = task.step_physics(physics, commands, self._previous, time, failed,
                                                         self._rngs, self._rows)
        observations, rewards, infos = task.outputs(numbers, time, physics.thrusts())
        codes = infos[0]["termination_code"]  # numbers.codes, computed once by outputs
        self._previous = commands  # a new array at every step (_parse_actions), written by nothing else
        if count:
            codes = np.where(diverged, NON_FINITE_CODE, codes)
            for k in range(len(self.possible_agents)):
                observations[k][diverged] = self._observations[k][diverged]
                rewards[k] = np.where(diverged, 0.0, rewards[k])
                info, last = infos[k], self._infos[k]
                for key in info:
                    if key.startswith("reward_term_"):
                        info[key] = np.where(diverged, 0.0, info[key])
                    elif key not in ("time", "termination_code", "is_success"):
                        info[key] = np.where(diverged, last[key], info[key])
                info["is_success"] = info["is_success"] & ~diverged
                info["termination_code"] = codes
        return observations, rewards, codes, infos

    def _held(self, hold: Any) -> Optional[np.ndarray]:
        """The copies `hold` keeps where they are, (N,) bool, or None for none."""
        if hold is None:
            return None
        array = np.asarray(hold)
        if array.dtype != np.bool_ or array.shape != (self.num_envs,):
            raise ValueError(f"hold must be a ({self.num_envs},) bool array, got {quote(hold)}")
        return array.copy() if array.any() else None

    def _step_holding(self, commands: np.ndarray, held: np.ndarray):
        """A step in which the copies `held` do not advance (see :meth:`step`'s ``hold``).

        On the loop backend their single envs are not stepped. On the ``mujoco.batch`` backend
        the one batch call steps every row, so the held rows' integration states (and the
        quadrotors' inner-loop references), sensor buffers, generators and last actions are
        restored afterwards.
        """
        rows = np.flatnonzero(held)
        before_obs = [obs[rows].copy() for obs in self._observations]
        before_infos = [{key: value[rows].copy() for key, value in info.items()} for info in self._infos]
        if self._physics is not None and self._task is not None:
            physics, sensors = self._physics, self._task.sensors
            saved, measured = physics.save(rows.tolist()), sensors.save(rows.tolist())
            generators = [self._rngs[int(i)].bit_generator.state for i in rows]
            previous = self._previous[rows].copy()
            observations, rewards, codes, infos = self._step_batch(commands)
            physics.restore(rows.tolist(), saved)
            sensors.load(rows.tolist(), measured)
            for i, state in zip(rows, generators):
                self._rngs[int(i)].bit_generator.state = state
            self._previous[rows] = previous
        else:
            observations, rewards, codes, infos = self._step_loop(commands, held)
        codes = codes.copy()
        codes[rows] = 0
        for k in range(len(self.possible_agents)):
            observations[k][rows] = before_obs[k]
            rewards[k][rows] = 0.0
            for key, value in before_infos[k].items():
                infos[k][key][rows] = value
        return observations, rewards, codes, infos

    def _step_loop(self, commands: np.ndarray, held: Optional[np.ndarray] = None):
        agents = self.possible_agents
        n, k = self.num_envs, len(agents)
        observations = [np.empty_like(obs) for obs in self._observations]
        rewards = [np.empty(n) for _ in agents]
        codes = np.zeros(n, np.int64)
        infos = [{key: np.empty_like(value) for key, value in info.items()} for info in self._infos]
        for i, env in enumerate(self._envs):
            if held is not None and held[i]:
                continue  # _step_holding fills the row
            obs, reward, _, _, info = env.step({a: commands[i, j] for j, a in enumerate(agents)})
            for j in range(k):
                a = agents[j]
                observations[j][i] = obs[a]
                rewards[j][i] = reward[a]
                for key, value in info[a].items():
                    infos[j][key][i] = value
            codes[i] = info[agents[0]]["termination_code"]
        return observations, rewards, codes, infos

    # ------------------------------------------------------------------ resets
    def _start_copy(self, i: int, rng: np.random.Generator, options: Optional[dict]):
        """Copy i's episode start by the single env's reset code: ``(observations, infos, state,
        sensors)`` (infos numeric; state: the MuJoCo integration state, sensors: the measurement
        model's episode state (bias, delay buffers), both None for the loop backend)."""
        env = self._envs[i] if self._envs else self._template
        env._rng = rng  # the copy's generator continues, as a single env's reset() without a seed
        observations, infos = env.reset(options=options)
        if self._physics is None:
            return observations, infos, None, None
        return (observations, infos, self._physics.state_of(self._template.data),
                self._template.task.sensors.save([0]))

    def _commit_starts(self, rows: Sequence[int], starts: Sequence[tuple]) -> None:
        if self._physics is not None:
            assert self._task is not None
            self._physics.load_states(rows, np.stack([start[2] for start in starts]))
            for row, start in zip(rows, starts):
                self._task.sensors.load([row], start[3])

    def _autoreset(self, rows: np.ndarray):
        """Reset the finished copies `rows`; return the final observations and infos (per agent,
        (N, ...) arrays, zeros outside `rows`) and the final states (N, state_dim)."""
        final_state = np.zeros((self.num_envs,) + self.state_space.shape, np.float32)
        final_state[rows] = self.state()[rows]
        # np.zeros, not zeros_like: some sixty arrays, and zeros_like costs ten times as much each
        final_obs = [np.zeros(obs.shape, obs.dtype) for obs in self._observations]
        final_info = [{key: np.zeros(value.shape, value.dtype) for key, value in info.items()} for info in self._infos]
        for k in range(len(self.possible_agents)):
            final_obs[k][rows] = self._observations[k][rows]
            for key, value in self._infos[k].items():
                final_info[k][key][rows] = value[rows]
        starts = [self._start_copy(int(i), self._rngs[int(i)], None) for i in rows]
        observations = [obs.copy() for obs in self._observations]
        infos = [{key: value.copy() for key, value in info.items()} for info in self._infos]
        for start, i in zip(starts, rows):
            for k, a in enumerate(self.possible_agents):
                observations[k][i] = start[0][a]
                for key, value in start[1][a].items():
                    infos[k][key][i] = value
        self._observations, self._infos = observations, infos
        self._commit_starts([int(i) for i in rows], starts)
        self._steps[rows] = 0
        self._limits[rows] = self.max_episode_steps
        self._previous[rows] = np.nan
        return final_obs, final_info, final_state

    # ------------------------------------------------------------------ parsing and formats
    def _parse_actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        """(N, R, 3) float64 clipped commands, or ValueError naming the agent."""
        agents = self.possible_agents
        if type(actions) is not dict or actions.keys() != self._agent_set:
            # Slow path, as the parallel env's: any mapping with exactly the agents is fine; else say what is wrong.
            require_agent_keys(actions, agents, f"({self.num_envs}, 3)")
        commands = np.empty((self.num_envs, len(agents), 3))
        for j, agent in enumerate(agents):
            value = actions[agent]
            if type(value) is not np.ndarray:
                try:
                    value = np.asarray(value)
                except (TypeError, ValueError, OverflowError):
                    raise ValueError(f"actions of {agent!r} are not numeric: {quote(actions[agent])}") from None
            if value.dtype.kind not in "fiu":
                raise ValueError(f"actions of {agent!r} must be real numbers, got dtype {value.dtype}")
            if value.shape != (self.num_envs, 3):
                raise ValueError(f"actions of {agent!r} have shape {value.shape}; expected ({self.num_envs}, 3)")
            commands[:, j] = value
        # The single env clips a float32 action after widening it to float64, as here.
        if not clip_finite_commands(commands):  # one pass over every agent's; the message names the first bad one
            for j, agent in enumerate(agents):
                bad = np.flatnonzero(~np.isfinite(commands[:, j]).all(axis=1))
                if bad.size:
                    raise ValueError(f"actions of {agent!r} are not finite in copies {bad[:5].tolist()}")
        return commands

    def _format(self, observations: np.ndarray, agent: str) -> np.ndarray:
        """An agent's (N, d) observations in the env's ``observation_format``."""
        if self._shared_size is None:
            return observations.copy()
        agents = self.possible_agents
        return pad_and_tag(observations, agents.index(agent), self._shared_size)

    def _per_agent(self, observations: List[np.ndarray]) -> Dict[str, np.ndarray]:
        return {a: self._format(obs, a) for a, obs in zip(self.possible_agents, observations)}

    def _known(self, agent: str) -> str:
        if not isinstance(agent, str) or agent not in self.action_spaces:
            raise ValueError(f"unknown agent {quote(agent)}; expected one of {self.possible_agents}")
        return agent

    def _seeds(self, seed: Any) -> Optional[List[int]]:
        """Each copy's reset seed (None: their generators continue), or ValueError."""
        if seed is None:
            return None
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed must be None, a non-negative int or {self.num_envs} non-negative ints; "
                                 f"got {len(seed)} seeds")
            return [check_seed(s) for s in seed]
        return [check_seed(seed) + i for i in range(self.num_envs)]


@njit(cache=True, nogil=True)
def episode_flags(codes, held, steps, limits, terminated, truncated):
    """After a step: each copy's step count advanced unless `held` (N,) bool, and into
    `terminated` (N,) bool a nonzero termination code `codes` (N,) int64, into `truncated` (N,)
    bool a step count that reached its limit (`steps`, `limits` (N,) int64) in an episode that did
    not terminate. Returns how many episodes ended. One compiled pass (the NumPy version was
    seven array operations, 5 µs of a 64-copy step)."""
    ended = 0
    for c in range(codes.shape[0]):
        if not held[c]:
            steps[c] += 1
        stop = codes[c] != 0
        cut = not stop and steps[c] >= limits[c]
        terminated[c] = stop
        truncated[c] = cut
        ended += stop or cut
    return ended


def _count(name: str, value: Any, limit: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}={quote(value)} must be a whole number")
    if not 1 <= value <= limit:
        raise ValueError(f"{name}={int(value)} must lie in [1, {limit}]")
    return int(value)
