"""The robot-model interface: what a kind of robot contributes to the scene and to a step.

A robot model owns three things, so that the env never branches on the robot kind:

* its **MJCF part**: the robot's body (with a site ``<agent>_attachment`` at the cable's
  attachment point, which is the robot's centre of mass) and its actuators;
* **how a commanded acceleration becomes ``ctrl``**: the agents command the acceleration u_Ri
  [m/s², world frame] divided by the robot's ``max_acceleration``; the model writes the matching
  MuJoCo controls;
* an optional **inner loop** run before every physics substep (a flight controller, say); a
  model without one (:attr:`RobotModel.has_inner_loop` False) lets all the substeps of a control
  period run inside one MuJoCo call.

The translational state of every robot is a 3-vector position in ``qpos`` and a 3-vector
world-frame velocity in ``qvel`` (slide joints along the world axes, or a free joint's
translational part), at the addresses :meth:`RobotModel.state_addresses` names.
"""

from __future__ import annotations

from typing import Sequence, Tuple

import mujoco
import numpy as np

from cable_comanip_env.core.params import RobotParams


class RobotModel:
    """Base class of robot models; one instance serves every robot of a scene.

    Subclasses set :attr:`name` and implement :meth:`body_xml`, :meth:`actuator_xml`,
    :meth:`state_addresses` and :meth:`write_commands`; a model with an inner loop sets
    :attr:`has_inner_loop` and implements :meth:`inner_loop`.
    """

    #: The value of the config field that selects this model.
    name: str = ""
    #: Whether :meth:`inner_loop` must run before every physics substep.
    has_inner_loop: bool = False

    def body_xml(self, agent: str, robot: RobotParams, rgba: str) -> str:
        """The robot's ``<body>`` element (child of the worldbody), named ``agent``, with a site
        ``<agent>_attachment`` at its centre of mass."""
        raise NotImplementedError

    def actuator_xml(self, agent: str, robot: RobotParams) -> str:
        """The robot's actuator elements (children of ``<actuator>``), in ``ctrl`` order."""
        raise NotImplementedError

    def state_addresses(self, model: mujoco.MjModel, agent: str) -> Tuple[int, int]:
        """(qpos address, dof address) of the robot's position and world-frame linear velocity,
        3 contiguous numbers each."""
        raise NotImplementedError

    def bind(self, model: mujoco.MjModel, agents: Sequence[str], robots: Sequence[RobotParams]) -> None:
        """Resolve the model's ids once, by name, after compilation."""

    def write_commands(self, ctrl: np.ndarray, commands: Sequence[float]) -> None:
        """Write the commands of all robots into ``ctrl``.

        Args:
            ctrl: ``MjData.ctrl``.
            commands: 3N floats, robot-major: the commanded accelerations of the N robots divided
                by their ``max_acceleration``, each already clipped to [-1, 1].
        """
        raise NotImplementedError

    def inner_loop(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Run before every physics substep (only when :attr:`has_inner_loop`)."""
