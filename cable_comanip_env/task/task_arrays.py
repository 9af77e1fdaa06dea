"""The task's constants as the arrays :mod:`cable_comanip_env.task.kernels` reads.

:class:`TaskArrays` is built once per task from the scenario and the target equilibrium: the
scalars (targets, tolerances, limits, reward weights), the per-robot parameters (desired cable
forces and positions, the controller's gains, cable constants, tension bands), the pairwise
collision clearances, and the observations' sizes and bounds. Its arrays are read-only: a change
of the task's parameters goes through a new task (``set_episode_config``) or :meth:`TaskArrays.use_plant`
(an episode's randomised plant). The kernels read these arrays at every step, so a value written
into them takes effect at the next step (they are never copied); the arrays stay writable because
numba's dispatcher types a read-only array on a slow path, several microseconds a step.
"""

from __future__ import annotations

import math
from typing import Mapping, Optional, Sequence

import numpy as np
from gymnasium import spaces

from cable_comanip_env.core.energy import anchor_potential, storage_offset
from cable_comanip_env.core.frames import pitch_yaw_of_axis, quaternion_from_rpy
from cable_comanip_env.core.params import GRAVITY, EnvConfig, SystemModel
from cable_comanip_env.core.reward_weights import RewardMode, RewardWeights
from cable_comanip_env.core.statics import Equilibrium
from cable_comanip_env.core.team_statics import beam_ends, edge_tension_forces, polygon_edges
from cable_comanip_env.task import kernels as k
from cable_comanip_env.task.rewards import TERMS


_SHAPE_CODES = {"beam": k.SHAPE_BEAM, "plate": k.SHAPE_PLATE, "point": k.SHAPE_POINT}


def internal_force_pattern(config: EnvConfig, target: Equilibrium) -> np.ndarray:
    """P_i with t = Σ_i f_i · P_i the internal force the kernels report [N], (N, 3) [-]: for the
    paper's beam eq. (5), t_L = ½ (f_1 - f_2) · R̄_L e1 (P = ±½ R̄_L e1); for other teams the
    coordinate of the forces along the default internal forces u
    (:func:`~cable_comanip_env.core.team_statics.edge_tension_forces` of unit tension on the
    controller's anchors at the target), P = u / |u|², so that the target's forces give t_L."""
    if config.is_paper_team:
        axis = 0.5 * target.load_rotation[:, 0]
        return np.stack([axis, -axis])
    pattern = edge_tension_forces(config.controller_anchors_body, target.load_rotation, 1.0, config.load.shape)
    return pattern / float(np.sum(pattern * pattern))


def outline_next(config: EnvConfig) -> np.ndarray:
    """For each robot, the anchor the load's outline runs to from its anchor (-1: none), (N,): the
    segments robots must keep their clearance from. A beam's one segment between its outermost
    anchors (the master's to the slave's for the paper's two), a plate's anchor polygon
    (:func:`~cable_comanip_env.core.team_statics.polygon_edges`), nothing for a point."""
    count = config.num_robots
    following = np.full(count, -1.0)
    shape = config.load.shape
    if shape == "beam":
        first, last = beam_ends(config.anchors_body)
        following[first] = last
    elif shape == "plate":
        for i, j in polygon_edges(count):
            following[i] = j
    return following


class TaskArrays:
    """The constants of one task, laid out for the kernels (see :mod:`~cable_comanip_env.task.kernels`).

    Args:
        config: the scenario (plant, limits, gains, weights).
        target: the target's Theorem-1 equilibrium (from the controller's model).
        robot_low, robot_high: the box the robots must stay in [m], world frame.
        observation_spaces: each agent's local observation space, in agent order (sizes and bounds).
        weights: the reward weights (default ``config.reward``).
        bands: each cable's tension band ``(low, high)`` [N] (see ``rewards.cable_bands``).

    Attributes:
        scalars: (1, NUM_SCALARS) float64. params: (1, R, NUM_ROBOT_PARAMS) float64 (this
            episode's plant; :meth:`use_plant`).
        clearances: (R, R) robot-robot clearances [m]. sizes: (R,) int64 observation sizes.
        low, high: (R, D) float32 observation bounds (D the largest size; padding 0).
    """

    def __init__(self, config: EnvConfig, target: Equilibrium, robot_low: Sequence[float],
                 robot_high: Sequence[float], observation_spaces: Mapping[str, spaces.Box],
                 weights: Optional[RewardWeights] = None, bands: Optional[Sequence[Sequence[float]]] = None):
        task = config.task
        weights = config.reward if weights is None else weights
        robots = len(config.robots)
        scalars = np.zeros(k.NUM_SCALARS)
        axis = target.load_rotation[:, 0]
        scalars[k.S_TARGET_POSITION:k.S_TARGET_POSITION + 3] = target.load_position
        scalars[k.S_TARGET_AXIS:k.S_TARGET_AXIS + 3] = axis
        scalars[k.S_TARGET_PITCH], scalars[k.S_TARGET_YAW] = pitch_yaw_of_axis(axis.tolist())
        scalars[k.S_ALIGNMENT] = -anchor_potential(target.cable_forces, config.anchors_body, target.load_rotation)
        scalars[k.S_STORAGE_OFFSET] = storage_offset(config, target)
        scalars[k.S_LOAD_MASS] = config.load.mass
        scalars[k.S_LOAD_INERTIA:k.S_LOAD_INERTIA + 3] = config.load.inertia
        scalars[k.S_SUCCESS_POSITION] = task.success_position_tolerance
        scalars[k.S_SUCCESS_ATTITUDE] = task.success_attitude_tolerance
        scalars[k.S_LOAD_LOW:k.S_LOAD_LOW + 3] = task.workspace_low
        scalars[k.S_LOAD_HIGH:k.S_LOAD_HIGH + 3] = task.workspace_high
        scalars[k.S_ROBOT_LOW:k.S_ROBOT_LOW + 3] = robot_low
        scalars[k.S_ROBOT_HIGH:k.S_ROBOT_HIGH + 3] = robot_high
        scalars[k.S_MAX_SPEED_SQ] = task.max_speed ** 2
        scalars[k.S_MAX_ANGULAR_SPEED_SQ] = task.max_angular_speed ** 2
        beam_clearance = [task.beam_clearance + r.radius + config.load.radius for r in config.robots]
        # A robot farther than this from the load's centre cannot touch the beam (randomised
        # anchors may reach sqrt(3) times their half-width farther).
        scalars[k.S_BEAM_REACH] = (config.anchor_reach + math.sqrt(3.0) * config.randomization.anchors
                                   + max(beam_clearance))
        scalars[k.S_WEIGHTS:k.S_WEIGHTS + k.NUM_TERMS] = [getattr(weights, term.weight) for term in TERMS]
        scalars[k.S_TEAM] = 1.0 if weights.mode is RewardMode.TEAM else 0.0
        scalars[k.S_TARGET_QUATERNION:k.S_TARGET_QUATERNION + 4] = quaternion_from_rpy(task.target_rpy)
        scalars[k.S_SHAPE] = _SHAPE_CODES[config.load.shape]
        params = np.zeros((robots, k.NUM_ROBOT_PARAMS))
        bands = [weights.band(c.breaking_tension, a) for c, a in zip(config.cables, config.agents)] \
            if bands is None else bands
        for i, (cable, gains, robot) in enumerate(zip(config.cables, config.gains, config.robots)):
            row = params[i]
            row[k.P_TARGET_FORCE:k.P_TARGET_FORCE + 3] = target.cable_forces[i]
            row[k.P_TARGET_POSITION:k.P_TARGET_POSITION + 3] = target.robot_positions[i]
            row[k.P_GAIN_INERTIA:k.P_GAIN_INERTIA + 9] = np.asarray(gains.inertia, dtype=float).ravel()
            row[k.P_GAIN_STIFFNESS:k.P_GAIN_STIFFNESS + 9] = np.asarray(gains.stiffness, dtype=float).ravel()
            row[k.P_INVERSE_STIFFNESS] = 1.0 / cable.stiffness
            row[k.P_BREAKING_TENSION] = cable.breaking_tension
            row[k.P_BEAM_CLEARANCE] = beam_clearance[i]
            row[k.P_BAND_LOW], row[k.P_BAND_HIGH] = bands[i]
            row[k.P_THRUST_SCALE] = robot.mass * robot.max_acceleration
            row[k.P_WEIGHT] = robot.mass * GRAVITY
        params[:, k.P_INTERNAL:k.P_INTERNAL + 3] = internal_force_pattern(config, target)
        params[:, k.P_OUTLINE_NEXT] = outline_next(config)
        radii = [r.radius for r in config.robots]
        clearances = np.array([[task.robot_clearance + radii[i] + radii[j] for j in range(robots)]
                               for i in range(robots)])
        boxes = list(observation_spaces.values())
        width = max(box.shape[0] for box in boxes)
        low = np.zeros((robots, width), np.float32)
        high = np.zeros((robots, width), np.float32)
        for i, box in enumerate(boxes):
            low[i, :box.shape[0]], high[i, :box.shape[0]] = box.low, box.high
        self.scalars = scalars[None]
        self.params = params[None]
        self.clearances = clearances
        self.sizes = np.array([box.shape[0] for box in boxes], dtype=np.int64)
        self.low, self.high = low, high
        self._configured = (self.scalars.copy(), self.params.copy())
        self._target = target

    def use_plant(self, plant: Optional[SystemModel], load_inertia: Optional[Sequence[float]] = None) -> None:
        """Evaluate V on an episode's plant (a randomised load mass, inertia and cable stiffnesses);
        the equilibrium it is measured from (the commands') stays. None: the configured plant.
        Written in place, so the kernels see it at the next step."""
        self.scalars[:], self.params[:] = self._configured
        if plant is None:
            return
        self.scalars[0, k.S_LOAD_MASS] = plant.load_mass
        if load_inertia is not None:
            self.scalars[0, k.S_LOAD_INERTIA:k.S_LOAD_INERTIA + 3] = load_inertia
        self.params[0, :, k.P_INVERSE_STIFFNESS] = [1.0 / stiffness for stiffness in plant.stiffness]
        target = self._target
        self.scalars[0, k.S_ALIGNMENT] = -anchor_potential(target.cable_forces, plant.anchors_body,
                                                           target.load_rotation)
