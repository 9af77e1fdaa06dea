"""The PettingZoo parallel environment. Its class docstring is the env card."""

from __future__ import annotations

import math
from typing import Any, Dict, Optional

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import maths
from .config import DEFAULT_SCENARIO, load_config
from .observations import (
    observation_layout,
    observation_space,
    position_margin,
    state_layout,
    state_space,
)
from .params import AGENTS, EnvConfig
from .physics import CablePhysics
from .rewards import reward_terms, weighted_reward
from .termination import TerminationCheck, TerminationReason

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
    damping B_L. Physics is MuJoCo (see :mod:`cable_comanip_env.model`); every physics substep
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
    error [m], e_R the angle between R_L e1 and R̄_L e1 [rad], effort the mean squared
    normalised action (weights: ``reward.*``; ``reward.mode=individual`` charges each agent
    its own effort). Unweighted terms in ``infos[agent]["reward_terms"]``.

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
        self.target = maths.equilibrium(self.config)
        self._target_axis = self.target.load_rotation[:, 0].tolist()
        self._target_position = self.target.load_position.tolist()
        self._target_quaternion = maths.quaternion_from_rpy(task.target_rpy)
        self._storage_offset = maths.storage_offset(self.config, self.target)

        self.observation_spaces = {a: observation_space(self.config, a) for a in AGENTS}
        self.action_spaces = {a: spaces.Box(-1.0, 1.0, (3,), np.float32) for a in AGENTS}
        self.state_space = state_space(self.config)
        self._layouts = {a: observation_layout(self.config, a) for a in AGENTS}
        self.state_layout = state_layout()
        # Constant pre-mission commands, float32, appended to the measured blocks every step.
        self._commands = []
        for i, agent in enumerate(AGENTS):
            blocks = {"forcing_input": self.target.forcing_inputs[i],
                      "expected_cable_force": self.target.cable_forces[i],
                      "target_position": self.target.robot_positions[i]}
            names = [n for n in self._layouts[agent] if n in blocks]
            self._commands.append(np.concatenate([blocks[n] for n in names]).astype(np.float32))
        low, high = self.observation_spaces["master"].low[:3], self.observation_spaces["master"].high[:3]
        self._check_termination = TerminationCheck(self.config, low.tolist(), high.tolist())
        noise = task.observation_noise
        self._noise_std = (np.repeat([noise.position, noise.velocity, noise.force], 3)[None, :]
                           if noise.enabled else None)
        self._ctrl = np.zeros(6)
        self._measured = np.zeros((2, 9))
        self._rng = np.random.default_rng()
        self._steps = 0
        self._observations: Dict[str, np.ndarray] = {}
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
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        initial = self._parse_options(options)
        if initial is None:
            initial = self._draw_initial_state()
        self._apply_initial_state(initial)
        self.agents = list(self.possible_agents)
        self._steps = 0
        self._measure()
        observations = self._make_observations()
        self._observations = observations
        infos, _ = self._make_infos(np.zeros(2), None)
        return observations, infos

    def step(self, actions: Dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        ctrl = self._actions_to_ctrl(actions)
        self.physics.step(ctrl, self.frame_skip)
        self._steps += 1
        efforts = np.einsum("ij,ij->i", ctrl.reshape(2, 3), ctrl.reshape(2, 3))
        if self.physics.diverged():
            return self._end_diverged(efforts)
        self._measure()
        reason = self._check_termination(*self._hot_values)
        observations = self._make_observations(clip=reason is not None)
        self._observations = observations
        infos, rewards = self._make_infos(efforts, reason)
        terminated = reason is not None
        truncated = not terminated and self._steps >= self.max_episode_steps
        terminations = {a: terminated for a in AGENTS}
        truncations = {a: truncated for a in AGENTS}
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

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

    def _actions_to_ctrl(self, actions: Dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict {{agent: array of shape (3,)}}, got {type(actions).__name__}")
        if len(actions) != 2 or "master" not in actions or "slave" not in actions:
            unknown = sorted(set(map(str, actions)) - set(AGENTS))
            missing = sorted(set(AGENTS) - set(actions))
            raise ValueError(f"actions need exactly the agents {list(AGENTS)}; missing {missing}, unknown {unknown}")
        ctrl = self._ctrl
        for i, agent in enumerate(AGENTS):
            value = actions[agent]
            try:
                array = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"action of {agent!r} is not numeric: {value!r}") from None
            if array.shape != (3,):
                raise ValueError(f"action of {agent!r} has shape {array.shape}; expected (3,)")
            ctrl[3 * i:3 * i + 3] = array
        if not np.isfinite(ctrl).all():
            bad = [a for i, a in enumerate(AGENTS) if not np.isfinite(ctrl[3 * i:3 * i + 3]).all()]
            raise ValueError(f"action of {bad[0]!r} is not finite: {actions[bad[0]]!r}")
        return np.clip(ctrl, -1.0, 1.0, out=ctrl)

    def _measure(self) -> None:
        """Gather this state's read-outs once (float64), for observations, reward and checks."""
        p, data = self.physics, self.physics.data
        measured = self._measured
        measured[:, 0:3] = data.qpos[p.robot_qpos].reshape(2, 3)
        measured[:, 3:6] = data.qvel[p.robot_dofs].reshape(2, 3)
        np.negative(data.qfrc_spring[p.robot_dofs].reshape(2, 3), out=measured[:, 6:9])
        forces = measured[:, 6:9]
        self._tensions = np.sqrt(np.einsum("ij,ij->i", forces, forces)).tolist()
        self._hot_values = (
            measured[:, 0:3].ravel().tolist(), measured[:, 3:6].ravel().tolist(), self._tensions,
            data.qpos[p.load_position_qpos].tolist(), data.qvel[p.load_velocity_dofs].tolist(),
            data.qvel[p.load_angular_velocity_dofs].tolist(), data.site_xpos[p.anchor_sites].ravel().tolist(),
        )

    def _make_observations(self, clip: bool = False) -> Dict[str, np.ndarray]:
        measured = self._measured
        if self._noise_std is not None:
            measured = measured + self._noise_std * self._rng.standard_normal(measured.shape)
            clip = True
        observations = {}
        for i, agent in enumerate(AGENTS):
            obs = np.concatenate((measured[i], self._commands[i]), dtype=np.float32, casting="same_kind")
            if clip:
                space = self.observation_spaces[agent]
                np.clip(obs, space.low, space.high, out=obs)
            observations[agent] = obs
        return observations

    def _make_infos(self, efforts: np.ndarray, reason: Optional[TerminationReason]):
        """Per-agent infos and rewards of the current state."""
        task = self.config.task
        p = self.physics
        load_position = self._hot_values[3]
        position_error = math.dist(load_position, self._target_position)
        rotation = p.data.xmat[p.load_body]
        axis = (rotation[0], rotation[3], rotation[6])
        cosine = axis[0] * self._target_axis[0] + axis[1] * self._target_axis[1] + axis[2] * self._target_axis[2]
        attitude_error = math.acos(min(1.0, max(-1.0, float(cosine))))
        rotation = rotation.reshape(3, 3)
        measured = self._measured
        storage = maths.storage_function(
            self.config, self.target, measured[:, 0:3], measured[:, 3:6], load_position, rotation,
            self._hot_values[4], self._hot_values[5])
        shared = {
            "load_position_error": position_error,
            "load_attitude_error": attitude_error,
            "load_pitch_yaw_error": maths.pitch_yaw_error(rotation, self.target.load_rotation),
            "internal_force": maths.internal_force(measured[:, 6:9], self.target.load_rotation),
            "storage": storage,
            "is_success": bool(position_error < task.success_position_tolerance
                               and attitude_error < task.success_attitude_tolerance),
            "time": p.time,
            "termination_reason": None if reason is None else reason.value,
        }
        terms = reward_terms(position_error, attitude_error, float(efforts[0]), float(efforts[1]),
                             self.config.reward.mode)
        infos = {agent: {**shared, "cable_tension": self._tensions[i], "reward_terms": terms[i]}
                 for i, agent in enumerate(AGENTS)}
        rewards = {agent: weighted_reward(terms[i], self.config.reward) for i, agent in enumerate(AGENTS)}
        return infos, rewards

    def _end_diverged(self, efforts: np.ndarray):
        """MuJoCo diverged: end the episode with the last finite observations and zero reward."""
        infos = {}
        for agent in AGENTS:
            infos[agent] = {"termination_reason": TerminationReason.NON_FINITE_STATE.value,
                            "reward_terms": {"position_error": 0.0, "attitude_error": 0.0, "effort": 0.0},
                            "is_success": False, "time": self.physics.time}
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
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; expected 'initial_state'")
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
        rotation = maths.rotation_from_rpy(initial["load_rpy"])
        robots = initial.get("robot_positions")
        if robots is None:
            robots = maths.equilibrium(self.config, initial["load_position"], rotation).robot_positions
        self.physics.set_state(
            robot_positions=robots, load_position=initial["load_position"],
            load_quaternion=maths.quaternion_from_rpy(initial["load_rpy"]),
            robot_velocities=initial.get("robot_velocities"), load_velocity=initial.get("load_velocity"),
            load_angular_velocity=initial.get("load_angular_velocity"))
        if self.physics.diverged():
            raise ValueError("initial_state is not a finite state")
