"""The compiled step kernel: the env's per-step task work in C, where the configuration allows.

``_step_kernel.c`` (next to this module) is the compiled twin of the Python hot path: after the
physics has run it reads MuJoCo's buffers and does what :meth:`CablePhysics.snapshot
<cable_comanip_env.sim.physics.CablePhysics.snapshot>`, :class:`~cable_comanip_env.task.cable_task.CableTask`
(read, check_termination, observe, evaluate) and the reward do, returning the parallel env's
step tuple; before it, it parses and clips the actions into ``ctrl``. Every number it hands out
equals the Python path's bit for bit (``tests/test_step_kernel.py`` runs both side by side), so
the kernel changes the env's speed only.

The extension is built when the package is installed (``hatch_build.py``; it needs a C compiler
and the Python headers). Without it, or with ``CABLE_COMANIP_PURE_PYTHON=1`` in the environment,
or for a configuration :func:`kernel_support` declines, the env runs the Python path;
``env.unwrapped.step_kernel`` says which (None: Python).
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import mujoco

from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.sim.compiled import PURE_PYTHON_VARIABLE, compiled_paths_allowed
from cable_comanip_env.sim.physics import CablePhysics
from cable_comanip_env.sim.robots.point_mass import PointMassRobot
from cable_comanip_env.task.cable_task import CableTask
from cable_comanip_env.task.rewards import TERM_NAMES
from cable_comanip_env.task.termination import TerminationReason

try:  # built at install time; optional (the Python path is the specification)
    from cable_comanip_env.task._step_kernel import StepKernel
except ImportError:  # pragma: no cover - depends on the installation
    StepKernel = None


#: The shared info entries, in :meth:`CableTask.evaluate`'s order (the kernel writes them in this order).
SHARED_INFO_KEYS = ("load_position_error", "load_attitude_error", "reference_position_error",
                    "reference_attitude_error", "load_pitch_yaw_error", "internal_force", "storage", "is_success",
                    "time", "termination_reason")
#: Each agent's own entries, after the shared ones.
AGENT_INFO_KEYS = ("cable_tension", "thrust", "reward_terms")
#: The batched env's shared info arrays (its numeric infos), in ``BatchedTask.evaluate``'s order.
BATCH_SHARED_INFO_KEYS = SHARED_INFO_KEYS[:-1] + ("termination_code",)


def kernel_support(task: CableTask, physics: CablePhysics) -> Optional[str]:
    """Why the kernel cannot run this configuration (a sentence), or None when it can."""
    if StepKernel is None:
        return "the compiled extension cable_comanip_env.task._step_kernel is not built"
    if not compiled_paths_allowed():
        return f"{PURE_PYTHON_VARIABLE} is set"
    checks = (
        (len(task.agents) == 2, "the kernel is written for a team of two robots"),
        (type(physics.robot_model) is PointMassRobot, "the robots are not the double integrator"),
        (physics._robot_slices, "the robots' states are not contiguous"),
        (not task.sensors.active, "the sensors are not ideal (noise, delay or bias)"),
        (not task.disturbances.active, "disturbances are configured"),
        (not task.reference.moving, "the reference moves (a transport)"),
        (task.quantities.diagonal_gains is not None, "the controller's gains are not diagonal"),
        (task.reward.weights.action_rate == 0.0, "the reward weighs the action rate (a stateful term)"),
    )
    for holds, reason in checks:
        if not holds:
            return reason
    return None


def kernel_parameters(task: CableTask, physics: CablePhysics) -> Dict[str, Any]:
    """Everything the kernel reads, from the objects of the Python path (so the two cannot differ)."""
    data, quantities, check, reward = physics.data, task.quantities, task.check_termination, task.reward
    robot_model = physics.robot_model
    assert isinstance(robot_model, PointMassRobot) and robot_model._ctrl_slice is not None
    weights = reward.weights
    commands = task.reference.commands_at(0.0)  # a constant reference: the same at every time
    (_, _, pair_clearance), = check.pairs
    model = physics.model
    tendons = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{a}") for a in task.agents]
    masses, gains = quantities.diagonal_gains  # type: ignore[misc]  # kernel_support checked it
    return {
        "qpos": data.qpos, "qvel": data.qvel, "qfrc_spring": data.qfrc_spring, "sensordata": data.sensordata,
        "ctrl": data.ctrl, "warnings": data.warning.number,
        "robot_qpos": physics._robot_q_list[0], "robot_dofs": physics._robot_v_list[0],  # contiguous: checked
        "load_position_qpos": physics.load_position_qpos.start, "load_velocity_dofs": physics.load_velocity_dofs.start,
        "load_angular_velocity_dofs": physics.load_angular_velocity_dofs.start,
        "axis_sensor": physics.axis_sensor.start, "anchor_sensors": physics.anchor_sensors.start,
        "ctrl_start": robot_model._ctrl_slice.start, "warning_start": physics._bad_state_warnings.start,
        "half_timestep": physics._half_timestep,
        "agents": list(task.agents),
        "commands": [[float(x) for x in command] for command in commands],
        "observation_low": [low.tolist() for low, _ in task._bounds],
        "observation_high": [high.tolist() for _, high in task._bounds],
        "breaking": check.breaking, "pair_clearance": pair_clearance, "beam_reach": check.beam_reach,
        "beam_clearance": check.beam_clearance, "load_low": check.load_low, "load_high": check.load_high,
        "robot_low": check.robot_low, "robot_high": check.robot_high, "max_speed_sq": check.max_speed_sq,
        "max_angular_speed_sq": check.max_angular_speed_sq,
        "target_position": quantities.target_position, "target_axis": quantities.target_axis,
        "target_pitch": quantities.target_pitch, "target_yaw": quantities.target_yaw,
        "target_forces": quantities.target_forces, "target_robots": quantities.target_robots,
        "alignment": quantities.alignment, "offset": quantities.offset, "load_mass": quantities.load_mass,
        "load_inertia": quantities.load_inertia, "inverse_stiffness": quantities.inverse_stiffness,
        "gain_inertia": masses, "gain_stiffness": gains,
        "success_position": task._success_position, "success_attitude": task._success_attitude,
        "thrust_mass": [mass for _, mass, _ in robot_model._thrust_terms],
        "thrust_limit": [limit for _, _, limit in robot_model._thrust_terms], "gravity": GRAVITY,
        "team": float(reward.team), "w_position": weights.position, "w_attitude": weights.attitude,
        "w_effort": weights.effort, "w_tension_band": weights.tension_band, "w_storage": weights.storage,
        "band_low": [low for low, _ in reward.bands], "band_high": [high for _, high in reward.bands],
        "shared_keys": SHARED_INFO_KEYS, "agent_keys": AGENT_INFO_KEYS, "term_keys": TERM_NAMES,
        "reasons": [reason.value for reason in TerminationReason],
        # the batched env (finish_batch): the read-outs BatchedPhysics.readouts computes from the state
        "load_quaternion_qpos": physics.load_quaternion_qpos.start,
        "anchor_body": model.site_pos[physics.anchor_sites].ravel().tolist(),
        "cable_stiffness": model.tendon_stiffness[tendons].tolist(),
        "cable_rest_length": model.tendon_lengthspring[tendons, 1].tolist(),
        "batch_shared_keys": BATCH_SHARED_INFO_KEYS, "batch_term_keys": ["reward_term_" + n for n in TERM_NAMES],
    }


def make_step_kernel(task: CableTask, physics: CablePhysics) -> Tuple[Optional[Any], Optional[str]]:
    """``(kernel, None)`` for this task and physics, or ``(None, reason)`` when :func:`kernel_support`
    declines."""
    reason = kernel_support(task, physics)
    return (None, reason) if reason is not None else (StepKernel(kernel_parameters(task, physics)), None)
