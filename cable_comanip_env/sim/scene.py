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
* **Robots**: bodies ``master``/``slave`` on three slide joints each, the double integrator of
  eq. (2) realised as the paper's ideal position controller does: the body has a virtual mass
  ``ROBOT_VIRTUAL_MASS`` (gravity compensated with ``gravcomp``) and its motors' gear is that
  mass times the acceleration limit, so ``ctrl`` in [-1, 1] *is* the commanded acceleration
  divided by the limit. The cable's pull on the robot then changes its acceleration by
  ``t / ROBOT_VIRTUAL_MASS``: below 4e-11 m/s^2 for any unbroken cable (40 N), a position
  residual below 4e-8 m over a 40 s episode. That residual is the price of keeping the whole
  substep loop inside MuJoCo.

Sensors ``anchor_master_position``, ``anchor_slave_position`` (b_i) and ``load_axis``
(R_L e1) give the env's per-step read-outs in one array.

There are no floor and no contacts (all geoms have ``contype = conaffinity = 0``); clearances
are checked geometrically by the env. Every element has a name; read-outs resolve ids by name.
"""

from __future__ import annotations

import mujoco

from cable_comanip_env.core.params import AGENTS, GRAVITY, EnvConfig

ROBOT_VIRTUAL_MASS = 1.0e12  # kg; see the module docstring for the residual it leaves
_COLORS = {"master": "0.85 0.25 0.2 1", "slave": "0.2 0.45 0.85 1"}


def _vec(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def build_mjcf(config: EnvConfig) -> str:
    """The MJCF text of the scenario's model (the only place that writes MJCF)."""
    load, task = config.load, config.task
    d = load.anchor_offset
    robots_xml = []
    actuators_xml = []
    tendons_xml = []
    for agent, robot, cable in zip(AGENTS, config.robots, config.cables):
        joints = "".join(
            f'<joint name="{agent}_{axis}" type="slide" axis="{vec}"/>'
            for axis, vec in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))
        robots_xml.append(f"""
    <body name="{agent}" gravcomp="1">
      {joints}
      <inertial pos="0 0 0" mass="{ROBOT_VIRTUAL_MASS:.17g}" diaginertia="1 1 1"/>
      <geom name="{agent}_body" type="sphere" size="{robot.radius:.17g}" rgba="{_COLORS[agent]}"
            contype="0" conaffinity="0" mass="0"/>
      <site name="{agent}_attachment" size="0.01"/>
    </body>""")
        gear = ROBOT_VIRTUAL_MASS * robot.max_acceleration
        for axis in "xyz":
            actuators_xml.append(
                f'<motor name="{agent}_{axis}" joint="{agent}_{axis}" gear="{gear:.17g}" '
                f'ctrllimited="true" ctrlrange="-1 1"/>')
        tendons_xml.append(f"""
    <spatial name="cable_{agent}" stiffness="{cable.stiffness:.17g}" springlength="0 {cable.rest_length:.17g}"
             width="0.005" rgba="0.2 0.2 0.2 1">
      <site site="anchor_{agent}"/>
      <site site="{agent}_attachment"/>
    </spatial>""")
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
      <geom name="beam" type="capsule" fromto="{-d:.17g} 0 0 {d:.17g} 0 0" size="{load.radius:.17g}"
            rgba="0.8 0.7 0.3 1" contype="0" conaffinity="0" mass="0"/>
      <site name="anchor_master" pos="{d:.17g} 0 0" size="0.015"/>
      <site name="anchor_slave" pos="{-d:.17g} 0 0" size="0.015"/>
    </body>
  </worldbody>
  <tendon>{''.join(tendons_xml)}
  </tendon>
  <actuator>
    {chr(10).join('    ' + a for a in actuators_xml).strip()}
  </actuator>
  <sensor>
    <framepos name="anchor_master_position" objtype="site" objname="anchor_master"/>
    <framepos name="anchor_slave_position" objtype="site" objname="anchor_slave"/>
    <framexaxis name="load_axis" objtype="body" objname="load"/>
  </sensor>
</mujoco>
"""


def build_model(config: EnvConfig) -> mujoco.MjModel:
    """Compile the scenario's MuJoCo model."""
    return mujoco.MjModel.from_xml_string(build_mjcf(config))
