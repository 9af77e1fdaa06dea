"""Observation and state layouts, their spaces, and the tables the docs are built from.

Each agent's observation is strictly local (what a robot of the paper knows onboard): its own
position, velocity and measured cable force, then its pre-mission command blocks. The layout is
:func:`observation_blocks` (the names) with the meanings in ``_DESCRIPTIONS``; the env card (the
class docstring of ``CableComanipEnv``) and the README show :func:`observation_table`'s output,
which ``tests/test_docs.py`` keeps equal to the code.

``cable_force`` follows the paper's convention: f_i is the force of the cable on the load
(from the anchor towards the robot); the robot feels -f_i. With K_A2 = 0 the slave's
``forcing_input`` equals its ``expected_cable_force``: the paper's slave knows nothing else.
"""

from __future__ import annotations

from typing import Dict, List, Tuple

import numpy as np
from gymnasium import spaces

from cable_comanip_env.core.params import EnvConfig

_DESCRIPTIONS = {
    "position": ("own position p_Ri, world frame", "m"),
    "velocity": ("own velocity dp_Ri/dt, world frame", "m/s"),
    "cable_force": ("own measured cable force f_i (on the load; the robot feels -f_i), world frame", "N"),
    "forcing_input": ("pre-mission command pi_Ai = K_Ai p̄_Ri + f̄_i (eq. 8)", "N"),
    "expected_cable_force": ("pre-mission command f̄_i (eq. 6-7)", "N"),
    "target_position": ("pre-mission command p̄_Ri, own equilibrium position (eq. 7)", "m"),
}

#: Blocks measured every step, then the constant pre-mission command blocks.
MEASURED_BLOCKS = ("position", "velocity", "cable_force")
COMMAND_BLOCKS = ("forcing_input", "expected_cable_force", "target_position")

#: The state's blocks: (name, numbers per robot or in all, per robot?, meaning, unit). ``{robots}``
#: in a meaning is replaced by the robots' symbols (p_R1, p_R2, ...).
STATE_BLOCKS: Tuple[Tuple[str, int, bool, str, str], ...] = (
    ("robot_positions", 3, True, "{p}, world frame", "m"),
    ("robot_velocities", 3, True, "{v}, world frame", "m/s"),
    ("cable_forces", 3, True, "{f} (force on the load), world frame", "N"),
    ("load_position", 3, False, "p_L, world frame", "m"),
    ("load_quaternion", 4, False, "attitude of the load (w, x, y, z), world from load", "-"),
    ("load_velocity", 3, False, "v_L, world frame", "m/s"),
    ("load_angular_velocity", 3, False, "w_L, load frame", "rad/s"),
    ("target_position", 3, False, "p̄_L, world frame", "m"),
    ("target_quaternion", 4, False, "R̄_L as (w, x, y, z)", "-"),
    ("internal_force", 1, False, "t_L", "N"),
)


def _state_meaning(meaning: str, robots: int) -> str:
    symbols = {"p": ", ".join(f"p_R{i + 1}" for i in range(robots)),
               "v": ", ".join(f"dp_R{i + 1}/dt" for i in range(robots)),
               "f": ", ".join(f"f_{i + 1}" for i in range(robots))}
    return meaning.format(**symbols)


def observation_blocks(config: EnvConfig, agent: str) -> Tuple[str, ...]:
    """The names of an agent's observation blocks, in order (3 numbers each).

    The master (robot 0) knows its own equilibrium position; a slave only with
    ``task.slave_knows_target_position``.
    """
    agents = tuple(config.agents)
    if agent not in agents:
        raise ValueError(f"unknown agent {str(agent)[:60]!r}; expected one of {list(agents)}")
    knows_target = agent == agents[0] or config.task.slave_knows_target_position
    commands = COMMAND_BLOCKS if knows_target else COMMAND_BLOCKS[:2]
    return MEASURED_BLOCKS + commands


def observation_layout(config: EnvConfig, agent: str) -> Dict[str, slice]:
    """Name -> slice of an agent's observation vector."""
    return {name: slice(3 * i, 3 * i + 3) for i, name in enumerate(observation_blocks(config, agent))}


def state_layout(robots: int = 2) -> Dict[str, slice]:
    """Name -> slice of :meth:`CableComanipEnv.state` for a team of `robots` robots."""
    layout, start = {}, 0
    for name, size, per_robot, _, _ in STATE_BLOCKS:
        size = size * robots if per_robot else size
        layout[name] = slice(start, start + size)
        start += size
    return layout


def position_margin(config: EnvConfig) -> float:
    """How far beyond the load's workspace a robot may go [m]: a cable at breaking tension
    plus the anchor offset and the robot's size."""
    reach = max(c.rest_length + c.breaking_tension / c.stiffness for c in config.cables)
    return reach + config.anchor_reach + max(r.radius for r in config.robots)


def _bounds(config: EnvConfig) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    task = config.task
    margin = position_margin(config)
    low = np.asarray(task.workspace_low) - margin
    high = np.asarray(task.workspace_high) + margin
    force = max(c.breaking_tension for c in config.cables)
    stiffness = max(float(np.abs(np.asarray(g.stiffness)).sum(axis=1).max()) for g in config.gains)
    command = stiffness * float(np.max(np.abs(np.concatenate([low, high])))) + force
    speed = np.full(3, task.max_speed)
    return {
        "position": (low, high),
        "velocity": (-speed, speed),
        "cable_force": (np.full(3, -force), np.full(3, force)),
        "forcing_input": (np.full(3, -command), np.full(3, command)),
        "expected_cable_force": (np.full(3, -force), np.full(3, force)),
        "target_position": (low, high),
    }


def observation_space(config: EnvConfig, agent: str) -> spaces.Box:
    """The agent's observation space. Values beyond the bounds terminate the episode (see
    the env card), so every observation handed out lies inside."""
    bounds = _bounds(config)
    blocks = observation_blocks(config, agent)
    low = np.concatenate([bounds[b][0] for b in blocks]).astype(np.float32)
    high = np.concatenate([bounds[b][1] for b in blocks]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def state_space(config: EnvConfig) -> spaces.Box:
    """Bounds of the full state for centralized critics."""
    bounds = _bounds(config)
    task = config.task
    pos_lo, pos_hi = bounds["position"]
    force = bounds["cable_force"][1][0]
    n = len(config.robots)
    parts = {
        "robot_positions": (np.tile(pos_lo, n), np.tile(pos_hi, n)),
        "robot_velocities": (np.full(3 * n, -task.max_speed), np.full(3 * n, task.max_speed)),
        "cable_forces": (np.full(3 * n, -force), np.full(3 * n, force)),
        "load_position": (np.asarray(task.workspace_low), np.asarray(task.workspace_high)),
        "load_quaternion": (np.full(4, -1.0), np.full(4, 1.0)),
        "load_velocity": (np.full(3, -task.max_speed), np.full(3, task.max_speed)),
        "load_angular_velocity": (np.full(3, -task.max_angular_speed), np.full(3, task.max_angular_speed)),
        "target_position": (np.asarray(task.workspace_low), np.asarray(task.workspace_high)),
        "target_quaternion": (np.full(4, -1.0), np.full(4, 1.0)),
        "internal_force": (np.array([-abs(task.internal_force)]), np.array([abs(task.internal_force)])),
    }
    low = np.concatenate([parts[name][0] for name, *_ in STATE_BLOCKS]).astype(np.float32)
    high = np.concatenate([parts[name][1] for name, *_ in STATE_BLOCKS]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def observation_table(config: EnvConfig) -> str:
    """Markdown table of both agents' observation layouts (the generated tables of the README and
    docs; tests/test_docs.py keeps them equal)."""
    rows: List[str] = ["| index | master | slave | meaning | unit |", "|---|---|---|---|---|"]
    master = observation_blocks(config, config.agents[0])
    slave = observation_blocks(config, config.agents[1])
    for i, name in enumerate(master):
        meaning, unit = _DESCRIPTIONS[name]
        in_slave = name in slave
        slave_cell = f"`{name}`" if in_slave else "-"
        rows.append(f"| {3 * i}-{3 * i + 2} | `{name}` | {slave_cell} | {meaning} | {unit} |")
    return "\n".join(rows)


def state_table(robots: int = 2) -> str:
    """Markdown table of the state layout."""
    rows = ["| index | name | meaning | unit |", "|---|---|---|---|"]
    for name, sl in state_layout(robots).items():
        _, _, _, meaning, unit = next(b for b in STATE_BLOCKS if b[0] == name)
        rows.append(f"| {sl.start}-{sl.stop - 1} | `{name}` | {_state_meaning(meaning, robots)} | {unit} |")
    return "\n".join(rows)
