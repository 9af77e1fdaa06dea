"""Disturbances of the plant: what acts on the system beyond the agents' commands.

Configured by the ``disturbances`` and ``randomization`` sections
(:mod:`cable_comanip_env.core.scenario_sections`; definitions, units and examples in
``docs/disturbances.md``). Every random draw uses the env's one generator, so a seeded episode
is reproducible. The default scenario has none: then :attr:`Disturbances.active` is False, the
env's step skips :meth:`Disturbances.actuate` and :meth:`Disturbances.apply`, and
:meth:`Disturbances.draw_episode` draws nothing (the generator is left as it was).

* **External wrench on the load** (world frame, at its centre of mass, through MuJoCo's
  ``xfrc_applied``): the constant ``load_force`` [N] and ``load_torque`` [N m], plus gusts.
  Gusts arrive as a Poisson process of rate ``gust_rate`` [1/s] (exponential inter-arrival
  times); each blows a constant force drawn N(0, ``gust_force``² I) [N] for ``gust_duration``
  [s]; overlapping gusts add. The wrench is held over each control period (zero-order hold):
  the period starting at t carries the gusts with arrival <= t < arrival + duration, so a gust
  whose duration is a whole number n of control periods acts for exactly n periods.
* **Actuation lag**: a first-order lag of time constant tau = ``actuation_lag`` [s] between the
  commanded and the applied normalised acceleration, discretised exactly for a command held
  over the control period T: ``applied_k = applied_(k-1) + (1 - exp(-T/tau)) (commanded_k -
  applied_(k-1))``, starting from ``applied = 0`` at a reset (the robots start at rest: zero
  acceleration). A unit step reaches ``1 - exp(-k T / tau)`` in its k-th period.
* **Randomisation** (``randomization``): at every reset, the load's mass (its inertia scaled by
  the same factor), each anchor's position in the load frame and each cable's stiffness are
  drawn uniformly around the configured (nominal) values and written into the compiled MuJoCo
  model for the episode, always from the nominal values (never compounding).

Draw order of :meth:`Disturbances.draw_episode` (each only when configured): load mass factor
(1 uniform), anchor offsets (N x 3 uniforms, robot-major), stiffness factors (N uniforms),
force-sensor bias (N x 3 standard normals), the first gust's arrival (1 exponential). Gusts then
draw, at each arrival, 3 standard normals (the force) and 1 exponential (the next arrival).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Iterable, List, Optional, Tuple

import mujoco
import numpy as np

from cable_comanip_env.core.params import EnvConfig, SystemModel
from cable_comanip_env.core.validation import ConfigError
from cable_comanip_env.sim.physics import CablePhysics

Vector3 = Tuple[float, float, float]


@dataclass(frozen=True)
class EpisodeDraw:
    """The random draws of one episode, made before anything is applied (a refused reset
    changes nothing).

    Attributes:
        plant: the episode's plant (the configured one unless randomised): load mass [kg],
            anchors in the load frame [m], cable stiffnesses [N/m].
        load_inertia: the episode's load inertia, diagonal in the load frame [kg m^2] (the
            configured one scaled by the drawn mass factor); None: the configured one.
        force_bias: per robot, the bias added to its measured cable force [N, world]: the
            constant ``disturbances.force_bias`` plus this episode's draw of
            ``force_bias_std``; None when there is no bias.
        first_gust: time of the first gust's arrival [s] (inf: no gusts).
    """

    plant: SystemModel
    load_inertia: Optional[Vector3] = None
    force_bias: Optional[Tuple[Vector3, ...]] = None
    first_gust: float = math.inf


def _vector(values: Iterable[Any]) -> Vector3:
    x, y, z = (float(v) for v in values)
    return x, y, z


def _corner_config(config: EnvConfig, mass_factor: float, stiffness_factor: float, anchor_shift: float) -> EnvConfig:
    """The config of one extreme of the randomisation (anchors pushed away from the CoM by
    ``anchor_shift`` per component)."""
    load = config.load
    anchors = {agent: _vector(row + anchor_shift * np.where(row >= 0.0, 1.0, -1.0))
               for agent, row in zip(config.agents, config.anchors_body)}
    new_load = dataclasses.replace(load, mass=load.mass * mass_factor,
                                   inertia=_vector(np.asarray(load.inertia) * mass_factor),
                                   anchors=anchors if anchor_shift > 0 else load.anchors)
    cables = tuple(dataclasses.replace(c, stiffness=c.stiffness * stiffness_factor) for c in config.cables)
    return config.replace(load=new_load, cables=cables)


def check_randomization(config: EnvConfig) -> None:
    """Refuse a randomisation whose extremes the config's own checks would refuse.

    Two corners bound what the checks depend on: the light, stiff load with the anchors farthest
    from the CoM (the cables' stability limit on the physics step, the motion per control
    period) and the heavy load on the softest cables (the start stretch).

    Raises:
        ConfigError: naming the randomisation and the failed check.
    """
    r = config.randomization
    if not r.enabled:
        return
    corners = (("lightest load, stiffest cables, farthest anchors", 1.0 - r.load_mass, 1.0 + r.stiffness, r.anchors),
               ("heaviest load, softest cables", 1.0 + r.load_mass, 1.0 - r.stiffness, 0.0))
    for what, mass_factor, stiffness_factor, shift in corners:
        try:
            _corner_config(config, mass_factor, stiffness_factor, shift)
        except ConfigError as error:
            raise ConfigError(f"randomization (load_mass={r.load_mass:g}, anchors={r.anchors:g} m, "
                              f"stiffness={r.stiffness:g}) reaches a plant the config refuses ({what}): "
                              f"{str(error)[:300]}") from None


class Disturbances:
    """The external wrench on the load, the actuation lag and the plant's randomisation.

    Args:
        config: the scenario.

    Raises:
        ConfigError: the randomisation reaches a plant the config's checks refuse
            (:func:`check_randomization`).
    """

    def __init__(self, config: EnvConfig):
        check_randomization(config)
        self.config = config
        self.plant = config.plant_model()
        params = config.disturbances
        self.period = config.task.control_period
        self.agents = tuple(config.agents)
        self.constant_force: Vector3 = params.load_force
        self.constant_torque: Vector3 = params.load_torque
        #: Whether gusts blow (a positive rate and a positive force).
        self.gusts_enabled = params.gust_rate > 0.0 and params.gust_force > 0.0
        self.gust_rate = params.gust_rate
        self.gust_force = params.gust_force
        self.gust_duration = params.gust_duration
        #: The lag's gain per control period, 1 - exp(-T / tau) (None: no lag).
        self.lag_gain: Optional[float] = (
            -math.expm1(-self.period / params.actuation_lag) if params.actuation_lag > 0.0 else None)
        self.has_wrench = self.gusts_enabled or any(self.constant_force) or any(self.constant_torque)
        #: Whether :meth:`actuate` and :meth:`apply` do anything (else the env skips them).
        self.active = self.has_wrench or self.lag_gain is not None
        self.randomization = config.randomization
        self.bias_constant = params.force_bias
        self.bias_std = params.force_bias_std
        self.has_bias = self.bias_std > 0.0 or any(self.bias_constant)
        # per-episode state
        self.applied: List[float] = [0.0] * (3 * len(self.agents))
        #: Gusts blowing now: (arrival [s], force (3,) [N]), oldest first.
        self.gusts: List[Tuple[float, Vector3]] = []
        #: Gusts that arrived in this episode so far.
        self.gust_count = 0
        self._next_gust = math.inf
        self._ids: Optional[Tuple[int, List[int], List[int]]] = None

    # ------------------------------------------------------------------ episode start
    def draw_episode(self, rng: np.random.Generator) -> EpisodeDraw:
        """Draw the episode's plant, sensor biases and first gust (in the module's draw order),
        without applying anything. Draws nothing when none of them is configured."""
        config, r = self.config, self.randomization
        plant = self.plant
        inertia = None
        if r.enabled:
            n = len(self.agents)
            mass_factor = 1.0 + r.load_mass * rng.uniform(-1.0, 1.0) if r.load_mass > 0 else 1.0
            anchors = plant.anchors_body
            if r.anchors > 0:
                anchors = anchors + r.anchors * rng.uniform(-1.0, 1.0, (n, 3))
            stiffness = np.array(plant.stiffness)
            if r.stiffness > 0:
                stiffness = stiffness * (1.0 + r.stiffness * rng.uniform(-1.0, 1.0, n))
            plant = dataclasses.replace(plant, load_mass=plant.load_mass * mass_factor,
                                        anchors=tuple(_vector(row) for row in anchors),
                                        stiffness=tuple(float(k) for k in stiffness))
            inertia = _vector(np.asarray(config.load.inertia) * mass_factor)
        bias = None
        if self.has_bias:
            values = np.broadcast_to(np.asarray(self.bias_constant), (len(self.agents), 3))
            if self.bias_std > 0:
                values = values + self.bias_std * rng.standard_normal((len(self.agents), 3))
            bias = tuple(_vector(row) for row in values)
        first_gust = rng.exponential(1.0 / self.gust_rate) if self.gusts_enabled else math.inf
        return EpisodeDraw(plant=plant, load_inertia=inertia, force_bias=bias, first_gust=float(first_gust))

    def begin_episode(self, draw: EpisodeDraw, physics: CablePhysics) -> None:
        """Apply the episode's draws: the plant into the MuJoCo model (when randomised; this
        overwrites ``physics.data``, so set the state afterwards), and restart the lag and the
        gusts. The load's wrench is written by :meth:`apply` (the state set after this clears
        ``xfrc_applied``)."""
        if self.randomization.enabled:
            self._write_plant(draw, physics)
        self.applied = [0.0] * (3 * len(self.agents))
        self.gusts = []
        self.gust_count = 0
        self._next_gust = draw.first_gust

    def _write_plant(self, draw: EpisodeDraw, physics: CablePhysics) -> None:
        model = physics.model
        if self._ids is None:
            name = mujoco.mj_name2id
            self._ids = (physics.load_body,
                         [name(model, mujoco.mjtObj.mjOBJ_SITE, f"anchor_{a}") for a in self.agents],
                         [name(model, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{a}") for a in self.agents])
        load, sites, tendons = self._ids
        plant = draw.plant
        model.body_mass[load] = plant.load_mass
        model.body_inertia[load] = self.config.load.inertia if draw.load_inertia is None else draw.load_inertia
        for site, anchor in zip(sites, plant.anchors):
            model.site_pos[site] = anchor
        for tendon, stiffness in zip(tendons, plant.stiffness):
            model.tendon_stiffness[tendon] = stiffness
        # The model's constants derived from these at compile time (subtree masses, dof_M0, the
        # inverse weights): recomputed as the compiler does, so the episode runs bit for bit like a
        # model compiled with the drawn values (a test). It uses `data` as scratch; the env sets
        # the start state right after.
        mujoco.mj_setConst(model, physics.data)

    # ------------------------------------------------------------------ per step
    def actuate(self, commands: List[float]) -> List[float]:
        """The commands that reach the robots (3N floats): through the actuation lag, if any."""
        gain = self.lag_gain
        if gain is None:
            return commands
        self.applied = applied = [a + gain * (c - a) for a, c in zip(self.applied, commands)]
        return applied

    def apply(self, physics: CablePhysics, rng: np.random.Generator, time: float) -> None:
        """Set the external wrench on the load for the control period starting at `time` [s]:
        the constant wrench plus the gusts blowing at `time` (new arrivals drawn from `rng`)."""
        if not self.has_wrench:
            return
        fx, fy, fz = self.constant_force
        if self.gusts_enabled:
            gusts = self.gusts
            while self._next_gust <= time:
                gusts.append((self._next_gust, _vector(self.gust_force * rng.standard_normal(3))))
                self.gust_count += 1
                self._next_gust += rng.exponential(1.0 / self.gust_rate)
            duration = self.gust_duration
            while gusts and gusts[0][0] + duration <= time:
                gusts.pop(0)
            for _, (gx, gy, gz) in gusts:
                fx, fy, fz = fx + gx, fy + gy, fz + gz
        tx, ty, tz = self.constant_torque
        physics.data.xfrc_applied[physics.load_body] = (fx, fy, fz, tx, ty, tz)

    def wrench(self, physics: CablePhysics) -> np.ndarray:
        """The external wrench on the load now, (force [N], torque [N m]) in the world frame, (6,)."""
        return physics.data.xfrc_applied[physics.load_body].copy()
