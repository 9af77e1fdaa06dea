"""``thrust_cost`` (RA-L 2018 VII-B, Fig 11): the extra thrust an internal force costs.

Delta f_R(t_L) = (f_R(t_L) - f_R(0)) / f_R(0), with f_R the sum of both robots' steady thrusts
at the paper's target pose ([0.3, 0.3, 0.2] m, pitch pi/8, yaw pi/7). Each run starts at rest at
the equilibrium of the target pose (``start_position`` = the target) and the thrust is averaged
over the last 5 s. The measured thrust is the env's ``thrust`` info (for ideal robots
|m_Ri (u_i + g e3) + f_i|, for the quadrotors the collective thrust). Theorem 1's closed form,
sum_i |m_Ri g e3 + f̄_i| with f̄_i = m_L g e3 / 2 +- t_L R̄ e1, is shown beside it.
"""

from __future__ import annotations

from typing import Any, Dict, List

import numpy as np

from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.core.statics import equilibrium
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.tools.experiments.base import (Column, ExperimentResult, Panel, Runner, Series, Verdict,
                                                      increasing, number)

FORCES = tuple(round(0.25 * i, 2) for i in range(13))  # 0 ... 3 N
QUICK_FORCES = (0.0, 1.0, 2.0)
TIME_LIMIT, QUICK_TIME_LIMIT = 10.0, 6.0
#: The paper's bound at t_L = 1 N.
PAPER_BOUND_AT_1N = 0.005


def closed_form_thrust(env: CableComanipEnv) -> float:
    """sum_i |m_Ri g e3 + f̄_i| at the target pose and the env's t_L [N] (ideal robots at rest)."""
    forces = equilibrium(env.config).cable_forces
    weights = np.array([[0.0, 0.0, robot.mass * GRAVITY] for robot in env.config.robots])
    return float(np.linalg.norm(weights + forces, axis=1).sum())


def run(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """Run ``thrust_cost`` (see the module docstring)."""
    forces = QUICK_FORCES if quick else FORCES
    limit = QUICK_TIME_LIMIT if quick else TIME_LIMIT
    target = {"target_position": (0.3, 0.3, 0.2), "target_rpy": (0.0, np.pi / 8, np.pi / 7)}
    setup = {**target, "start_position": target["target_position"], "start_rpy": target["target_rpy"],
             "time_limit": limit}
    runner = Runner("paper_regulation", robot_model,
                    [({"internal_force": f}, {**setup, "internal_force": f}) for f in forces], progress, "thrust_cost")
    theory = [closed_form_thrust(env) for _, env in runner.cases]
    runs = runner.run()
    rows: List[Dict[str, Any]] = []
    for run_, closed in zip(runs, theory):
        mask = run_.window()
        per_robot = np.nanmean(run_.thrust[mask], axis=0)
        rows.append({**run_.params, "thrust_master": float(per_robot[0]), "thrust_slave": float(per_robot[1]),
                     "f_R": float(per_robot.sum()), "f_R_theory": closed,
                     "terminated": run_.episode.termination_reason})
    base = next(row for row in rows if row["internal_force"] == 0.0)
    base_theory = base["f_R_theory"]
    for row in rows:
        row["delta"] = (row["f_R"] - base["f_R"]) / base["f_R"]
        row["delta_theory"] = (row["f_R_theory"] - base_theory) / base_theory
    result = ExperimentResult(
        "thrust_cost", "relative thrust cost of the internal force (RA-L 2018 VII-B, Fig 11)", robot_model, quick,
        columns=[Column("internal_force", "t_L [N]", number("{:g}")),
                 Column("thrust_master", "f_R1 [N]", number("{:.4f}")),
                 Column("thrust_slave", "f_R2 [N]", number("{:.4f}")),
                 Column("f_R", "f_R [N]", number("{:.4f}")),
                 Column("delta", "Delta f_R [%]", number("{:.3f}", 100.0)),
                 Column("delta_theory", "Theorem 1 [%]", number("{:.3f}", 100.0)),
                 Column("terminated", "terminated", lambda v: v or "-")],
        rows=rows, settings={"setup": setup, "internal_forces": list(forces)},
        notes=["steady thrusts: the env's thrust info, mean over the last 5 s of a run started at rest at the "
               "target's equilibrium"])
    deltas = [row["delta"] for row in sorted(rows, key=lambda row: row["internal_force"])]
    result.verdicts.append(Verdict("Delta f_R grows with t_L", increasing(deltas, 1e-6),
                                   ", ".join(f"{row['internal_force']:g} N: {100 * row['delta']:.3f} %"
                                             for row in rows)))
    at_one = [row for row in rows if row["internal_force"] == 1.0]
    result.verdicts.append(Verdict(
        "below 0.5 % at t_L = 1 N", at_one[0]["delta"] < PAPER_BOUND_AT_1N if at_one else None,
        f"{100 * at_one[0]['delta']:.3f} %" if at_one else "t_L = 1 N not in the sweep"))
    x = np.array(forces, dtype=float)
    result.panels = [Panel("t_L [N]", "Delta f_R [%]", [
        Series("simulated", x, 100 * np.array([row["delta"] for row in rows]), style="o-"),
        Series("Theorem 1 (ideal robots at rest)", x, 100 * np.array([row["delta_theory"] for row in rows]),
               style="k--")], hlines=[(100 * PAPER_BOUND_AT_1N, "0.5 %")])]
    return result
