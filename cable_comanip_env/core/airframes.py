"""Airframe presets of the rotor-level quadrotor (``robot_model = "quadrotor"``).

Plain Python (no NumPy, no MuJoCo; gravity from :mod:`cable_comanip_env.core.constants`).
A robot's ``airframe`` (its ``robots.<agent>`` section,
:class:`~cable_comanip_env.core.params.RobotParams`) names one of :data:`AIRFRAMES`; every rotor
field of that section left at ``None`` takes the preset's value, a field given a value overrides
it (``--set robots.slave.thrust_to_weight=1.7`` with any airframe). The robot's ``mass`` and
``inertia`` stay the section's own (Table I in the paper's scenarios): the two robots of the paper
differ in mass, so a preset cannot hold one mass. The airframes that are a vehicle of their own
state its mass and inertia (:attr:`Airframe.mass`, :attr:`Airframe.inertia`), and
:func:`airframe_robot` gives the section entries that fly that vehicle whole.

Conventions (:mod:`cable_comanip_env.sim.robots.quadrotor`): four rotors in the body's x-y plane
at ``arm_length`` from the centre of mass, each pushing along body z with its thrust T_k [N] and
turning the body about z with its reaction torque ``±torque_coefficient T_k`` [N m]
(``torque_coefficient`` = k_m / k_f [m], the drag-torque coefficient over the thrust coefficient:
the rotor's thrust is the model's state, so k_f alone only converts it to a rotor speed); each
rotor's thrust is clamped to [0, T_max / 4] with T_max = ``thrust_to_weight`` m g; a first-order
motor takes the commanded thrust with the time constant ``motor_time_constant_up`` [s] when it
rises and ``motor_time_constant_down`` when it falls (0: instant); ``body_drag`` c_d [N s/m] is a
linear drag force -c_d v on the body, v its world-frame velocity.

Sources of the numbers (docs/quadrotor.md has the table):

* ``paper``: Tognon et al., RA-L 2018, Table I gives the masses (1.02 kg, 0.993 kg) and the
  inertia (0.015 I3 kg m²) but no rotor data. Thrust-to-weight 4: the hovers of the paper's
  equilibria need 1.4-1.5 m g, and 4 leaves the commanded accelerations of the admittance
  baseline room without saturating; with 0.2 m arms in an X it gives about the ±3 N m of roll
  and pitch torque the previous (torque-level) model allowed. No data on motors or drag: instant motors, no
  drag, the reaction-torque ratio of the hummingbird (0.016 m). Flown with the clamps on, it is
  today's torque-level model wherever no rotor saturates.
* ``paper_fig8``: the ``paper`` airframe with thrust-to-weight 1.65, the limit the paper's Fig. 8
  implies: the closed form of :mod:`cable_comanip_env.core.thrust_limits` puts the slave's loss of
  rest at Dm* = 1.304 for 1.65 in the ``mass_sensitivity`` experiment's setup (1.291 at the paper
  scenario's target; 1.18 at 1.6, 1.51 at 1.75), where Fig. 8 shows the instability (past
  Dm ~ 1.3). For the slave: ``--set robots.slave.airframe=paper_fig8``.
* ``hummingbird``: the AscTec Hummingbird of RotorS (ethz-asl/rotors_simulator,
  ``rotors_description/urdf/hummingbird.xacro``, after Wang et al., "Novel dynamic inversion
  architecture design for quadrocopter control"): mass 0.68 kg, inertia (0.007, 0.007, 0.012)
  kg m², + layout, arm 0.17 m, motor constant k_f = 8.54858e-6 N s², moment constant 0.016 m,
  time constants 0.0125 s up and 0.025 s down, at most 838 rad/s: T_max = 4 k_f 838² = 24.0 N,
  thrust-to-weight 24.0 / (0.68 g) = 3.60; body drag 4 ω_hover c_rd = 0.1425 N s/m from its
  rotor drag coefficient c_rd = 8.06428e-5 N s/m per rad/s at the hover speed
  ω_hover = sqrt(0.68 g / (4 k_f)) = 441.7 rad/s (RotorS applies it across the rotor axis only;
  here on every axis).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Dict, Optional, Tuple

from cable_comanip_env.core.constants import GRAVITY

#: The rotor layouts: "x" puts the rotors at ±45° and ±135° from body x, "+" on the body axes.
LAYOUTS = ("x", "+")
#: The fields of a robot's section that an airframe preset supplies when they are ``None``.
ROTOR_FIELDS = ("thrust_to_weight", "layout", "arm_length", "torque_coefficient", "motor_time_constant_up",
                "motor_time_constant_down", "body_drag")


@dataclass(frozen=True)
class Airframe:
    """A quadrotor's rotor-level parameters (see the module docstring for their meaning).

    Attributes:
        name: the preset's name, or the name of the preset a robot's section started from.
        thrust_to_weight: T_max / (m g), all four rotors together (each: T_max / 4).
        layout: ``"x"`` or ``"+"``.
        arm_length: distance of a rotor's axis from the centre of mass [m].
        torque_coefficient: reaction torque about body z per newton of thrust [m].
        motor_time_constant_up, motor_time_constant_down: the motors' first-order time constants
            for a rising and a falling thrust [s] (0: instant).
        body_drag: c_d of the linear drag force -c_d v [N s/m].
        mass, inertia: the vehicle's own mass [kg] and diagonal inertia [kg m²], None for an
            airframe that flies the section's mass and inertia (``paper``).
        source: where the numbers come from.
    """

    name: str
    thrust_to_weight: float
    layout: str
    arm_length: float
    torque_coefficient: float
    motor_time_constant_up: float
    motor_time_constant_down: float
    body_drag: float
    mass: Optional[float] = None
    inertia: Optional[Tuple[float, float, float]] = None
    source: str = ""


_PAPER = Airframe("paper", 4.0, "x", 0.2, 0.016, 0.0, 0.0, 0.0,
                  source="Tognon et al. 2018, Table I (masses, inertia); thrust-to-weight, arms and rotors assumed")
_HUMMINGBIRD_KF, _HUMMINGBIRD_MAX_SPEED, _HUMMINGBIRD_MASS = 8.54858e-6, 838.0, 0.68
_HOVER_SPEED = math.sqrt(_HUMMINGBIRD_MASS * GRAVITY / (4.0 * _HUMMINGBIRD_KF))
#: The presets by name (module docstring).
AIRFRAMES: Dict[str, Airframe] = {
    "paper": _PAPER,
    "paper_fig8": dataclasses.replace(_PAPER, name="paper_fig8", thrust_to_weight=1.65,
                                      source="paper with the thrust limit of Fig. 8 (Dm* = 1.304)"),
    "hummingbird": Airframe(
        "hummingbird",
        thrust_to_weight=4.0 * _HUMMINGBIRD_KF * _HUMMINGBIRD_MAX_SPEED ** 2 / (_HUMMINGBIRD_MASS * GRAVITY),
        layout="+", arm_length=0.17, torque_coefficient=0.016, motor_time_constant_up=0.0125,
        motor_time_constant_down=0.025, body_drag=4.0 * _HOVER_SPEED * 8.06428e-5, mass=_HUMMINGBIRD_MASS,
        inertia=(0.007, 0.007, 0.012), source="RotorS hummingbird.xacro (ethz-asl/rotors_simulator)"),
}
#: The airframe of a robot section that names none.
DEFAULT_AIRFRAME = "paper"


def resolve_airframe(name: str, overrides: Dict[str, Any]) -> Airframe:
    """The preset `name` with the fields of `overrides` that are not None (keys of :data:`ROTOR_FIELDS`)."""
    given = {key: value for key, value in overrides.items() if value is not None}
    return dataclasses.replace(AIRFRAMES[name], **given) if given else AIRFRAMES[name]


def airframe_robot(name: str) -> Dict[str, Any]:
    """The entries of a ``robots.<agent>`` section that fly airframe `name` whole: the name, and its
    own mass and inertia if it has them (``robots={"master": airframe_robot("hummingbird")}``)."""
    airframe = AIRFRAMES[name]
    entries: Dict[str, Any] = {"airframe": name}
    if airframe.mass is not None:
        entries["mass"] = airframe.mass
    if airframe.inertia is not None:
        entries["inertia"] = list(airframe.inertia)
    return entries
