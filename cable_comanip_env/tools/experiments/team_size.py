"""``n_robots`` (beyond the paper): communication-less cooperation against the team size and the internal force.

The paper's future work is more robots. Teams of N = 2 to 6 robots carry the paper's beam (its
anchors evenly spaced along its axis), a plate (anchors at the vertices of a regular polygon in
its top face, N >= 3) or a point mass, with the baseline of eq. (3) for N robots: the master on
its virtual stiffness, the N - 1 slaves each on its own force command f̄_i (zero stiffness), each
from its own observation. The pre-mission commands are Theorem 1 generalised
(``core.team_statics.team_equilibrium``) with the default internal forces: a tension t along each
edge of the anchor polygon. The target is the paper's pose ([0.3, 0.3, 0.2] m, pitch pi/8, yaw
pi/7), the starts the scenario's distribution (one per seed).

Theory (docs/model.md, "N robots: statics and stability"): the desired pose is locally stable
when the geometric stiffness of the constant slave forces about the load's centre is positive
definite on the rotations the cables control (``core.team_statics.predicts_stable``). A
stretching t > 0 satisfies it, a compressing t < 0 does not: the load turns over, the analogue
of the beam's Q- (Theorem 3). A point load has no attitude, so nothing is predicted to turn and
it converges for either sign. Each row shows the prediction beside the simulation.
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Tuple

import numpy as np

from cable_comanip_env.core import team_statics
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.validation import ConfigError
from cable_comanip_env.tools.experiments.base import (DEG, Column, ExperimentResult, Panel, Runner, Series, Verdict,
                                                      number)
from cable_comanip_env.tools.formatting import force_text

#: (shape, team sizes) swept.
TEAMS: Tuple[Tuple[str, Tuple[int, ...]], ...] = (("beam", (2, 3, 4, 5, 6)), ("plate", (3, 4, 5, 6)),
                                                  ("point", (2, 3, 4, 5, 6)))
QUICK_TEAMS: Tuple[Tuple[str, Tuple[int, ...]], ...] = (("beam", (2, 3)), ("plate", (3, 4)), ("point", (3,)))
#: The internal forces t [N]: compression and tension, small and large.
FORCES = (-1.5, -0.5, 0.5, 1.5, 3.0)
QUICK_FORCES = (-1.5, 1.5)
SEEDS, QUICK_SEEDS = 5, 2
TIME_LIMIT, QUICK_TIME_LIMIT = 40.0, 40.0
#: A final attitude error above this is "turned over" (the analogue of Q-) [rad].
TURNED_OVER = math.radians(150.0)


def _cases(teams, forces, limit) -> Tuple[List[Tuple[Dict[str, Any], Dict[str, Any]]], List[Dict[str, Any]]]:
    """The runnable cases, and the rows of those whose commands no taut cable can exert (a desired
    cable force pointing down: a large internal force on a tilted beam, say)."""
    cases, infeasible = [], []
    for shape, counts in teams:
        for count in counts:
            for force in forces:
                params = {"shape": shape, "num_robots": count, "internal_force": force}
                overrides = {"num_robots": count, "load": {"shape": shape}, "internal_force": force,
                             "time_limit": limit}
                try:
                    load_config("paper_regulation", **overrides)
                except ConfigError as error:
                    infeasible.append({**params, "success": "infeasible", "successes": 0, "episodes": 0,
                                       "median_e_p": None, "median_e_att": None, "turned_over": "-",
                                       "terminated": "-", "predicted_stable": None, "agrees": None,
                                       "reason": str(error)[:160]})
                    continue
                cases.append((params, overrides))
    return cases, infeasible


def _predicted_stable(env) -> bool:
    """The geometric-stiffness criterion at the env's target (its plant's anchors and desired forces)."""
    target = env.task.target
    return team_statics.predicts_stable(env.config.anchors_body, target.load_rotation, target.cable_forces,
                                        env.config.load.shape)


def run(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """Run ``n_robots`` (see the module docstring)."""
    teams, forces = (QUICK_TEAMS, QUICK_FORCES) if quick else (TEAMS, FORCES)
    seeds = range(QUICK_SEEDS if quick else SEEDS)
    limit = QUICK_TIME_LIMIT if quick else TIME_LIMIT
    cases, infeasible = _cases(teams, forces, limit)
    runner = Runner("paper_regulation", robot_model, cases, progress, "n_robots", seeds)
    predictions = [_predicted_stable(env) for _, env in runner.cases]
    runs = runner.run()
    rows: List[Dict[str, Any]] = []
    per_case = len(runner.seeds)
    for index, prediction in enumerate(predictions):
        group = runs[index * per_case:(index + 1) * per_case]
        episodes = [r.episode for r in group]
        successes = sum(e.success for e in episodes)
        turned = sum(e.final_attitude_error > TURNED_OVER for e in episodes)
        rows.append({**group[0].params, "success": f"{successes}/{len(episodes)}", "successes": successes,
                     "episodes": len(episodes),
                     "median_e_p": float(np.median([e.final_position_error for e in episodes])),
                     "median_e_att": float(np.median([e.final_attitude_error for e in episodes])),
                     "turned_over": f"{turned}/{len(episodes)}",
                     "terminated": sum(e.termination_reason is not None for e in episodes),
                     "predicted_stable": prediction,
                     "agrees": prediction == (successes == len(episodes)) and (prediction or successes == 0)})
    rows.extend(infeasible)
    order = {(shape, count, force): k for k, (shape, count, force) in enumerate(
        (shape, count, force) for shape, counts in teams for count in counts for force in forces)}
    rows.sort(key=lambda row: order[(row["shape"], row["num_robots"], row["internal_force"])])
    result = ExperimentResult(
        "n_robots", "team size and internal force, N = 2-6 (beyond the paper)", robot_model, quick,
        columns=[Column("shape", "load", str), Column("num_robots", "N", str),
                 Column("internal_force", "t [N]", force_text), Column("success", "success", str),
                 Column("median_e_p", "median e_p [m]", number("{:.4f}")),
                 Column("median_e_att", "median e_att [deg]", number("{:.1f}", DEG)),
                 Column("turned_over", "turned over", str), Column("terminated", "terminated", str),
                 Column("predicted_stable", "predicted stable", number("{}")),
                 Column("agrees", "agrees", number("{}"))],
        rows=rows,
        settings={"scenario": "paper_regulation", "teams": [[shape, list(counts)] for shape, counts in teams],
                  "internal_forces": list(forces), "seeds": list(seeds), "time_limit": limit},
        notes=[f"starts: the scenario's initial-state distribution, one per seed; {limit:g} s each; success: "
               "position error < 0.02 m and attitude error < 5 deg at the end",
               "e_att: a beam's axis error, a plate's whole attitude error, 0 for a point; "
               "turned over: e_att > 150 deg",
               "predicted stable: the geometric-stiffness criterion at the target (docs/model.md); agrees: every "
               "episode succeeded where it predicts stability and none where it does not",
               "infeasible: Theorem 1's commands ask some cable to push (a desired force pointing down), not run"])
    rows_run = [row for row in rows if row["episodes"]]
    tension = [row for row in rows_run if row["internal_force"] > 0]
    compression = [row for row in rows_run if row["internal_force"] < 0 and row["shape"] != "point"]
    points = [row for row in rows_run if row["shape"] == "point"]
    result.verdicts.append(Verdict(
        "stretching internal forces converge for every team and shape",
        all(row["successes"] == row["episodes"] for row in tension),
        _failures(tension, lambda row: row["successes"] < row["episodes"])))
    result.verdicts.append(Verdict(
        "compressing internal forces do not reach the pose on a beam or a plate (the load turns over)",
        all(row["successes"] == 0 for row in compression) if compression else None,
        _failures(compression, lambda row: row["successes"] > 0)))
    result.verdicts.append(Verdict(
        "a point load (no attitude) converges for either sign", all(row["successes"] == row["episodes"]
                                                                     for row in points) if points else None,
        _failures(points, lambda row: row["successes"] < row["episodes"])))
    result.verdicts.append(Verdict(
        "the geometric-stiffness criterion predicts every row", all(row["agrees"] for row in rows_run),
        _failures(rows_run, lambda row: not row["agrees"])))
    result.panels = [_panel(rows_run, forces, "success [%]",
                            lambda row: 100.0 * row["successes"] / row["episodes"]),
                     _panel(rows_run, forces, "median final attitude error [deg]",
                            lambda row: DEG * row["median_e_att"])]
    return result


def _failures(rows, failed) -> str:
    bad = [row for row in rows if failed(row)]
    if not rows:
        return "no such rows in this sweep"
    if not bad:
        return f"all {len(rows)} rows"
    return "; ".join(f"{row['shape']} N={row['num_robots']} t={force_text(row['internal_force'])}: {row['success']}"
                     for row in bad)


def _panel(rows, forces, label, value) -> Panel:
    """One curve per (shape, t) against N."""
    panel = Panel("team size N", label)
    styles = {"beam": "o-", "plate": "s--", "point": "^:"}
    for shape in ("beam", "plate", "point"):
        for force in forces:
            chosen = sorted((row for row in rows if row["shape"] == shape and row["internal_force"] == force),
                            key=lambda row: row["num_robots"])
            if chosen:
                panel.series.append(Series(f"{shape}, t = {force_text(force)} N",
                                           np.array([row["num_robots"] for row in chosen], dtype=float),
                                           np.array([value(row) for row in chosen]), style=styles[shape]))
    return panel
