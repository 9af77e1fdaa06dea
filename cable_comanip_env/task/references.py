"""The pre-mission commands each robot receives: the reference the team regulates to.

The commands come from Theorem 1 applied to the desired load pose and internal force, using the
system *as the controller believes it to be* (the nominal model; today the plant itself):

* ``forcing_input`` pi_Ai = K_Ai p̄_Ri + f̄_i (eq. 8),
* ``expected_cable_force`` f̄_i (eqs. 6-7),
* ``target_position`` p̄_Ri (eq. 7; the master's, and the slave's only with
  ``task.slave_knows_target_position``).

:class:`ConstantReference` holds them fixed for the episode, as in the paper's regulation
experiments; a time-varying reference (a transport trajectory) provides the same blocks as a
function of time.
"""

from __future__ import annotations

from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.statics import Equilibrium, equilibrium


class ConstantReference:
    """The constant pre-mission commands of the task's target pose.

    Args:
        config: the controller's model of the system and the task's target and internal force.
        blocks: per agent, the names of its command blocks in observation order.

    Raises:
        SingularEquilibriumError: the internal force makes some desired cable force zero.
    """

    #: Whether the commands change during an episode.
    moving = False

    def __init__(self, config: EnvConfig, blocks: Mapping[str, Sequence[str]]):
        #: The Theorem-1 equilibrium of the target (p̄_L, R̄_L, t_L, f̄_i, p̄_Ri, pi_Ai), computed
        #: from the controller's model of the system.
        self.target: Equilibrium = equilibrium(config, model=config.controller_model())
        self.agents = tuple(config.agents)
        self._commands: Dict[str, List[float]] = {}
        for i, agent in enumerate(self.agents):
            values = {"forcing_input": self.target.forcing_inputs[i],
                      "expected_cable_force": self.target.cable_forces[i],
                      "target_position": self.target.robot_positions[i]}
            self._commands[agent] = [float(x) for name in blocks[agent] for x in values[name]]
        self._ordered = [self._commands[agent] for agent in self.agents]

    def commands(self, agent: str) -> List[float]:
        """The agent's command blocks as one flat list of floats (a copy)."""
        return list(self._commands[agent])

    def commands_at(self, time: float) -> List[List[float]]:
        """Every agent's command blocks at `time` [s], in agent order (not to be modified)."""
        return self._ordered

    def reference_errors(self, load_position: Sequence[float], load_axis: Sequence[float],
                         time: float) -> Optional[Tuple[float, float]]:
        """Position [m] and attitude [rad] errors to the reference pose at `time`, or None when
        the reference is the target itself (the errors to the target apply)."""
        return None

    def reset(self) -> None:
        """Start an episode (the reference starts over)."""


def make_reference(config: EnvConfig, blocks: Mapping[str, Sequence[str]]) -> ConstantReference:
    """The scenario's reference: constant commands of the target pose."""
    return ConstantReference(config, blocks)
