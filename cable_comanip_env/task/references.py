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

from typing import Dict, List, Mapping, Sequence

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

    def __init__(self, config: EnvConfig, blocks: Mapping[str, Sequence[str]]):
        #: The Theorem-1 equilibrium of the target (p̄_L, R̄_L, t_L, f̄_i, p̄_Ri, pi_Ai).
        self.target: Equilibrium = equilibrium(config)
        self.agents = tuple(config.agents)
        self._commands: Dict[str, List[float]] = {}
        for i, agent in enumerate(self.agents):
            values = {"forcing_input": self.target.forcing_inputs[i],
                      "expected_cable_force": self.target.cable_forces[i],
                      "target_position": self.target.robot_positions[i]}
            self._commands[agent] = [float(x) for name in blocks[agent] for x in values[name]]

    def commands(self, agent: str) -> List[float]:
        """The agent's command blocks as one flat list of floats (a copy)."""
        return list(self._commands[agent])
