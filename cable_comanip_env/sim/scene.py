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

There are no contacts (all geoms have ``contype = conaffinity = 0``); clearances are checked
geometrically by the env. Every element has a name; read-outs resolve ids by name.

**Looks** (rendering only; no mass, no joints, no contacts, so the physics is the same model):
a sky gradient, a floor plane with a 1 m grid: the workspace's bottom face
(``task.workspace_low``, at most 200 m across), a shadow-casting sun and a fill light, the thick cables (their
``rgba`` is rewritten by the renderer from the tension), and three mocap bodies the renderer
moves before each frame: ``target_ghost`` (a translucent green copy of the beam at the desired
pose) and ``equilibrium_<agent>`` (translucent spheres at the robots' Theorem-1 positions).
Cameras: ``overview`` (fixed in the world, looking at the origin), and ``side`` / ``top``, which
ride with the load (``mode="track"``: a constant world-frame offset from the load, a constant
orientation), so they keep the system framed anywhere in the workspace. The offscreen buffer is
:data:`MAX_FRAME_WIDTH` x :data:`MAX_FRAME_HEIGHT`, the largest frame the renderer allows.
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

import mujoco
import numpy as np

from cable_comanip_env.core.params import GRAVITY, EnvConfig
from cable_comanip_env.core.team_statics import beam_ends
from cable_comanip_env.core.validation import ConfigError
from cable_comanip_env.sim.robots import RobotModel, make_robot_model

_COLORS = ("0.85 0.25 0.2 1", "0.2 0.45 0.85 1")  # master red, slaves blue
_GHOST_RGBA = "0.2 0.9 0.35 0.3"  # the target beam: translucent green, unlike the beam's gold
#: Smallest radius a point load is drawn with [m] (a drawing property only; no contacts).
POINT_DRAWN_RADIUS = 0.04
#: Width the cables are drawn with [m] (tendon width is a drawing property only).
CABLE_WIDTH = 0.012
#: Largest frame (pixels) the offscreen buffer holds; the renderer refuses larger ones.
MAX_FRAME_WIDTH, MAX_FRAME_HEIGHT = 1920, 1080
#: Vertical field of view of every camera [deg] (MuJoCo's default).
FOVY = 45.0


def _vec(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def _load_shape_xml(config: EnvConfig, name: str, scale: float, rgba: str, extra: str) -> str:
    """The geom that draws the load (no mass, no contacts): the beam as a capsule between its two
    outermost anchors (the slave's to the master's for the paper's two), a plate as a disc of the
    anchors' largest horizontal reach and thickness 2 ``radius`` centred on the CoM, a point load as a
    sphere of ``radius`` (at least :data:`POINT_DRAWN_RADIUS`); `scale` widens it (the ghost's)."""
    load = config.load
    anchors = config.anchors_body
    size = scale * load.radius
    if load.shape == "beam":
        first, last = beam_ends(anchors)
        geometry = f'type="capsule" fromto="{_vec(anchors[last])} {_vec(anchors[first])}" size="{size:.17g}"'
    elif load.shape == "plate":
        reach = float(np.linalg.norm(anchors[:, :2], axis=1).max())
        geometry = f'type="cylinder" size="{reach + size - load.radius:.17g} {size:.17g}"'
    else:  # drawn at least 4 cm across so that a small point load shows in a frame
        geometry = f'type="sphere" size="{scale * max(load.radius, POINT_DRAWN_RADIUS):.17g}"'
    return f'<geom name="{name}" {geometry} rgba="{rgba}" contype="0" conaffinity="0" mass="0"{extra}/>'


def _looks(config: EnvConfig) -> Tuple[str, str, str]:
    """The visual-only MJCF: (assets, world elements, cameras riding with the load)."""
    low, high = config.task.workspace_low, config.task.workspace_high
    # The floor is the workspace's bottom face (at most 200 m across: a finite plane draws fast).
    floor_centre = f"{0.5 * (low[0] + high[0]):.6g} {0.5 * (low[1] + high[1]):.6g} {low[2]:.17g}"
    floor_size = f"{min(0.5 * (high[0] - low[0]), 100.0):.6g} {min(0.5 * (high[1] - low[1]), 100.0):.6g}"
    assets = """
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.08 0.1 0.16"
             width="256" height="1536"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.33 0.36" rgb2="0.26 0.29 0.32"
             mark="edge" markrgb="0.75 0.78 0.8" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>"""
    # The equilibrium markers and the ghost start at the origin; the renderer moves them.
    markers = "".join(
        f"""
    <body name="equilibrium_{agent}" mocap="true">
      <geom name="equilibrium_{agent}_marker" type="sphere" size="{1.25 * robot.radius:.17g}"
            rgba="{_COLORS[min(i, 1)][:-1]}0.3" contype="0" conaffinity="0" mass="0" group="1"/>
    </body>""" for i, (agent, robot) in enumerate(zip(config.agents, config.robots)))
    ghost = _load_shape_xml(config, "target_ghost_beam", 1.3, _GHOST_RGBA, ' group="1"')
    world = f"""
    <light name="fill" pos="0 0 4" dir="0 0 -1" directional="true" diffuse="0.25 0.25 0.25"
           specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="{floor_size} 1" pos="{floor_centre}" material="floor"
          contype="0" conaffinity="0" mass="0"/>
    <body name="target_ghost" mocap="true">
      {ghost}
    </body>{markers}"""
    # Cameras on the load: distance from the system's size (beam half-span plus a cable).
    anchors = config.anchors_body
    half_span = max(float(sum(x * x for x in a)) ** 0.5 for a in anchors) + max(c.rest_length for c in config.cables)
    distance = 1.25 * half_span / math.tan(math.radians(FOVY / 2.0))
    rise = 0.5 * max(c.rest_length for c in config.cables)  # the robots hang above the load
    cameras = f"""
      <camera name="side" mode="track" pos="0 {-distance:.6g} {rise:.6g}" xyaxes="1 0 0 0 0 1" fovy="{FOVY:g}"/>
      <camera name="top" mode="track" pos="0 0 {rise + distance:.6g}" xyaxes="1 0 0 0 1 0" fovy="{FOVY:g}"/>"""
    return assets, world, cameras


def build_mjcf(config: EnvConfig, robot_model: Optional[RobotModel] = None) -> str:
    """The MJCF text of the scenario's model (the only place that writes MJCF).

    Args:
        config: the scenario (the plant's parameters).
        robot_model: builds the robots' bodies and actuators; default the double integrator.
    """
    robot_model = robot_model or make_robot_model()
    load, task = config.load, config.task
    assets, looks, cameras = _looks(config)
    agents = config.agents
    shape_xml = _load_shape_xml(config, "beam", 1.0, "0.8 0.7 0.3 1", "")
    robots_xml = [robot_model.body_xml(agent, robot, _COLORS[min(i, 1)])
                  for i, (agent, robot) in enumerate(zip(agents, config.robots))]
    actuators_xml = [robot_model.actuator_xml(agent, robot) for agent, robot in zip(agents, config.robots)]
    tendons_xml = [f"""
    <spatial name="cable_{agent}" stiffness="{cable.stiffness:.17g}" springlength="0 {cable.rest_length:.17g}"
             width="{CABLE_WIDTH:g}" rgba="0.55 0.55 0.55 1">
      <site site="anchor_{agent}"/>
      <site site="{agent}_attachment"/>
    </spatial>""" for agent, cable in zip(agents, config.cables)]
    anchors_xml = "".join(f'\n      <site name="anchor_{agent}" pos="{_vec(anchor)}" size="0.015"/>'
                          for agent, anchor in zip(agents, config.anchors_body))
    anchor_sensors = "".join(f'\n    <framepos name="anchor_{agent}_position" objtype="site" objname="anchor_{agent}"/>'
                             for agent in agents)
    actuators = "\n".join("    " + line for block in actuators_xml for line in block.split("\n")).strip()
    return f"""<mujoco model="cable_comanip">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{task.physics_step:.17g}" gravity="0 0 {-GRAVITY:.17g}" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="{MAX_FRAME_WIDTH}" offheight="{MAX_FRAME_HEIGHT}" fovy="{FOVY:g}"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.35 0.35 0.35" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="200"/>
  </visual>{assets}
  <worldbody>
    <light name="sun" pos="0 0 8" dir="-0.1 0.1 -1" directional="true" castshadow="true"
           diffuse="0.6 0.6 0.6"/>
    <camera name="overview" pos="4.5 -4.5 3.5" xyaxes="1 1 0 -0.35 0.35 0.87" mode="fixed"/>{''.join(robots_xml)}
    <body name="load">
      <joint name="load_x" type="slide" axis="1 0 0"/>
      <joint name="load_y" type="slide" axis="0 1 0"/>
      <joint name="load_z" type="slide" axis="0 0 1"/>
      <joint name="load_rotation" type="ball" damping="{load.angular_damping:.17g}"/>
      <inertial pos="0 0 0" mass="{load.mass:.17g}" diaginertia="{_vec(load.inertia)}"/>
      {shape_xml}{anchors_xml}{cameras}
    </body>{looks}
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
