"""Why an episode terminates (failures only; the time limit truncates, it never terminates).

The checks themselves are :func:`cable_comanip_env.task.kernels.termination_checks` (one
implementation for every env); this module names their outcomes.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from cable_comanip_env.task.kernels import CHECK_ORDER


class TerminationReason(str, Enum):
    """Values of ``infos[agent]["termination_reason"]``."""

    NON_FINITE_STATE = "non_finite_state"
    ROBOT_COLLISION = "robot_collision"
    ROBOT_HIT_BEAM = "robot_hit_beam"
    CABLE_BROKEN = "cable_broken"
    LOAD_LEFT_WORKSPACE = "load_left_workspace"
    ROBOT_LEFT_WORKSPACE = "robot_left_workspace"
    OVERSPEED = "overspeed"


#: The termination reasons by code: ``infos[agent]["termination_code"]`` of numeric infos
#: (``info_format="numeric"``) indexes this tuple. Code 0, ``"none"``, means not terminated.
TERMINATION_REASONS = ("none",) + tuple(reason.value for reason in TerminationReason)
#: The code of a diverged simulation (MuJoCo reset its data, or V is not finite).
NON_FINITE_CODE = TERMINATION_REASONS.index(TerminationReason.NON_FINITE_STATE.value)
#: The termination code of each outcome of ``kernels.termination_checks`` (0: none, then
#: ``kernels.CHECK_ORDER``): ``CHECK_CODES[check]`` is the code.
CHECK_CODES = np.array([0] + [TERMINATION_REASONS.index(name) for name in CHECK_ORDER], dtype=np.int64)
CHECK_CODES.setflags(write=False)
