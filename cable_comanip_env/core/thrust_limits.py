"""The thrust each robot needs at rest, and the believed load mass beyond which it runs out.

Plain NumPy (no MuJoCo). Conventions of :mod:`cable_comanip_env.core.statics`: world frame z up,
gravity ``-g e3``; ``f_i`` is the force of cable i on the load, the force on robot i is ``-f_i``;
robot 0 is the master (virtual stiffness), robot 1 the slave (zero stiffness).

**The rest under a wrong believed load mass.** Let the controller believe the load's mass is
``Dm m_L`` (the ``controller.load.mass`` of a scenario; ``Dm`` the mass ratio). Theorem 1 with
that belief gives the slave's force command ``f̂_2 = (Dm m_L g / 2) e3 - t_L R̄ e1``. The slave
has no stiffness, so at any rest its cable pulls exactly its command: ``f_2 = f̂_2``. The load's
force balance then fixes the master's cable, ``f_1 = m_L g e3 - f̂_2``, whatever attitude the
load settles at (the master's stiffness places it). A robot at rest cancels its weight and its
cable's pull, so its thrust is

    T_1(Dm) = |(m_R1 + m_L (1 - Dm / 2)) g e3 + t_L R̄ e1|,
    T_2(Dm) = |(m_R2 + Dm m_L / 2) g e3 - t_L R̄ e1|.

With ideal robots that rest exists and is reached for every ``Dm > 0`` (it is Theorem 1's
equilibrium of another attitude with a positive internal force). A quadrotor whose thrust is
limited to ``T_max,i`` cannot hold it once ``T_i(Dm) > T_max,i``: the slave's thrust grows with
``Dm`` (the rest is lost above a threshold), the master's shrinks with it (lost below one).
Solving ``T_i = T_max,i`` with ``R̄ e1 = a`` (``a_z`` its vertical part, ``|a_h|`` the length of
its horizontal part):

    Dm*_slave  = 2 (sqrt(T_max,2² - t_L² |a_h|²) + t_L a_z - m_R2 g) / (m_L g),
    Dm*_master = 2 ((m_R1 + m_L) g + t_L a_z - sqrt(T_max,1² - t_L² |a_h|²)) / (m_L g).

The rest is held for ``Dm*_master < Dm < Dm*_slave``. For the paper's scenario (t_L = 1.5 N,
pitch π/8, yaw π/7, Table I's masses) a slave thrust-to-weight of 1.75 puts ``Dm*_slave`` at
1.51 and 1.6 at 1.18; the default 4 puts both thresholds far outside the paper's sweep.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional, Tuple

import numpy as np

from cable_comanip_env.core.frames import E3, rotation_from_rpy
from cable_comanip_env.core.params import GRAVITY, EnvConfig
from cable_comanip_env.core.statics import equilibrium


class RestThrusts(NamedTuple):
    """The thrusts [N] the master and the slave need at rest, and their limits [N]."""

    master: float
    slave: float
    master_limit: float
    slave_limit: float


class MassThresholds(NamedTuple):
    """The believed-mass ratios between which both robots' rest thrusts are within their limits.

    ``low``: below it the master's thrust runs out (None: at no positive ratio). ``high``: above it
    the slave's does (None: no limit reached at any ratio, which cannot happen for a finite limit).
    """

    low: Optional[float]
    high: Optional[float]


def _check_two_robots(config: EnvConfig) -> None:
    if len(config.agents) != 2:
        raise ValueError(f"the thrust criterion is the master-slave beam's (two robots); got {len(config.agents)}")


def _thrust_limits(config: EnvConfig) -> Tuple[float, float]:
    """T_max = ``thrust_to_weight`` m_Ri g [N] of the master and the slave (each robot's airframe's
    unless its section sets it: :attr:`~cable_comanip_env.core.params.RobotParams.rotors`)."""
    master, slave = (robot.rotors.thrust_to_weight * robot.mass * GRAVITY for robot in config.robots)
    return master, slave


def rest_thrusts(config: EnvConfig, mass_ratio: float) -> RestThrusts:
    """Each robot's thrust [N] at the rest the controller reaches when it believes the load's
    mass is ``mass_ratio`` times the true one (module docstring), with the robots' limits
    ``thrust_to_weight m_Ri g`` [N].

    The slave's command is Theorem 1's (:func:`~cable_comanip_env.core.statics.equilibrium` of the
    believed system); the master's cable is what the load's balance leaves.

    Raises:
        ValueError: a mass ratio that is not a positive finite number, or not two robots.
    """
    _check_two_robots(config)
    if isinstance(mass_ratio, bool) or not (isinstance(mass_ratio, (int, float)) and math.isfinite(mass_ratio)
                                            and mass_ratio > 0.0):
        raise ValueError(f"mass_ratio={mass_ratio!r} must be a positive finite number")
    plant = config.plant_model()
    believed = dataclasses.replace(plant, load_mass=mass_ratio * plant.load_mass)
    slave_force = equilibrium(config, model=believed).cable_forces[1]   # f̂_2 on the load
    master_force = plant.load_mass * GRAVITY * E3 - slave_force          # f_1 by the load's balance
    master, slave = config.robots
    master_limit, slave_limit = _thrust_limits(config)
    return RestThrusts(master=float(np.linalg.norm(master.mass * GRAVITY * E3 + master_force)),
                       slave=float(np.linalg.norm(slave.mass * GRAVITY * E3 + slave_force)),
                       master_limit=master_limit, slave_limit=slave_limit)


def mass_thresholds(config: EnvConfig) -> MassThresholds:
    """The believed-mass ratios ``Dm*_master`` and ``Dm*_slave`` of the module docstring, where a
    robot's rest thrust reaches its limit.

    Raises:
        ValueError: not two robots, or a limit below the horizontal part of the internal force
            (no rest at any ratio: the limit cannot even hold t_L sideways).
    """
    _check_two_robots(config)
    m_load, t_l = config.load.mass, config.task.internal_force
    axis = rotation_from_rpy(config.task.target_rpy)[:, 0]  # R̄ e1
    a_z, sideways = float(axis[2]), abs(t_l * math.hypot(float(axis[0]), float(axis[1])))
    reach = []
    for limit in _thrust_limits(config):
        if limit <= sideways:
            raise ValueError(f"a thrust limit of {limit:.6g} N cannot hold the internal force's horizontal part "
                             f"{sideways:.6g} N at any believed mass")
        reach.append(math.sqrt(limit * limit - sideways * sideways))
    master, slave = config.robots
    weight = m_load * GRAVITY
    high = 2.0 * (reach[1] + t_l * a_z - slave.mass * GRAVITY) / weight
    low = 2.0 * ((master.mass + m_load) * GRAVITY + t_l * a_z - reach[0]) / weight
    return MassThresholds(low=low if low > 0.0 else None, high=high if high > 0.0 else None)
