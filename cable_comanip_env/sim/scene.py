"""The one MJCF builder: the MuJoCo model of two robots, two cables and the beam.

Model (world frame z up, SI units):

* **Load**: a rigid body ``load`` with mass m_L and diagonal inertia J_L, moved by three slide
  joints ``load_x/y/z`` (no damping: the paper's load has no translational damping) and a ball
  joint ``load_rotation`` whose damping is B_L (its velocity is w_L in the load frame, so the
  torque is exactly ``-B_L w_L``). Anchor sites ``anchor_master`` at Lb_1 = [d, 0, 0] and
  ``anchor_slave`` at Lb_2 = -Lb_1.
* **Cables**: spatial tendons ``cable_master``/``cable_slave`` from the anchor to the robot with
  ``stiffness = k_i`` and ``springlength = "0 l0_i"``: MuJoCo's dead-band spring exerts no force
  for lengths in [0, l0] and ``k (|l| - l0)`` beyond, exactly the unilateral spring of eq. (1).
* **Robots**: bodies named after their agents, built by the scene's robot model
  (:mod:`cable_comanip_env.sim.robots`; the default is the double integrator of eq. (2),
  :mod:`cable_comanip_env.sim.robots.point_mass`). Each has a site ``<agent>_attachment`` at its
  centre of mass, where its cable is attached.

Sensors ``anchor_master_position``, ``anchor_slave_position`` (b_i) and ``load_axis``
(R_L e1) give the env's per-step read-outs in one array.

There are no floor and no contacts (all geoms have ``contype = conaffinity = 0``); clearances
are checked geometrically by the env. Every element has a name; read-outs resolve ids by name.
"""

from __future__ import annotations

from typing import Optional

import mujoco

from cable_comanip_env.core.params import GRAVITY, EnvConfig
from cable_comanip_env.core.validation import ConfigError
from cable_comanip_env.sim.robots import RobotModel, make_robot_model

_COLORS = ("0.85 0.25 0.2 1", "0.2 0.45 0.85 1")  # master red, slaves blue


def _vec(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def build_mjcf(config: EnvConfig, robot_model: Optional[RobotModel] = None) -> str:
    """The MJCF text of the scenario's model (the only place that writes MJCF).

    Args:
        config: the scenario (the plant's parameters).
        robot_model: builds the robots' bodies and actuators; default the double integrator.
    """
    robot_model = robot_model or make_robot_model()
    load, task = config.load, config.task
    agents = config.agents
    # the beam is drawn from the slave's anchor to the master's
    beam = f"{_vec(load.anchors_body[1])} {_vec(load.anchors_body[0])}"
    robots_xml = [robot_model.body_xml(agent, robot, _COLORS[min(i, 1)])
                  for i, (agent, robot) in enumerate(zip(agents, config.robots))]
    actuators_xml = [robot_model.actuator_xml(agent, robot) for agent, robot in zip(agents, config.robots)]
    tendons_xml = [f"""
    <spatial name="cable_{agent}" stiffness="{cable.stiffness:.17g}" springlength="0 {cable.rest_length:.17g}"
             width="0.005" rgba="0.2 0.2 0.2 1">
      <site site="anchor_{agent}"/>
      <site site="{agent}_attachment"/>
    </spatial>""" for agent, cable in zip(agents, config.cables)]
    anchors_xml = "".join(f'\n      <site name="anchor_{agent}" pos="{_vec(anchor)}" size="0.015"/>'
                          for agent, anchor in zip(agents, load.anchors_body))
    anchor_sensors = "".join(f'\n    <framepos name="anchor_{agent}_position" objtype="site" objname="anchor_{agent}"/>'
                             for agent in agents)
    actuators = "\n".join("    " + line for block in actuators_xml for line in block.split("\n")).strip()
    return f"""<mujoco model="cable_comanip">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{task.physics_step:.17g}" gravity="0 0 {-GRAVITY:.17g}" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light name="sun" pos="0 0 8" dir="0 0 -1" directional="true"/>
    <camera name="overview" pos="4.5 -4.5 3.5" xyaxes="1 1 0 -0.35 0.35 0.87" mode="fixed"/>{''.join(robots_xml)}
    <body name="load">
      <joint name="load_x" type="slide" axis="1 0 0"/>
      <joint name="load_y" type="slide" axis="0 1 0"/>
      <joint name="load_z" type="slide" axis="0 0 1"/>
      <joint name="load_rotation" type="ball" damping="{load.angular_damping:.17g}"/>
      <inertial pos="0 0 0" mass="{load.mass:.17g}" diaginertia="{_vec(load.inertia)}"/>
      <geom name="beam" type="capsule" fromto="{beam}" size="{load.radius:.17g}"
            rgba="0.8 0.7 0.3 1" contype="0" conaffinity="0" mass="0"/>{anchors_xml}
    </body>
  </worldbody>
  <tendon>{''.join(tendons_xml)}
  </tendon>
  <actuator>
    {actuators}
  </actuator>
  <sensor>{anchor_sensors}
    <framexaxis name="load_axis" objtype="body" objname="load"/>
  </sensor>
</mujoco>
"""


def build_model(config: EnvConfig, robot_model: Optional[RobotModel] = None) -> mujoco.MjModel:
    """Compile the scenario's MuJoCo model.

    Raises:
        ConfigError: MuJoCo refused the model (its message is kept, after the scenario's name
            for it), for values the config's own checks let through.
    """
    try:
        return mujoco.MjModel.from_xml_string(build_mjcf(config, robot_model))
    except ValueError as error:
        raise ConfigError(f"MuJoCo could not compile the scenario's model: {str(error)[:300]}") from None
