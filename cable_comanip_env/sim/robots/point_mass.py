"""The ideal robot: a position-controlled vehicle that is a double integrator, eq. (2).

``d²p_Ri/dt² = u_Ri``. The body rides on three slide joints along the world axes, with a
virtual mass :data:`ROBOT_VIRTUAL_MASS` whose weight is compensated (``gravcomp``); its motors'
gear is that mass times the acceleration limit, so ``ctrl`` in [-1, 1] *is* the commanded
acceleration divided by the limit. The cable's pull on the robot then changes its acceleration
by ``t / ROBOT_VIRTUAL_MASS``: below 4e-11 m/s² for any unbroken cable (40 N), a position
residual below 4e-8 m over a 40 s episode. That residual is the price of keeping the whole
substep loop inside one MuJoCo call (no inner loop). ``mass`` and ``inertia`` of the robot's
parameters are the airframe's and are not used by the dynamics; :meth:`PointMassRobot.thrusts`
uses ``mass`` to report the thrust a real robot of that mass would need.
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import mujoco
import numpy as np
from numba import njit

from cable_comanip_env.core.params import GRAVITY, RobotParams
from cable_comanip_env.sim.robots.base import RobotModel

ROBOT_VIRTUAL_MASS = 1.0e12  # kg; see the module docstring for the residual it leaves
_AXES = (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1"))


class PointMassRobot(RobotModel):
    """``robot_model = "double_integrator"``: eq. (2) realised as the paper's ideal position controller."""

    name = "double_integrator"
    has_inner_loop = False

    def __init__(self) -> None:
        self._ctrl_slice: Optional[slice] = None
        # Each robot's dof address, m_Ri u_max,i [N] and weight m_Ri g [N], for thrusts().
        self._dofs: List[int] = []
        self._scale = self._weight = np.zeros(0)

    def body_xml(self, agent: str, robot: RobotParams, rgba: str) -> str:
        # Looks only: a sphere of the robot's radius (its clearance) in the agent's colour and a
        # translucent rotor disc of twice the radius, so it reads as a vehicle from a distance.
        joints = "".join(f'<joint name="{agent}_{axis}" type="slide" axis="{vector}"/>' for axis, vector in _AXES)
        return f"""
    <body name="{agent}" gravcomp="1">
      {joints}
      <inertial pos="0 0 0" mass="{ROBOT_VIRTUAL_MASS:.17g}" diaginertia="1 1 1"/>
      <geom name="{agent}_body" type="sphere" size="{robot.radius:.17g}" rgba="{rgba}"
            contype="0" conaffinity="0" mass="0"/>
      <geom name="{agent}_disc" type="cylinder" size="{2.0 * robot.radius:.17g} {0.08 * robot.radius:.17g}"
            rgba="0.15 0.15 0.15 0.45" contype="0" conaffinity="0" mass="0"/>
      <site name="{agent}_attachment" size="0.01"/>
    </body>"""

    def actuator_xml(self, agent: str, robot: RobotParams) -> str:
        gear = ROBOT_VIRTUAL_MASS * robot.max_acceleration
        return "\n".join(f'<motor name="{agent}_{axis}" joint="{agent}_{axis}" gear="{gear:.17g}" '
                         f'ctrllimited="true" ctrlrange="-1 1"/>' for axis, _ in _AXES)

    def state_addresses(self, model: mujoco.MjModel, agent: str) -> Tuple[int, int]:
        joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{agent}_{axis}") for axis, _ in _AXES]
        qpos = [int(model.jnt_qposadr[j]) for j in joints]
        dofs = [int(model.jnt_dofadr[j]) for j in joints]
        if qpos != list(range(qpos[0], qpos[0] + 3)) or dofs != list(range(dofs[0], dofs[0] + 3)):
            raise ValueError(f"the slide joints of {agent!r} are not contiguous in qpos/qvel")
        return qpos[0], dofs[0]

    def bind(self, model: mujoco.MjModel, agents: Sequence[str], robots: Sequence[RobotParams]) -> None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{agent}_{axis}")
               for agent in agents for axis, _ in _AXES]
        if ids != list(range(ids[0], ids[0] + len(ids))):
            raise ValueError("the robots' actuators must be contiguous, robot-major, x y z")
        self._ctrl_slice = slice(ids[0], ids[0] + len(ids))
        self._dofs = [self.state_addresses(model, agent)[1] for agent in agents]
        self._scale = np.array([robot.mass * robot.max_acceleration for robot in robots])
        self._weight = np.array([robot.mass * GRAVITY for robot in robots])

    def write_commands(self, ctrl: np.ndarray, commands: Sequence[float]) -> None:
        # ctrl is the normalised acceleration itself (gear = virtual mass x limit).
        ctrl[self._ctrl_slice] = commands

    def thrusts(self, model: mujoco.MjModel, data: mujoco.MjData, commands: Optional[np.ndarray] = None,
                cable_forces: Optional[np.ndarray] = None) -> List[float]:
        """The thrust [N] a robot of the configured mass needs: |m_Ri (u_i + g e3) + f_i| (:func:`ideal_thrusts`).

        u_i is the commanded acceleration (the commands (R, 3), or ``ctrl``, times the limit, clamped
        as MuJoCo does) and f_i the cable force on the load (R, 3) (the robot feels -f_i, so its
        thrust must also supply f_i); both are read from ``data`` unless given.
        """
        if commands is None:
            commands = np.clip(data.ctrl[self._ctrl_slice], -1.0, 1.0)
        if cable_forces is None:  # the cable's pull on each robot, -f_i, at its dofs
            cable_forces = -np.array([data.qfrc_spring[dof:dof + 3] for dof in self._dofs])
        actions = np.asarray(commands, dtype=np.float64).reshape(1, -1, 3)
        forces = np.asarray(cable_forces, dtype=np.float64).reshape(1, -1, 3)
        out = np.empty((1, actions.shape[1]))
        ideal_thrusts(actions, forces, self._scale, self._weight, out)
        return out[0].tolist()


@njit(cache=True, nogil=True, inline="always")  # per robot in task.kernels.evaluate: see its _inline
def ideal_thrust(scale, weight, a0, a1, a2, f0, f1, f2):
    """|m_R a u_max + f + m_R g e3| [N]: the thrust an ideal robot of mass m_R needs for its clipped
    normalised command a = (a0, a1, a2) against its cable force f = (f0, f1, f2) [N]; ``scale`` is
    m_R u_max [N], ``weight`` m_R g [N]."""
    fx = scale * a0 + f0
    fy = scale * a1 + f1
    fz = scale * a2 + weight + f2
    return math.sqrt(fx * fx + fy * fy + fz * fz)


@njit(cache=True, nogil=True)
def ideal_thrusts(actions, cable_forces, scale, weight, out):
    """:func:`ideal_thrust` of every robot of every copy into out (C, R): commands a_i (C, R, 3),
    cable forces f_i (C, R, 3) [N]; ``scale`` (R,) is m_Ri u_max,i [N], ``weight`` (R,) m_Ri g [N]."""
    copies, robots = actions.shape[0], actions.shape[1]
    for c in range(copies):
        for i in range(robots):
            out[c, i] = ideal_thrust(scale[i], weight[i], actions[c, i, 0], actions[c, i, 1], actions[c, i, 2],
                                     cable_forces[c, i, 0], cable_forces[c, i, 1], cable_forces[c, i, 2])
