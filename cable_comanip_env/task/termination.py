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


#: The termination reasons by code: ``infos[agent]["termination_code"]`` of numeric infos
#: (``info_format="numeric"``) indexes this tuple. Code 0, ``"none"``, means not terminated.
TERMINATION_REASONS = ("none",) + tuple(reason.value for reason in TerminationReason)


def _segment_distance(p: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    """Distance from point p to segment [a, b] in plain floats (hot path)."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    px, py, pz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    den = dx * dx + dy * dy + dz * dz
    s = 0.0 if den == 0.0 else min(1.0, max(0.0, (px * dx + py * dy + pz * dz) / den))
    return math.sqrt((px - s * dx) ** 2 + (py - s * dy) ** 2 + (pz - s * dz) ** 2)


class TerminationCheck:
    """Checks one state against the task's limits; built once per env.

    Args:
        config: the task's limits and the robots' and load's sizes.
        robot_low, robot_high: the box robots must stay in [m], world frame.
    """

    def __init__(self, config: EnvConfig, robot_low: Sequence[float], robot_high: Sequence[float]):
        task = config.task
        self.robots = len(config.robots)
        self.breaking = [c.breaking_tension for c in config.cables]
        self.radii = [r.radius for r in config.robots]
        self.beam_clearance = [task.beam_clearance + r.radius + config.load.radius for r in config.robots]
        # A robot farther than this from the load's centre cannot touch the beam (randomised
        # anchors may reach sqrt(3) times their half-width farther).
        self.beam_reach = (config.load.anchor_reach + math.sqrt(3.0) * config.randomization.anchors
                           + max(self.beam_clearance))
        self.load_low, self.load_high = list(task.workspace_low), list(task.workspace_high)
        self.robot_low, self.robot_high = list(robot_low), list(robot_high)
        self.max_speed_sq = task.max_speed ** 2
        self.max_angular_speed_sq = task.max_angular_speed ** 2
        # Flat offsets into the snapshot's 3N lists: each robot's start, the robot pairs whose
        # spheres may not come closer than the clearance, each robot's beam clearance.
        self.robot_starts = [3 * i for i in range(self.robots)]
        self.pairs = [(3 * i, 3 * j, task.robot_clearance + self.radii[i] + self.radii[j])
                      for i in range(self.robots) for j in range(i + 1, self.robots)]
        self.beam_clearances = list(zip(self.robot_starts, self.beam_clearance))
        self.robot_lows = self.robot_low * self.robots
        self.robot_highs = self.robot_high * self.robots
        self._load_box = (tuple(self.load_low), tuple(self.load_high))
        self._robot_box = (tuple(self.robot_low), tuple(self.robot_high))

    def __call__(self, snapshot, tensions: Sequence[float]) -> Optional[TerminationReason]:
        """The first violated limit, in the order of :class:`TerminationReason` after
        ``non_finite_state`` (which the env detects before), or None.

        Args:
            snapshot: a :class:`~cable_comanip_env.sim.physics.Snapshot` of the state.
            tensions: the cable tensions [N], in agent order.
        """
        for tension, breaking in zip(tensions, self.breaking):
            if tension > breaking:
                return TerminationReason.CABLE_BROKEN
        p, load_position, anchors = snapshot.robot_positions, snapshot.load_position, snapshot.anchors
        dist = math.dist
        for i, j, clearance in self.pairs:
            if dist(p[i:i + 3], p[j:j + 3]) < clearance:
                return TerminationReason.ROBOT_COLLISION
        # the beam is the segment between the first two anchors (master, first slave)
        for i, clearance in self.beam_clearances:
            robot = p[i:i + 3]
            if dist(robot, load_position) < self.beam_reach and _segment_distance(robot, anchors[0:3],
                                                                                 anchors[3:6]) < clearance:
                return TerminationReason.ROBOT_HIT_BEAM
        # Each bound as one chained comparison (False for NaN, as `not low < x < high` is True).
        (l0, l1, l2), (h0, h1, h2) = self._load_box
        x, y, z = load_position
        if not (l0 < x < h0 and l1 < y < h1 and l2 < z < h2):
            return TerminationReason.LOAD_LEFT_WORKSPACE
        (l0, l1, l2), (h0, h1, h2) = self._robot_box
        for j in self.robot_starts:
            if not (l0 < p[j] < h0 and l1 < p[j + 1] < h1 and l2 < p[j + 2] < h2):
                return TerminationReason.ROBOT_LEFT_WORKSPACE
        v, vl, w = snapshot.robot_velocities, snapshot.load_velocity, snapshot.load_angular_velocity
        limit = self.max_speed_sq
        for j in self.robot_starts:
            if v[j] * v[j] + v[j + 1] * v[j + 1] + v[j + 2] * v[j + 2] > limit:
                return TerminationReason.OVERSPEED
        if (vl[0] * vl[0] + vl[1] * vl[1] + vl[2] * vl[2] > limit
                or w[0] * w[0] + w[1] * w[1] + w[2] * w[2] > self.max_angular_speed_sq):
            return TerminationReason.OVERSPEED
        return None
