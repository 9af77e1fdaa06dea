"""The PettingZoo parallel environment. Its class docstring is the env card."""

from __future__ import annotations

import math
import warnings
from typing import Any, Dict, Mapping, Optional

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from cable_comanip_env.core import frames, statics
from cable_comanip_env.core.config import DEFAULT_SCENARIO, load_config
from cable_comanip_env.task.observations import observation_layout, observation_space, state_layout, state_space
from cable_comanip_env.core.params import AGENTS, EnvConfig
from cable_comanip_env.sim.physics import CablePhysics
from cable_comanip_env.task.rewards import reward_terms, weighted_reward
from cable_comanip_env.task.quantities import TaskQuantities
from cable_comanip_env.task.termination import TerminationCheck, TerminationReason

_INITIAL_STATE_KEYS = {"load_position", "load_rpy", "robot_positions", "robot_velocities", "load_velocity",
                       "load_angular_velocity"}


class CableComanipEnv(ParallelEnv):
    """Communication-less cooperative aerial manipulation of a beam hung from two cables.

    ## Description
    Two aerial robots, a ``master`` and a ``slave``, carry a rigid beam (the load) hung from
    two elastic cables (Tognon et al., RA-L 2018). Each robot knows only its own position and
    velocity, the force its own cable pulls with, and a command it received before the
    mission. The robots are ideal position-controlled vehicles (double integrators, eq. 2);
    the cables are massless unilateral springs (eq. 1); the load is a rigid body with angular
    damping B_L. Physics is MuJoCo (see :mod:`cable_comanip_env.sim.scene`); every physics substep
    of an env step runs inside one MuJoCo call sequence, with no Python per substep.

    ## Agents
    ``possible_agents = ["master", "slave"]``; both act at every step and the episode ends for
    both at once.

    ## Action Space
    Per agent ``Box(-1, 1, (3,), float32)``: the commanded acceleration u_Ri, world frame,
    divided by ``robots.<agent>.max_acceleration`` (default 10 m/s², which the admittance
    baseline never reaches in the shipped scenarios). Values outside [-1, 1] are clipped; NaN
    or infinite values, a wrong shape, a missing or an unknown agent key raise ``ValueError``
    naming the agent, and leave the env untouched.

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
    Team reward by default: ``-(1.0 e_p + 1.0 e_R + 0.01 effort)`` with e_p the load position
    error [m], e_R the angle between R_L e1 and R̄_L e1 [rad], effort the squared norm |a|²
    of an agent's clipped action, averaged over both agents (weights: ``reward.*``;
    ``reward.mode=individual`` charges each agent its own effort). Unweighted terms in
    ``infos[agent]["reward_terms"]``.

    ## Starting State
    Load position = target ± 0.3 m per axis, pitch ± 0.3 rad, yaw ± 0.5 rad (uniform,
    ``task.initial_state``); robots at rest at the Theorem-1 equilibrium positions of that
    pose with the configured internal force (cables taut). ``reset(options={"initial_state":
    {...}})`` sets an exact start (see :meth:`reset`).

    ## Episode End
    Termination (``infos[agent]["termination_reason"]``): ``non_finite_state``,
    ``robot_collision`` (centres closer than ``task.robot_clearance`` plus both radii),
    ``robot_hit_beam``, ``cable_broken`` (tension above ``cables.<agent>.breaking_tension``),
    ``load_left_workspace``, ``robot_left_workspace``, ``overspeed``. Truncation only at
    ``task.time_limit`` (default 40 s = 2000 steps).

    ## Info
    At reset and every step, per agent: ``load_position_error`` [m], ``load_attitude_error``
    [rad], ``load_pitch_yaw_error`` [rad], ``cable_tension`` [N, own], ``internal_force`` [N,
    eq. 5], ``storage`` [J, eq. 18, zero at the target], ``is_success`` (errors below
    ``task.success_*_tolerance``, default 0.02 m and 5°), ``time`` [s], ``reward_terms``,
    ``termination_reason`` (None unless terminated).

    ## Arguments
    ``parallel_env(scenario="paper_regulation", render_mode=None, **overrides)``: a shipped
    scenario name or a YAML path, and overrides of any config field (``internal_force=0``,
    ``time_limit=10.0``, ``cables__slave__stiffness=25.0``, ``load={"mass": 1.0}``).

    ## Version History
    * v0: initial release (ideal double-integrator robots).
    """

    metadata = {"name": "cable_comanip_v0", "render_modes": ["rgb_array"], "render_fps": 50,
                "is_parallelizable": True}

    def __init__(self, scenario: Any = DEFAULT_SCENARIO, render_mode: Optional[str] = None, **overrides: Any):
        self.config: EnvConfig = load_config(scenario, **overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; expected None or one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        task = self.config.task
        self.possible_agents = list(AGENTS)
        self.agents = []
        self.physics = CablePhysics(self.config)
        self.frame_skip = task.frame_skip
        self.dt = task.control_period
        self.max_episode_steps = task.max_episode_steps
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.target = statics.equilibrium(self.config)
        self._target_quaternion = frames.quaternion_from_rpy(task.target_rpy)
        self._quantities = TaskQuantities(self.config, self.target)

        self.observation_spaces = {a: observation_space(self.config, a) for a in AGENTS}
        self.action_spaces = {a: spaces.Box(-1.0, 1.0, (3,), np.float32) for a in AGENTS}
        self.state_space = state_space(self.config)
        self._layouts = {a: observation_layout(self.config, a) for a in AGENTS}
        self.state_layout = state_layout()
        # The constant pre-mission commands (plain floats), appended to the measured blocks.
        self._commands = []
        for i, agent in enumerate(AGENTS):
            blocks = {"forcing_input": self.target.forcing_inputs[i],
                      "expected_cable_force": self.target.cable_forces[i],
                      "target_position": self.target.robot_positions[i]}
            names = [n for n in self._layouts[agent] if n in blocks]
            self._commands.append(np.concatenate([blocks[n] for n in names]).tolist())
        low, high = self.observation_spaces["master"].low[:3], self.observation_spaces["master"].high[:3]
        self._check_termination = TerminationCheck(self.config, low.tolist(), high.tolist())
        noise = task.observation_noise
        self._noise_std = (np.repeat([[noise.position, noise.velocity, noise.force]], 2, axis=0).repeat(3, axis=1)
                           if noise.enabled else None)
        self._rng = np.random.default_rng()
        self._steps = 0
        self._observations: Dict[str, np.ndarray] = {}
        self._last_infos: Dict[str, dict] = {}
        self._renderer = None

    # ------------------------------------------------------------------ API
    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[self._known(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[self._known(agent)]

    def observation_layout(self, agent: str) -> Dict[str, slice]:
        """Name -> slice of the agent's observation vector."""
        return dict(self._layouts[self._known(agent)])

    @property
    def model(self):
        """The MuJoCo ``MjModel``."""
        return self.physics.model

    @property
    def data(self):
        """The MuJoCo ``MjData``."""
        return self.physics.data

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """Start an episode.

        Args:
            seed: seeds the env's one generator (initial-state draws and measurement noise).
            options: ``{"initial_state": {...}}`` for an exact start, with keys
                ``load_position`` (3,) [m], ``load_rpy`` (3,) [rad], optional
                ``robot_positions`` ``{"master": (3,), "slave": (3,)}`` [m] (default: the
                Theorem-1 equilibrium of that pose), ``robot_velocities`` (same form) [m/s],
                ``load_velocity`` (3,) [m/s], ``load_angular_velocity`` (3,) [rad/s, load frame].

        Raises:
            ValueError: unknown option keys, wrong shapes, non-finite values.
        """
        initial = self._parse_options(options)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if initial is None:
            initial = self._draw_initial_state()
        self._apply_initial_state(initial)
        self.agents = list(self.possible_agents)
        self._steps = 0
        snapshot, tensions, storage = self._read_state()
        # Clipped: an exact start given in options may lie beyond the termination limits.
        observations = self._make_observations(snapshot, clip=True)
        infos, _ = self._make_infos(snapshot, tensions, storage, 0.0, 0.0, None)
        return observations, infos

    def step(self, actions: Dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        effort_master, effort_slave = self._write_ctrl(actions)
        physics = self.physics
        physics.step(None, self.frame_skip)
        self._steps += 1
        snapshot, tensions, storage = self._read_state()
        # V depends on every state variable, so a non-finite V is a non-finite state.
        if not math.isfinite(storage) or physics.was_reset(self._steps * self.dt):
            return self._end_diverged()
        reason = self._check_termination(snapshot, tensions)
        observations = self._make_observations(snapshot, clip=reason is not None)
        infos, rewards = self._make_infos(snapshot, tensions, storage, effort_master, effort_slave, reason)
        terminated = reason is not None
        truncated = not terminated and self._steps >= self.max_episode_steps
        if terminated or truncated:
            self.agents = []
        return (observations, rewards, {"master": terminated, "slave": terminated},
                {"master": truncated, "slave": truncated}, infos)

    def state(self) -> np.ndarray:
        """The full state (layout ``state_layout``), float32, for centralized critics."""
        p = self.physics
        return np.concatenate([
            p.robot_positions().ravel(), p.robot_velocities().ravel(), p.cable_forces().ravel(),
            p.load_position(), p.load_quaternion(), p.load_velocity(), p.load_angular_velocity(),
            self.target.load_position, self._target_quaternion, [self.target.internal_force],
        ]).astype(np.float32)

    def render(self):
        """An RGB frame (H, W, 3) uint8 from the ``overview`` camera (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.physics.model, 480, 640)
        self._renderer.update_scene(self.physics.data, camera="overview")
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
    def _known(self, agent: str) -> str:
        if agent not in AGENTS:
            raise ValueError(f"unknown agent {agent!r}; expected one of {list(AGENTS)}")
        return agent

    def _read_state(self):
        """The state's snapshot, both cable tensions [N] and the storage function V [J]."""
        snapshot = self.physics.snapshot()
        tensions = self._quantities.tensions(snapshot.cable_forces)
        return snapshot, tensions, self._quantities.storage_of(snapshot, tensions)

    def _write_ctrl(self, actions: Dict[str, Any]):
        """Validate the actions and write them to MuJoCo's ``ctrl``; return both clipped efforts.

        Raises ValueError (naming the agent) before the state changes; ``ctrl`` is an input,
        rewritten whole by the next valid step.
        """
        if type(actions) is not dict or len(actions) != 2 or "master" not in actions or "slave" not in actions:
            # Slow path: any mapping with exactly the two agents is fine; say what is wrong otherwise.
            if not isinstance(actions, Mapping):
                raise ValueError(f"actions must be a dict {{agent: array of shape (3,)}}, got {type(actions).__name__}")
            unknown = sorted(map(str, set(actions) - set(AGENTS)))
            missing = sorted(set(AGENTS) - set(actions))
            if unknown or missing:
                raise ValueError(f"actions need exactly the agents {list(AGENTS)}; "
                                 f"missing {missing}, unknown {unknown}")
        ctrl = self.physics.ctrl
        for index, agent in ((0, "master"), (1, "slave")):
            value = actions[agent]
            if type(value) is not np.ndarray or value.shape != (3,):
                try:
                    value = np.asarray(value, dtype=np.float64)
                except (TypeError, ValueError):
                    raise ValueError(f"action of {agent!r} is not numeric: {value!r}") from None
                if value.shape != (3,):
                    raise ValueError(f"action of {agent!r} has shape {value.shape}; expected (3,)")
            ctrl[3 * index:3 * index + 3] = value
        c = ctrl.tolist()
        if not math.isfinite(c[0] + c[1] + c[2]):
            raise ValueError(f"action of 'master' is not finite: {actions['master']!r}")
        if not math.isfinite(c[3] + c[4] + c[5]):
            raise ValueError(f"action of 'slave' is not finite: {actions['slave']!r}")
        # MuJoCo clamps ctrl to ctrlrange [-1, 1]; the effort is that of the clamped command.
        if max(c) > 1.0 or min(c) < -1.0:
            c = [1.0 if x > 1.0 else -1.0 if x < -1.0 else x for x in c]
        return c[0] * c[0] + c[1] * c[1] + c[2] * c[2], c[3] * c[3] + c[4] * c[4] + c[5] * c[5]

    def _make_observations(self, snapshot, clip: bool) -> Dict[str, np.ndarray]:
        p, v, f = snapshot.robot_positions, snapshot.robot_velocities, snapshot.cable_forces
        master = p[0:3] + v[0:3] + f[0:3] + self._commands[0]
        slave = p[3:6] + v[3:6] + f[3:6] + self._commands[1]
        observations = {"master": np.array(master, dtype=np.float32), "slave": np.array(slave, dtype=np.float32)}
        if self._noise_std is not None:
            for i, agent in enumerate(AGENTS):
                observations[agent][:9] += self._noise_std[i] * self._rng.standard_normal(9)
            clip = True
        if clip:
            for agent, obs in observations.items():
                space = self.observation_spaces[agent]
                np.clip(obs, space.low, space.high, out=obs)
        self._observations = observations
        return observations

    def _make_infos(self, snapshot, tensions, storage: float, effort_master: float, effort_slave: float,
                    reason: Optional[TerminationReason]):
        """Per-agent infos and rewards of the current state."""
        quantities, task = self._quantities, self.config.task
        position_error = quantities.position_error(snapshot.load_position)
        attitude_error = quantities.attitude_error(snapshot.load_axis)
        shared = {
            "load_position_error": position_error,
            "load_attitude_error": attitude_error,
            "load_pitch_yaw_error": quantities.pitch_yaw_error(snapshot.load_axis),
            "internal_force": quantities.internal_force_of(snapshot.cable_forces),
            "storage": storage,
            "is_success": position_error < task.success_position_tolerance
                          and attitude_error < task.success_attitude_tolerance,
            "time": self._steps * self.dt,
            "termination_reason": None if reason is None else reason.value,
        }
        terms = reward_terms(position_error, attitude_error, (effort_master, effort_slave), self.config.reward.mode)
        weights = self.config.reward
        infos = {"master": {**shared, "cable_tension": tensions[0], "reward_terms": terms[0]},
                 "slave": {**shared, "cable_tension": tensions[1], "reward_terms": terms[1]}}
        rewards = {"master": weighted_reward(terms[0], weights), "slave": weighted_reward(terms[1], weights)}
        self._last_infos = infos
        return infos, rewards

    def _end_diverged(self):
        """MuJoCo diverged: end the episode with the last finite observations and infos.

        The reward is 0; ``reward_terms`` are zeros, the task metrics are those of the last
        finite state, ``termination_reason`` is ``non_finite_state``.
        """
        zero_terms = {"position_error": 0.0, "attitude_error": 0.0, "effort": 0.0}
        infos = {agent: {**self._last_infos[agent], "reward_terms": dict(zero_terms), "is_success": False,
                         "time": self._steps * self.dt,
                         "termination_reason": TerminationReason.NON_FINITE_STATE.value}
                 for agent in AGENTS}
        observations = {a: obs.copy() for a, obs in self._observations.items()}
        self.agents = []
        return (observations, {a: 0.0 for a in AGENTS}, {a: True for a in AGENTS},
                {a: False for a in AGENTS}, infos)

    def _parse_options(self, options: Optional[dict]) -> Optional[dict]:
        if options is None:
            return None
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict, got {type(options).__name__}")
        unknown = set(options) - {"initial_state"}
        if unknown:
            # Warn rather than raise: PettingZoo's own API test resets with an arbitrary option.
            warnings.warn(f"reset ignores unknown option(s) {sorted(map(str, unknown))}; "
                          "the env understands 'initial_state'", stacklevel=3)
        if "initial_state" not in options or options["initial_state"] is None:
            return None
        initial = options["initial_state"]
        if not isinstance(initial, dict):
            raise ValueError("options['initial_state'] must be a dict")
        unknown = set(initial) - _INITIAL_STATE_KEYS
        if unknown:
            raise ValueError(f"unknown initial_state key(s) {sorted(unknown)}; expected {sorted(_INITIAL_STATE_KEYS)}")
        for required in ("load_position", "load_rpy"):
            if required not in initial:
                raise ValueError(f"initial_state needs {required!r}")

        def vector(name, value):
            array = np.asarray(value, dtype=float)
            if array.shape != (3,) or not np.isfinite(array).all():
                raise ValueError(f"initial_state[{name!r}]={value!r} must be 3 finite numbers")
            return array

        def per_agent(name, value):
            if not isinstance(value, dict) or set(value) != set(AGENTS):
                raise ValueError(f"initial_state[{name!r}] must be a dict with keys {list(AGENTS)}")
            return np.stack([vector(f"{name}.{a}", value[a]) for a in AGENTS])

        parsed = {"load_position": vector("load_position", initial["load_position"]),
                  "load_rpy": vector("load_rpy", initial["load_rpy"])}
        for name in ("load_velocity", "load_angular_velocity"):
            if initial.get(name) is not None:
                parsed[name] = vector(name, initial[name])
        for name in ("robot_positions", "robot_velocities"):
            if initial.get(name) is not None:
                parsed[name] = per_agent(name, initial[name])
        return parsed

    def _draw_initial_state(self) -> dict:
        dist = self.config.task.initial_state
        rng = self._rng
        position = self.target.load_position + rng.uniform(-1.0, 1.0, 3) * np.asarray(dist.position_range)
        ranges = np.array([dist.roll_range, dist.pitch_range, dist.yaw_range])
        rpy = np.asarray(self.config.task.target_rpy) + rng.uniform(-1.0, 1.0, 3) * ranges
        return {"load_position": position, "load_rpy": rpy}

    def _apply_initial_state(self, initial: dict) -> None:
        rotation = frames.rotation_from_rpy(initial["load_rpy"])
        robots = initial.get("robot_positions")
        if robots is None:
            robots = statics.equilibrium(self.config, initial["load_position"], rotation).robot_positions
        self.physics.set_state(
            robot_positions=robots, load_position=initial["load_position"],
            load_quaternion=frames.quaternion_from_rpy(initial["load_rpy"]),
            robot_velocities=initial.get("robot_velocities"), load_velocity=initial.get("load_velocity"),
            load_angular_velocity=initial.get("load_angular_velocity"))
