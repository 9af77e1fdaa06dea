"""Why an episode terminates (failures only; the time limit truncates, it never terminates)."""

from __future__ import annotations

import math
from enum import Enum
from typing import Optional, Sequence

from cable_comanip_env.core.params import EnvConfig


class TerminationReason(str, Enum):
    """Values of ``infos[agent]["termination_reason"]``."""

    NON_FINITE_STATE = "non_finite_state"
    ROBOT_COLLISION = "robot_collision"
    ROBOT_HIT_BEAM = "robot_hit_beam"
    CABLE_BROKEN = "cable_broken"
    LOAD_LEFT_WORKSPACE = "load_left_workspace"
    ROBOT_LEFT_WORKSPACE = "robot_left_workspace"
    OVERSPEED = "overspeed"


def _segment_distance(p: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    """Distance from point p to segment [a, b] in plain floats (hot path)."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    px, py, pz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    den = dx * dx + dy * dy + dz * dz
    s = 0.0 if den == 0.0 else min(1.0, max(0.0, (px * dx + py * dy + pz * dz) / den))
    return math.sqrt((px - s * dx) ** 2 + (py - s * dy) ** 2 + (pz - s * dz) ** 2)


class TerminationCheck:
    """Checks one state against the task's limits; built once per env."""

    def __init__(self, config: EnvConfig, robot_low: Sequence[float], robot_high: Sequence[float]):
        task = config.task
        self.breaking = [c.breaking_tension for c in config.cables]
        self.robot_clearance = task.robot_clearance + sum(r.radius for r in config.robots)
        self.beam_clearance = [task.beam_clearance + r.radius + config.load.radius for r in config.robots]
        # A robot farther than this from the load's centre cannot touch the beam.
        self.beam_reach = config.load.anchor_offset + max(self.beam_clearance)
        self.load_low, self.load_high = list(task.workspace_low), list(task.workspace_high)
        self.robot_low, self.robot_high = list(robot_low), list(robot_high)
        self.max_speed_sq = task.max_speed ** 2
        self.max_angular_speed_sq = task.max_angular_speed ** 2

    def __call__(self, snapshot, tensions: Sequence[float]) -> Optional[TerminationReason]:
        """The first violated limit, or None.

        Args:
            snapshot: a :class:`~cable_comanip_env.sim.physics.Snapshot` of the state.
            tensions: (master, slave) cable tensions [N].
        """
        if tensions[0] > self.breaking[0] or tensions[1] > self.breaking[1]:
            return TerminationReason.CABLE_BROKEN
        robot_positions, load_position, anchors = snapshot.robot_positions, snapshot.load_position, snapshot.anchors
        pm, ps = robot_positions[0:3], robot_positions[3:6]
        if math.dist(pm, ps) < self.robot_clearance:
            return TerminationReason.ROBOT_COLLISION
        a, b = anchors[0:3], anchors[3:6]
        for robot, clearance in ((pm, self.beam_clearance[0]), (ps, self.beam_clearance[1])):
            if math.dist(robot, load_position) < self.beam_reach and _segment_distance(robot, a, b) < clearance:
                return TerminationReason.ROBOT_HIT_BEAM
        for i in range(3):
            if not self.load_low[i] < load_position[i] < self.load_high[i]:
                return TerminationReason.LOAD_LEFT_WORKSPACE
            if not (self.robot_low[i] < pm[i] < self.robot_high[i] and self.robot_low[i] < ps[i] < self.robot_high[i]):
                return TerminationReason.ROBOT_LEFT_WORKSPACE
        v, vl, w = snapshot.robot_velocities, snapshot.load_velocity, snapshot.load_angular_velocity
        if (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > self.max_speed_sq
                or v[3] * v[3] + v[4] * v[4] + v[5] * v[5] > self.max_speed_sq
                or vl[0] * vl[0] + vl[1] * vl[1] + vl[2] * vl[2] > self.max_speed_sq
                or w[0] * w[0] + w[1] * w[1] + w[2] * w[2] > self.max_angular_speed_sq):
            return TerminationReason.OVERSPEED
        return None
