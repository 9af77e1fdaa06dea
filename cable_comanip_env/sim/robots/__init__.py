"""Robot models, selected by name (see :mod:`cable_comanip_env.sim.robots.base` for the interface)."""

from __future__ import annotations

from typing import Callable, Dict

from cable_comanip_env.sim.robots.base import RobotModel
from cable_comanip_env.sim.robots.point_mass import PointMassRobot

#: Robot model name -> constructor.
ROBOT_MODELS: Dict[str, Callable[[], RobotModel]] = {PointMassRobot.name: PointMassRobot}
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


__all__ = ["DEFAULT_ROBOT_MODEL", "ROBOT_MODELS", "RobotModel", "make_robot_model"]
