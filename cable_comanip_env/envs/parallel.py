"""The PettingZoo parallel environment. Its class docstring is the env card."""

from __future__ import annotations

import math
import warnings
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Type

import mujoco
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from cable_comanip_env.core import frames, statics
from cable_comanip_env.core.config import DEFAULT_SCENARIO
from cable_comanip_env.core.params import EnvConfig, SystemModel
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.client_options import check_choice, load_env_config, require_agent_keys
from cable_comanip_env.envs.episode_config import check_episode_config, check_internal_force_draws, draw_internal_force
from cable_comanip_env.envs.numeric_infos import INFO_FORMATS, NumericInfos
from cable_comanip_env.envs.rendering import (DEFAULT_HEIGHT, DEFAULT_WIDTH, RENDER_MODES, EnvRenderer,
                                              available_render_modes, validate_render_options)
from cable_comanip_env.envs.shared_observations import OBSERVATION_FORMATS, SharedObservations
from cable_comanip_env.envs.thread_safety import ThreadGuard, guarded
from cable_comanip_env.sim.physics import CablePhysics
from cable_comanip_env.sim.readouts import readout_columns
from cable_comanip_env.sim.robots import make_robot_model
from cable_comanip_env.sim.robots.point_mass import PointMassRobot
from cable_comanip_env.task.cable_task import CableTask
from cable_comanip_env.task.kernels import clip_finite_commands


class CableComanipEnv(ParallelEnv):
    """Communication-less cooperative aerial manipulation of a beam hung from two cables.

    ## Description
    Two aerial robots, a ``master`` and a ``slave``, carry a rigid beam (the load) hung from
    two elastic cables (Tognon et al., RA-L 2018). Each robot knows only its own position and
    velocity, the force its own cable pulls with, and a command it received before the
    mission. The robots are ideal position-controlled vehicles (double integrators, eq. 2;
    :mod:`cable_comanip_env.sim.robots`); the cables are massless unilateral springs (eq. 1);
    the load is a rigid body with angular damping B_L. Physics is MuJoCo
    (:mod:`cable_comanip_env.sim.scene`); every physics substep of an env step runs inside one
    MuJoCo call, with no Python per substep.

    ## Agents
    ``possible_agents = ["master", "slave"]``; with ``num_robots=N`` (2-16) ``["master",
    "slave_1", ..., "slave_{N-1}"]``, under the paper's beam (``load.shape="beam"``), a plate
    (``"plate"``, N >= 3, full attitude) or a point mass (``"point"``, no attitude terms). All act
    at every step and the episode ends for all at once. Every slave has the slave's observation
    layout, so a policy's input size does not depend on N (docs/n_robots.md).

    ## Action Space
    Per agent ``Box(-1, 1, (3,), float32)``: the commanded acceleration u_Ri, world frame,
    divided by ``robots.<agent>.max_acceleration`` (default 10 m/s², which the admittance
    baseline never reaches in the shipped scenarios). Values outside [-1, 1] are clipped (per
    component); NaN or infinite values, non-real dtypes (strings, complex, bool, datetime,
    objects, structured arrays), a wrong shape, a missing or an unknown agent key raise
    ``ValueError`` naming the agent, and leave the env untouched.

    ## Observation Space
    Per agent a float32 vector of 3-blocks (layout: ``env.observation_layout(agent)``):

    | index | master | slave | meaning | unit |
    |---|---|---|---|---|
    | 0-2 | ``position`` | ``position`` | own position p_Ri, world | m |
    | 3-5 | ``velocity`` | ``velocity`` | own velocity, world | m/s |
    | 6-8 | ``cable_force`` | ``cable_force`` | own cable force f_i (on the load), world | N |
    | 9-11 | ``forcing_input`` | ``forcing_input`` | pi_Ai = K_Ai p̄_Ri + f̄_i | N |
    | 12-14 | ``expected_cable_force`` | ``expected_cable_force`` | f̄_i (Theorem 1) | N |
    | 15-17 | ``target_position`` | - | own equilibrium position p̄_Ri | m |

    The slave gets ``target_position`` only with ``task.slave_knows_target_position=True``.
    The load's state and the other robot never enter an agent's observation; they are in
    :meth:`state` (layout ``env.state_layout``) for centralized critics. Optional Gaussian
    measurement noise: ``task.observation_noise``.

    ## Rewards
    ``r = -sum(reward.<weight> * term)`` over the terms of :mod:`cable_comanip_env.task.rewards`.
    Team reward by default: ``-(1.0 e_p + 1.0 e_R + 0.01 effort)`` with e_p the load position
    error [m], e_R the angle between R_L e1 and R̄_L e1 [rad] (a plate's whole attitude error, 0 for
    a point load), effort the squared norm |a|²
    of an agent's clipped action, averaged over the agents (``reward.mode=individual``
    charges each agent its own). ``action_rate`` (|a_t - a_t-1|²), ``tension_band`` (squared N
    outside ``reward.tension_band_limits``) and ``storage`` (V [J]) weigh 0 by default.
    ``infos[agent]["reward_terms"]`` holds the unweighted position error, attitude error and
    effort, plus every other term of nonzero weight.

    ## Starting State
    Load position = target ± 0.3 m per axis, pitch ± 0.3 rad, yaw ± 0.5 rad (uniform,
    ``task.initial_state``); robots at rest at the Theorem-1 equilibrium positions of that
    pose with the configured internal force (cables taut). ``reset(options={"initial_state":
    {...}})`` sets an exact start (see :meth:`reset`); a refused reset changes nothing, not
    even the generator.

    ## Episode End
    Termination (``infos[agent]["termination_reason"]``): ``non_finite_state`` (MuJoCo
    diverged; the observations and metrics are the last finite ones),
    ``robot_collision`` (centres closer than ``task.robot_clearance`` plus both radii),
    ``robot_hit_beam``, ``cable_broken`` (tension above ``cables.<agent>.breaking_tension``),
    ``load_left_workspace``, ``robot_left_workspace``, ``overspeed``. Truncation only at
    ``task.time_limit`` (default 40 s = 2000 steps); the env owns the episode length (the
    Gymnasium registrations add no ``TimeLimit`` of their own).

    ## Info
    At reset and every step, per agent: ``load_position_error`` [m], ``load_attitude_error``
    [rad], ``load_pitch_yaw_error`` [rad], ``reference_position_error`` [m] and
    ``reference_attitude_error`` [rad] (to the moving reference of a transport; the final errors
    otherwise), ``cable_tension`` [N, own], ``thrust`` [N, own: the collective
    thrust of a quadrotor's rotors as applied; for an ideal robot what one of its mass needs,
    |m_Ri (u_i + g e3) + f_i|], ``internal_force`` [N, eq. 5; for N robots the edge tension of the
    anchor polygon], ``storage`` [J, eq. 18, zero at the target], ``is_success`` (errors below
    ``task.success_*_tolerance``, default 0.02 m and 5°), ``time`` [s], ``reward_terms``,
    ``termination_reason`` (None unless terminated).

    ## Arguments
    ``parallel_env(scenario="paper_regulation", render_mode=None, **overrides)``: a shipped
    scenario name or a YAML path, and overrides of any config field (``internal_force=0``,
    ``time_limit=10.0``, ``cables__slave__stiffness=25.0``, ``load={"mass": 1.0}``). Beyond the
    plant and the task: ``robot_model="quadrotor"`` (rigid quadrotors with a geometric inner loop),
    ``controller={...}`` (the controller's model of the system, for model errors),
    ``transport_duration`` with ``start_position``/``start_rpy`` (a transport along a quintic),
    ``disturbances={...}`` (wrench on the load, gusts, sensor bias and delays, actuation lag) and
    ``randomization={...}`` (the plant, and with ``internal_force_range`` the task's t_L, drawn per
    episode); see docs/references.md and
    docs/disturbances.md. Rendering: ``render_mode="rgb_array"`` (frames; headless with
    ``MUJOCO_GL=egl``) or ``"human"`` (MuJoCo's viewer; accepted anywhere, but listed in the
    instance's ``metadata["render_modes"]`` only where a display can open it, and without one its
    ``render()`` raises a ``RuntimeError`` saying so), ``render_width``/``render_height`` [pixels],
    ``camera`` (``track``, the default, follows the system; ``side``, ``top``, ``overview``); see
    docs/rendering.md.

    For MARL clients, ``parallel_env(scenario, render_mode=None, info_format="readable",
    observation_format="local", max_cycles=None, **overrides)``: ``info_format="numeric"`` gives
    infos of numbers and arrays only, with fixed keys (``termination_code`` indexes
    ``cable_comanip_env.TERMINATION_REASONS``, 0 = ``"none"``; one ``reward_term_<name>`` per
    term; :mod:`cable_comanip_env.envs.numeric_infos`); ``observation_format="shared"`` gives both
    agents one observation space: the local observation zero-padded to the largest agent's size,
    then a one-hot role (:mod:`cable_comanip_env.envs.shared_observations`); ``max_cycles=N``
    (PettingZoo's name) sets ``time_limit = N * control_period``, refused together with ``time_limit``.

    A new task: ``task_class=MyTask``, a subclass of :class:`~cable_comanip_env.task.cable_task.CableTask`
    with its own reward terms (``extra_terms``) and termination reasons (``extra_terminations``),
    or its own start distribution (``draw_initial_state``); see that class.

    Threads: an env is not thread-safe (MuJoCo writes its one ``MjData`` from C). A thread calling
    ``step``, ``reset`` or ``render`` while another thread is inside one of them gets a
    ``RuntimeError`` at once (never a wait, never a crash); use one env per thread, or one batched
    env (``cable_comanip_env.batched_env(n)``, guarded alike) stepped from one thread
    (:mod:`cable_comanip_env.envs.thread_safety`).

    ## Version History
    * v0: initial release (ideal double-integrator robots).
    * v0, package 0.2.0: the same default dynamics, spaces and reward (golden trajectories replayed
      to 1e-9); added quadrotor robots, the controller's model, transports, disturbances, the
      ``thrust`` and ``reference_*`` infos, rendering and the clients' formats (all opt-in).
    * v0, package 0.3.0: the same dynamics, spaces, rewards and infos (every golden trajectory
      replayed to 1e-9); the task's numbers are one compiled implementation for the single and the
      batched env, the quadrotor's inner loop one compiled function, a task is a class the env
      takes (``task_class``); the package has no C extensions (the C step kernel, its
      scripted-partner binding and the C inner loop are gone).
    """

    #: ``render_modes``: the class's every mode it accepts; an instance's only those that can work
    #: where it is built (``"human"`` only with a display;
    #: :func:`~cable_comanip_env.envs.rendering.available_render_modes`).
    metadata: Dict[str, Any] = {"name": "cable_comanip_v0", "render_modes": list(RENDER_MODES),
                                "render_fps": 50, "is_parallelizable": True}

    def __init__(self, scenario: Any = DEFAULT_SCENARIO, render_mode: Optional[str] = None,
                 info_format: str = "readable", observation_format: str = "local", max_cycles: Optional[int] = None,
                 render_width: int = DEFAULT_WIDTH, render_height: int = DEFAULT_HEIGHT, camera: Optional[str] = None,
                 task_class: Type[CableTask] = CableTask, **overrides: Any):
        if render_mode is not None and render_mode not in RENDER_MODES:  # "human" too, even without a display
            raise ValueError(f"render_mode={quote(render_mode)}; expected None or one of {list(RENDER_MODES)}")
        #: Frame size [pixels] and camera (``track``, ``side``, ``top`` or ``overview``) of render().
        self.render_width, self.render_height = render_width, render_height
        self.camera = camera if render_mode is None else validate_render_options(
            render_mode, render_width, render_height, camera)
        self.info_format = check_choice("info_format", info_format, INFO_FORMATS)
        self.observation_format = check_choice("observation_format", observation_format, OBSERVATION_FORMATS)
        self.config: EnvConfig = load_env_config(scenario, max_cycles, overrides)
        self.render_mode = render_mode
        task = self.config.task
        self.possible_agents = list(self.config.agents)
        self._agent_set = frozenset(self.possible_agents)
        self.agents: List[str] = []
        if not (isinstance(task_class, type) and issubclass(task_class, CableTask)):
            raise ValueError(f"task_class={quote(task_class)} must be CableTask or a subclass of it")
        #: The task's class (``task_class``): CableTask, or a subclass with its own terms and reasons.
        self.task_class = task_class
        self.task = task_class(self.config)
        #: The simulation (:class:`~cable_comanip_env.sim.physics.CablePhysics`).
        self.physics = CablePhysics(self.config, make_robot_model(self.config.robot_model.value))
        self._forces_columns = readout_columns(len(self.possible_agents))["cable_forces"]
        self._ideal_thrust = isinstance(self.physics.robot_model, PointMassRobot)
        self.frame_skip = task.frame_skip
        self.dt = task.control_period
        self.max_episode_steps = task.max_episode_steps
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt)),
                         "render_modes": available_render_modes()}
        #: The Theorem-1 equilibrium of the target (p̄_L, R̄_L, t_L, f̄_i, p̄_Ri, pi_Ai).
        self.target = self.task.target
        self.observation_spaces = self.task.observation_spaces
        # The clients' formats convert what reset/step hand out; None (the defaults) costs one `if` a step.
        self._numeric_infos = (NumericInfos(self.task.reported_terms, self.task.termination_reasons)
                               if info_format == "numeric" else None)
        self._shared_observations: Optional[SharedObservations] = None
        if observation_format == "shared":
            self._shared_observations = SharedObservations(self.observation_spaces, self.possible_agents)
            self.observation_spaces = {a: self._shared_observations.space for a in self.possible_agents}
        self._client_formats = self._numeric_infos is not None or self._shared_observations is not None
        self.action_spaces = {a: spaces.Box(-1.0, 1.0, (3,), np.float32) for a in self.possible_agents}
        self.state_space = self.task.state_space
        self.state_layout = self.task.state_layout
        self._rng = np.random.default_rng()
        self._steps = 0
        self._observations: Dict[str, np.ndarray] = {}
        self._last_infos: Dict[str, dict] = {}
        self._renderer: Any = None
        #: The scenario the env was built with (``config`` is the current episode's).
        self.scenario_config: EnvConfig = self.config
        # (config, task) of the episodes from the next reset on (set_episode_config), or None.
        self._next_episode: Optional[Tuple[EnvConfig, CableTask]] = None
        # (config, task) each episode starts from: the scenario's or set_episode_config's, before the
        # episode's own draw of randomization.internal_force_range (draw_internal_force).
        self._episode_base: Tuple[EnvConfig, CableTask] = (self.config, self.task)
        check_internal_force_draws(self.config, task_class)
        self._previous: Optional[np.ndarray] = None  # the last step's clipped actions (action_rate)
        self._guard = ThreadGuard(type(self).__name__)  # one thread at a time in step/reset/render

    # ------------------------------------------------------------------ API
    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[self._known(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[self._known(agent)]

    def observation_layout(self, agent: str) -> Dict[str, slice]:
        """Name -> slice of the agent's observation vector (plus ``agent_id`` in the shared format)."""
        layout = dict(self.task.layouts[self._known(agent)])
        return layout if self._shared_observations is None else self._shared_observations.layout(layout)

    def set_episode_config(self, config: EnvConfig) -> None:
        """Run the episodes from the next reset on with `config` (a training curriculum's stage).

        The current episode is untouched. `config` may differ from :attr:`scenario_config` only in
        ``task.initial_state`` and ``task.internal_force``
        (:data:`~cable_comanip_env.envs.episode_config.EPISODE_FIELDS`); the spaces, the physics and
        the episode length stay. Passing :attr:`scenario_config` returns to the plain scenario.

        Raises:
            ValueError: another field differs, or the config's task cannot be built (a singular
                target equilibrium); nothing changes then.
        """
        config = check_episode_config(self.scenario_config, config)
        # The task is built now, so that a bad stage is refused here and a reset cannot fail on it.
        self._next_episode = (config, self.task_class(config))

    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo ``MjModel``."""
        return self.physics.model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo ``MjData``."""
        return self.physics.data

    @guarded
    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """Start an episode.

        Args:
            seed: seeds the env's one generator (initial-state draws and measurement noise).
            options: ``{"initial_state": {...}}`` for an exact start, with keys
                ``load_position`` (3,) [m], ``load_rpy`` (3,) [rad], optional
                ``robot_positions`` ``{agent: (3,)}`` for every agent [m] (default: the
                Theorem-1 equilibrium of that pose), ``robot_velocities`` (same form) [m/s],
                ``load_velocity`` (3,) [m/s], ``load_angular_velocity`` (3,) [rad/s, load frame].
                Positions must lie within 1e4 m of the origin, speeds below 1e3 m/s and
                1e3 rad/s, angles within 1e3 rad.

        Raises:
            ValueError: unknown option keys, wrong shapes, non-finite or out-of-range values, a
                seed that is not a non-negative integer, a singular start pose. A refused reset
                changes nothing (the state, the episode and the generator stay as they were).
            RuntimeError: another thread is inside this env's step, reset or render (see the card).
        """
        parsed = parse_initial_state(options, self.possible_agents)
        rng = self._rng if seed is None else np.random.default_rng(check_seed(seed))
        saved = rng.bit_generator.state
        previous = (self.config, self.task)
        try:
            # set_episode_config's (config, task) starts this episode; randomization.internal_force_range
            # then draws the episode's t_L (first in the draw order; nothing when unset).
            base = self._next_episode if self._next_episode is not None else self._episode_base
            episode = draw_internal_force(base, rng, self.task_class)
            if episode[1] is not self.task:
                self._use_task(*episode)
            initial = parsed if parsed is not None else self.task.draw_initial_state(rng)
            draw = self.task.draw_episode(rng)
            start = self._start_state(initial, draw.plant)
        except Exception:
            rng.bit_generator.state = saved
            if self.task is not previous[1]:
                self._use_task(*previous)
            raise
        self._rng = rng
        self._episode_base, self._next_episode = base, None
        self.task.begin_episode(draw, self.physics)
        self.physics.set_state(**start)
        self.agents = list(self.possible_agents)
        self._steps = 0
        self._previous = None
        # Clipped: an exact start given in options may lie beyond the termination limits.
        numbers = self.task.measure_physics(self.physics, None, None, self.task.commands(0.0), self._rng, reset=True)
        self._observations = self.task.observations_of(numbers)
        infos, _ = self.task.infos_of(numbers, 0.0, self._thrusts(numbers, None))
        self._last_infos = infos
        if self._client_formats:
            return self._client_view(self._observations, infos)
        return self._observations, infos

    @guarded
    def step(self, actions: Mapping[str, Any]):
        """Advance one control period with every agent's normalised acceleration command.

        Raises:
            ValueError: bad actions (see the card's Action Space); nothing changes.
            RuntimeError: the episode has ended (call :meth:`reset`), or another thread is inside this
                env's step, reset or render (see the card).
        """
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        flat, batch = self._parse_actions(actions)
        physics, task = self.physics, self.task
        task.before_step(flat, physics, self._rng, self._steps * self.dt)
        self._steps = steps = self._steps + 1
        time = steps * self.dt
        numbers = task.advance(physics, self.frame_skip, batch, self._previous, task.commands(time), self._rng)
        self._previous = batch
        row = numbers.values[0].tolist()
        # V depends on every state variable, so a non-finite V is a non-finite state.
        if not math.isfinite(row[4]) or physics.was_reset(time):
            result = self._end_diverged(time)
        else:
            self._observations = observations = task.observations_of(numbers)
            thrusts = None if self._ideal_thrust else self._thrusts(numbers, batch[0])
            infos, rewards = task.infos_of(numbers, time, thrusts, row)
            terminated = infos[self.possible_agents[0]]["termination_reason"] is not None
            self._last_infos = infos
            truncated = not terminated and steps >= self.max_episode_steps
            if terminated or truncated:
                self.agents = []
            agents = self.possible_agents
            result = (observations, rewards, dict.fromkeys(agents, terminated), dict.fromkeys(agents, truncated),
                      infos)
        if self._client_formats:
            observations, infos = self._client_view(result[0], result[4])
            return observations, result[1], result[2], result[3], infos
        return result

    def _thrusts(self, numbers, commands: Optional[np.ndarray]) -> Optional[List[float]]:
        """Each robot's thrust [N]: the robot model's own (the quadrotor's commanded thrust), or None
        for the ideal robots' (the task computed it). At a reset the commands are zero."""
        if self._ideal_thrust:
            return None
        forces = numbers.readouts[0, self._forces_columns].reshape(-1, 3)
        return self.physics.thrusts(np.zeros_like(forces) if commands is None else commands, forces)

    def state(self) -> np.ndarray:
        """The full state (layout ``state_layout``), float32, for centralized critics."""
        return self.task.state(self.physics)

    def render(self, *args: Any, **kwargs: Any):
        """An RGB frame (H, W, 3) uint8 (``render_mode="rgb_array"``), or a viewer update
        (``"human"``); None without a render mode. Positional and keyword arguments (some
        clients, e.g. RLlib, pass a mode) are accepted and ignored: the mode is the env's."""
        if self.render_mode is None:
            return None
        return self._render_frame(self.render_mode)

    @guarded
    def _render_frame(self, mode: str):
        if self._renderer is None:
            self._renderer = EnvRenderer(self.physics, mode, width=self.render_width,
                                         height=self.render_height, camera=self.camera, task=self.task)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    # ------------------------------------------------------------------ internals
    def _use_task(self, config: EnvConfig, task: CableTask) -> None:
        """Make `config` and its `task` the env's (between episodes; the spaces stay)."""
        self.config, self.task = config, task
        self.target = task.target
        if self._renderer is not None:  # it draws the target of the task it was built with
            self._renderer.close()
            self._renderer = None

    def _client_view(self, observations: Dict[str, np.ndarray], infos: Dict[str, dict]):
        """Observations and infos in the constructor's ``observation_format`` and ``info_format``."""
        if self._shared_observations is not None:
            observations = self._shared_observations(observations)
        if self._numeric_infos is not None:
            infos = self._numeric_infos(infos)
        return observations, infos

    def _known(self, agent: str) -> str:
        if not isinstance(agent, str) or agent not in self.task.layouts:
            raise ValueError(f"unknown agent {quote(agent)}; expected one of {self.possible_agents}")
        return agent

    def _parse_actions(self, actions: Mapping[str, Any]) -> Tuple[List[float], np.ndarray]:
        """The clipped commands: 3R floats robot-major, and the same as a new (1, R, 3) float64
        array; from any dtype, byte order or stride the env accepts (later changes to the caller's
        arrays change nothing).

        Raises ValueError (naming the agent) before anything changes.
        """
        agents = self.possible_agents
        if type(actions) is not dict or actions.keys() != self._agent_set:
            # Slow path: any mapping with exactly the agents is fine; say what is wrong otherwise.
            require_agent_keys(actions, agents, "(3,)")
        commands: List[float] = []
        for agent in agents:
            value = actions[agent]
            if type(value) is np.ndarray and value.shape == (3,) and value.dtype.kind == "f":
                commands += value.tolist()  # Python floats whatever the byte order and stride
            else:
                commands += _real_vector(f"action of {agent!r}", value).tolist()
        array = np.array(commands, dtype=np.float64).reshape(1, len(agents), 3)
        # The action law's clip, the batched env's and the reward rules' (MuJoCo would clamp ctrl to
        # [-1, 1] too; the reward sees the clamped command); NaN or +-inf is refused, naming the agent.
        if not clip_finite_commands(array):
            for j, agent in enumerate(agents):
                if not np.isfinite(array[0, j]).all():
                    raise ValueError(f"action of {agent!r} is not finite: {quote(actions[agent])}")
        return array.reshape(-1).tolist(), array

    def _end_diverged(self, time: float):
        """MuJoCo diverged: end the episode with the last finite observations and metrics (reward 0)."""
        agents = self.possible_agents
        infos = self.task.diverged_infos(self._last_infos, time)
        observations = {a: obs.copy() for a, obs in self._observations.items()}
        self.agents = []
        return (observations, {a: 0.0 for a in agents}, {a: True for a in agents}, {a: False for a in agents}, infos)

    def _start_state(self, initial: Mapping[str, Any], plant: SystemModel) -> Dict[str, Any]:
        """The physics state of a parsed start (robots default to the plant's equilibrium of the
        start pose, at rest: the cables taut)."""
        rotation = frames.rotation_from_rpy(initial["load_rpy"])
        robots = initial.get("robot_positions")
        if robots is None:
            robots = statics.equilibrium(self.config, initial["load_position"], rotation, model=plant,
                                         allow_downward=True).robot_positions
        return {"robot_positions": robots, "load_position": initial["load_position"],
                "load_quaternion": frames.quaternion_from_rpy(initial["load_rpy"]),
                "robot_velocities": initial.get("robot_velocities"), "load_velocity": initial.get("load_velocity"),
                "load_angular_velocity": initial.get("load_angular_velocity")}


# ---------------------------------------------------------------------- input parsing
#: initial_state key -> (largest magnitude accepted, unit): far beyond any workspace, but small
#: enough that every derived quantity (tensions, V, float32 observations) stays finite.
INITIAL_STATE_LIMITS = {"load_position": (1.0e4, "m"), "load_rpy": (1.0e3, "rad"),
                        "robot_positions": (1.0e4, "m"), "robot_velocities": (1.0e3, "m/s"),
                        "load_velocity": (1.0e3, "m/s"), "load_angular_velocity": (1.0e3, "rad/s")}


def check_seed(seed: Any) -> int:
    """A reset seed as an int, or ValueError: a non-negative integer (not a bool)."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed={quote(seed)} must be a non-negative integer or None")
    return int(seed)


def _real_vector(what: str, value: Any) -> np.ndarray:
    """A (3,) float64 array of real numbers, or ValueError naming `what`."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{what} is not numeric: {quote(value)}") from None
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{what} must be 3 real numbers (int or float), got {quote(value)} "
                         f"(dtype {array.dtype})")
    if array.shape != (3,):
        raise ValueError(f"{what} has shape {array.shape}; expected (3,)")
    return array.astype(np.float64)


def parse_initial_state(options: Optional[Mapping[str, Any]], agents: Sequence[str]) -> Optional[Dict[str, Any]]:
    """Validate ``reset(options=...)``; the parsed start, or None for a drawn one.

    Raises:
        ValueError: see :meth:`CableComanipEnv.reset`.
    """
    if options is None:
        return None
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict, got {type(options).__name__}")
    unknown = set(options) - {"initial_state"}
    if unknown:
        # Warn rather than raise: PettingZoo's own API test resets with an arbitrary option.
        warnings.warn(f"reset ignores unknown option(s) {sorted(quote(k) for k in unknown)}; "
                      "the env understands 'initial_state'", stacklevel=3)
    initial = options.get("initial_state")
    if initial is None:
        return None
    if not isinstance(initial, Mapping):
        raise ValueError("options['initial_state'] must be a dict")
    unknown = set(initial) - set(INITIAL_STATE_LIMITS)
    if unknown:
        raise ValueError(f"unknown initial_state key(s) {sorted(quote(k) for k in unknown)}; "
                         f"expected {sorted(INITIAL_STATE_LIMITS)}")
    for required in ("load_position", "load_rpy"):
        if required not in initial:
            raise ValueError(f"initial_state needs {required!r}")

    def vector(name: str, key: str, value: Any) -> np.ndarray:
        limit, unit = INITIAL_STATE_LIMITS[key]
        array = _real_vector(f"initial_state[{name!r}]", value)
        if not np.isfinite(array).all():
            raise ValueError(f"initial_state[{name!r}]={quote(value)} must be 3 finite numbers")
        if np.abs(array).max() > limit:
            raise ValueError(f"initial_state[{name!r}]={quote(value)} must lie within +-{limit:g} {unit}")
        return array

    def per_agent(key: str, value: Any) -> np.ndarray:
        if not isinstance(value, Mapping) or set(value) != set(agents):
            raise ValueError(f"initial_state[{key!r}] must be a dict with keys {list(agents)}")
        return np.stack([vector(f"{key}.{a}", key, value[a]) for a in agents])

    parsed: Dict[str, Any] = {key: vector(key, key, initial[key]) for key in ("load_position", "load_rpy")}
    for key in ("load_velocity", "load_angular_velocity"):
        if initial.get(key) is not None:
            parsed[key] = vector(key, key, initial[key])
    for key in ("robot_positions", "robot_velocities"):
        if initial.get(key) is not None:
            parsed[key] = per_agent(key, initial[key])
    return parsed
