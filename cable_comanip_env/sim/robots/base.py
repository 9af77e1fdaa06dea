"""The robot-model interface: what a kind of robot contributes to the scene and to a step.

A robot model owns three things, so that the env never branches on the robot kind:

* its **MJCF part**: the robot's body (with a site ``<agent>_attachment`` at the cable's
  attachment point, which is the robot's centre of mass) and its actuators;
* **how a commanded acceleration becomes ``ctrl``**: the agents command the acceleration u_Ri
  [m/s², world frame] divided by the robot's ``max_acceleration``; the model writes the matching
  MuJoCo controls;
* an optional **inner loop** run before every physics substep (a flight controller, say); a
  model without one (:attr:`RobotModel.has_inner_loop` False) lets all the substeps of a control
  period run inside one MuJoCo call;
* a **reset hook**, :meth:`RobotModel.reset`, to be called after the state was set (the
  controller's own state starts from the robots' state there);
* a **thrust read-out**, :meth:`RobotModel.thrusts`: each robot's thrust magnitude [N].

The translational state of every robot is a 3-vector position in ``qpos`` and a 3-vector
world-frame velocity in ``qvel`` (slide joints along the world axes, or a free joint's
translational part), at the addresses :meth:`RobotModel.state_addresses` names.
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import mujoco
import numpy as np

from cable_comanip_env.core.params import RobotParams


class RobotModel:
    """Base class of robot models; one instance serves every robot of a scene.

    Subclasses set :attr:`name` and implement :meth:`body_xml`, :meth:`actuator_xml`,
    :meth:`state_addresses`, :meth:`write_commands` and :meth:`thrusts`; a model with an inner
    loop sets :attr:`has_inner_loop` and implements :meth:`inner_loop` (and :meth:`reset` if the
    loop keeps a state of its own).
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
        """Take the commands of all robots for the next control period: write the matching
        MuJoCo controls into ``ctrl``, or keep them for the inner loop (which then writes ``ctrl``).

        Args:
            ctrl: ``MjData.ctrl``.
            commands: 3N floats, robot-major: the commanded accelerations of the N robots divided
                by their ``max_acceleration``, each already clipped to [-1, 1].
        """
        raise NotImplementedError

    def inner_loop(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Run before every physics substep (only when :attr:`has_inner_loop`)."""

    def run_substeps(self, model: mujoco.MjModel, data: mujoco.MjData, addresses: Tuple[int, int],
                     nstep: int) -> None:
        """`nstep` physics substeps, each after :meth:`inner_loop` (only when :attr:`has_inner_loop`):
        ``inner_loop``, ``mj_step2``, ``mj_step1`` per substep, so that the derived quantities are
        the final state's. A model may override it with one compiled call doing the same
        (`addresses`: the model's and the data's C addresses, :mod:`cable_comanip_env.sim.native`)."""
        for _ in range(nstep):
            self.inner_loop(model, data)
            mujoco.mj_step2(model, data)
            mujoco.mj_step1(model, data)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """The state in ``data`` was just set (and its derived quantities computed): restart
        whatever the model keeps between substeps from it. The physics calls it after every
        ``set_state``; it may adjust the robots' own state variables beyond position and velocity
        (an attitude, say), and then recomputes the derived quantities itself. Default: nothing."""

    def thrusts(self, model: mujoco.MjModel, data: mujoco.MjData, commands: Optional[np.ndarray] = None,
                cable_forces: Optional[np.ndarray] = None) -> List[float]:
        """Each robot's thrust magnitude [N], in agent order, for the current state and the last
        commands: what the robot's propulsion supplies (or, for an ideal robot, must supply) to
        realise its commanded acceleration against gravity and its cable's pull.

        Args:
            model, data: the simulation.
            commands: the last commands (3N normalised floats, as written), if the caller has them.
            cable_forces: the cable forces on the load f_i (3N floats, world), if the caller has them.
        """
        raise NotImplementedError
