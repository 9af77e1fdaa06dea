"""Measurement models of the robots' onboard sensors.

What each robot's sensors make of its true measured blocks (observation indices 0-8: position
[m], velocity [m/s], cable force [N], world frame), in this order:

1. **Delays** (``disturbances.observation_delay``, ``disturbances.force_delay``, whole control
   periods k_o and k_f): the position and velocity are those of k_o steps ago, the cable force
   that of k_o + k_f steps ago. Ring buffers of past true blocks, filled with the episode's
   first measurement at a reset (so the first observations all repeat it).
2. **Force bias** (``disturbances.force_bias`` + the per-episode draw of ``force_bias_std``, one
   per robot, from :class:`~cable_comanip_env.task.disturbances.EpisodeDraw`): added to the
   (delayed) cable force [N, world].
3. **Noise** (``task.observation_noise``, standard deviations [m, m/s, N]; the tech report's
   "variances" of 0.005 m, 0.01 m/s and 0.01 N are read as standard deviations, their units
   being m, m/s and N): zero-mean Gaussian noise on every measured number, one draw of 9
   standard normals per agent in agent order at every observation.

Every draw comes from the env's one generator, so a seeded episode is reproducible. With none
of them configured :attr:`MeasurementModel.active` is False and the env skips the model.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Optional, Sequence

import numpy as np

from cable_comanip_env.core.params import EnvConfig

#: The measured blocks of an observation (3 numbers each), which the sensor models act on.
MEASURED_SIZE = 9
#: Where the cable force sits among the measured numbers.
FORCE = slice(6, 9)


class SensorState(NamedTuple):
    """What a measurement model carries from step to step for some copies (:meth:`MeasurementModel.save`)."""

    bias: Optional[np.ndarray]  # (n, R, 3) the episode's force bias [N], or None
    history: np.ndarray         # (L, n, R, 9) the delay buffers
    latest: np.ndarray          # (n,) each copy's newest slot
    empty: np.ndarray           # (n,) whether the next measurement fills the buffers


class MeasurementModel:
    """What the robots' sensors make of their true measured blocks (position, velocity, cable force).

    Delays, then the force bias, then Gaussian noise (see the module docstring), on the measured
    blocks of C copies at once: ``(C, R, 9)`` float32, the first nine numbers of each robot's
    observation. The single env is one copy; the batched env's copies each keep their own delay
    buffers and bias.

    Args:
        config: the scenario.
        agents: the agents, in robot order.
        copies: how many copies the model measures (1 for the single env).
    """

    def __init__(self, config: EnvConfig, agents: Sequence[str], copies: int = 1):
        noise = config.task.observation_noise
        disturbances = config.disturbances
        period = config.task.control_period
        self.enabled = noise.enabled
        self.agents = tuple(agents)
        n = len(self.agents)
        #: (R, 9): the standard deviation of each measured number of each robot (None: no noise).
        self.std: Optional[np.ndarray] = (
            np.repeat([[noise.position, noise.velocity, noise.force]], n, axis=0).repeat(3, axis=1)
            if noise.enabled else None)
        #: Steps of delay of the position and velocity (k_o) and of the cable force (k_o + k_f).
        self.observation_delay = disturbances.delay_steps("observation_delay", period)
        self.force_delay = self.observation_delay + disturbances.delay_steps("force_delay", period)
        self.delayed = self.force_delay > 0
        self.biased = disturbances.force_bias_std > 0.0 or any(disturbances.force_bias)
        #: Whether :meth:`apply` changes anything (else the env skips it).
        self.active = self.enabled or self.delayed or self.biased
        #: (C, R, 3) bias of each robot's measured cable force in this episode [N] (None: none).
        self.bias: Optional[np.ndarray] = None
        # (L, C, R, 9) past true blocks, L = k_o + k_f + 1; slot `_latest[c]` holds copy c's newest.
        self._history = np.zeros((self.force_delay + 1, copies, n, MEASURED_SIZE), dtype=np.float32)
        self._latest = np.zeros(copies, np.int64)
        self._empty = np.ones(copies, bool)

    def reset(self, draw: Any, rows: Optional[Sequence[int]] = None) -> None:
        """Start an episode of copies `rows` (default: all) with its draws (see
        :class:`~cable_comanip_env.task.disturbances.EpisodeDraw`): take its force bias and empty
        those copies' delay buffers (their next measurement fills them)."""
        where = slice(None) if rows is None else np.asarray(rows, dtype=np.int64)
        bias = getattr(draw, "force_bias", None)
        if bias is not None:
            if self.bias is None:
                self.bias = np.zeros(self._history.shape[1:3] + (3,))
            self.bias[where] = np.asarray(bias, dtype=float)
        self._empty[where] = True

    def save(self, rows: Sequence[int]) -> SensorState:
        """A copy of the episode state (bias, delay buffers) of copies `rows`, for :meth:`load`."""
        where = np.asarray(rows, dtype=np.int64)
        return SensorState(None if self.bias is None else self.bias[where].copy(), self._history[:, where].copy(),
                           self._latest[where].copy(), self._empty[where].copy())

    def load(self, rows: Sequence[int], saved: SensorState) -> None:
        """Give copies `rows` the episode state :meth:`save` took (of this model, or of another
        model of the same scenario: the batched env copies its template's after each reset)."""
        where = np.asarray(rows, dtype=np.int64)
        if saved.bias is not None:
            if self.bias is None:
                self.bias = np.zeros(self._history.shape[1:3] + (3,))
            self.bias[where] = saved.bias
        self._history[:, where] = saved.history
        self._latest[where] = saved.latest
        self._empty[where] = saved.empty

    def apply(self, measured: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Turn the true measured blocks (C, R, 9) float32 into the measured ones, in place: delay,
        then bias, then noise (one draw of R x 9 standard normals per copy, from its generator)."""
        if self.delayed:
            self._delay(measured)
        if self.bias is not None:
            measured[:, :, FORCE] += self.bias
        if self.std is None:
            return
        shape = self.std.shape
        normals = np.stack([rng.standard_normal(shape) for rng in rngs])
        measured += self.std * normals

    def _delay(self, measured: np.ndarray) -> None:
        history = self._history
        length = len(history)
        copies = np.arange(measured.shape[0])
        fresh = self._empty
        self._latest = np.where(fresh, 0, (self._latest + 1) % length)
        history[self._latest, copies] = measured
        if fresh.any():
            history[:, fresh] = measured[fresh]
            self._empty = np.zeros_like(fresh)
        old = history[(self._latest - self.observation_delay) % length, copies]
        older = history[(self._latest - self.force_delay) % length, copies]
        measured[:, :, :6] = old[:, :, :6]
        measured[:, :, FORCE] = older[:, :, FORCE]
