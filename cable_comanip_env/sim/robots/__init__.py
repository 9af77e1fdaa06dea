"""Robot models, selected by name (see :mod:`cable_comanip_env.sim.robots.base` for the interface).

``"double_integrator"`` (the default): the ideal robot of eq. (2),
:mod:`cable_comanip_env.sim.robots.point_mass`; ``"quadrotor"``: Table I's airframes flown by a
geometric controller, :mod:`cable_comanip_env.sim.robots.quadrotor`.
"""

from __future__ import annotations

from typing import Callable, Dict

from cable_comanip_env.sim.robots.base import RobotModel
from cable_comanip_env.sim.robots.point_mass import PointMassRobot
from cable_comanip_env.sim.robots.quadrotor import QuadrotorRobot

#: Robot model name -> constructor.
ROBOT_MODELS: Dict[str, Callable[[], RobotModel]] = {PointMassRobot.name: PointMassRobot,
                                                     QuadrotorRobot.name: QuadrotorRobot}
DEFAULT_ROBOT_MODEL = PointMassRobot.name


def make_robot_model(name: str = DEFAULT_ROBOT_MODEL) -> RobotModel:
    """A new robot model by name.

    Raises:
        ValueError: an unknown name (the message lists the known ones).
    """
    try:
        return ROBOT_MODELS[name]()
    except (KeyError, TypeError):
        raise ValueError(f"unknown robot model {str(name)[:60]!r}; expected one of {sorted(ROBOT_MODELS)}") from None


__all__ = ["DEFAULT_ROBOT_MODEL", "ROBOT_MODELS", "PointMassRobot", "QuadrotorRobot", "RobotModel", "make_robot_model"]
