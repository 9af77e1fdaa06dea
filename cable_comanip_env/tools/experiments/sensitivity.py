"""``mass_sensitivity``, ``anchor_sensitivity`` and ``convergence_time`` (RA-L 2018 VI-C, VI-D, VII-A; Figs 8-10).

All three start at rest at p_L = [0.5, 0.5, 1] m, pitch pi/8, yaw pi/10 and regulate to the same
position with pitch pi/9, yaw pi/8 (:data:`~cable_comanip_env.tools.experiments.base.SENSITIVITY_SETUP`).
The steady errors are the paper's: e_p = |p_L - p̄_L| and e_a = |dpitch| + |dyaw|; the two model-error
sweeps also show where the plant rests in closed form
(:func:`~cable_comanip_env.tools.experiments.base.closed_form_errors`).
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.constants import GRAVITY
from cable_comanip_env.core.frames import E3, rotation_from_rpy
from cable_comanip_env.core.statics import Equilibrium, forcing_inputs
from cable_comanip_env.core.team_statics import grasp_matrix, robot_positions
from cable_comanip_env.tools.experiments.base import (ATTITUDE_TOLERANCE, DEG, NOMINAL_ANCHORS, POSITION_TOLERANCE,
                                                      SENSITIVITY_SETUP, Column, ExperimentResult, Panel, Run,
                                                      Runner, Series, Verdict, increasing, number, theory_verdict)

PLANT_MASS = 0.9  # kg, Table I
MASS_FACTORS = tuple(round(0.7 + 0.05 * i, 2) for i in range(15))  # 0.7 ... 1.4
QUICK_MASS_FACTORS = (0.8, 1.0, 1.2)
ANCHOR_OFFSETS = tuple(round(0.05 * i, 2) for i in range(11))  # 0 ... 0.5
QUICK_ANCHOR_OFFSETS = (0.0, 0.25, 0.5)
#: VI-D's directions d_i of Lb'_i = Lb_i + d_i Db |Lb_1|. The extracted text garbles the vectors
#: (signs lost):
#:
#: * ``normalised`` (ours): unit vectors of [1, 1, 1] and [-1, 1, 1], each anchor moved outwards
#:   along the beam and by the same amount sideways and up, |offset| = Db |Lb_1|;
#: * ``printed``: the vectors as the formula prints them, [1, 1, 1] and [-1, -1, 1], not normalised
#:   (|offset| = sqrt(3) Db |Lb_1|; the believed beam is the true one turned about the vertical and
#:   raised).
ANCHOR_DIRECTION_READINGS: Dict[str, Dict[str, np.ndarray]] = {
    "normalised": {"master": np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0),
                   "slave": np.array([-1.0, 1.0, 1.0]) / math.sqrt(3.0)},
    "printed": {"master": np.array([1.0, 1.0, 1.0]), "slave": np.array([-1.0, -1.0, 1.0])},
}
#: ``anchor_sensitivity``'s readings (``reproduce anchor_sensitivity --reading NAME``): the
#: directions (:data:`ANCHOR_DIRECTION_READINGS`) and how the controller computes its commands:
#: ``theorem1``, eqs. (6)-(8) as printed (the weight split equally, +-t_L R̄e1; the believed
#: anchors enter only p̄_Ri, so the load is only displaced), or ``grasp``, eq. (13) solved with the
#: believed anchors' grasp matrix (:func:`grasp_commands`; the believed torque balance tilts the
#: load). The first is the default: of the four it comes closest to the paper's Fig. 9, the only
#: kind with an attitude error (docs/reproduction.md).
ANCHOR_READINGS: Dict[str, Tuple[str, str]] = {
    "normalised_grasp": ("normalised", "grasp"), "normalised": ("normalised", "theorem1"),
    "printed": ("printed", "theorem1"), "printed_grasp": ("printed", "grasp"),
}
#: The project's first reading's directions.
ANCHOR_DIRECTIONS = ANCHOR_DIRECTION_READINGS["normalised"]
#: VII-A's t_c per reading (``reproduce convergence_time --reading NAME``; the first is the default):
#: ``max`` = max(t_cp, t_ca), both errors converged (ours); ``min`` = min{t_ca, t_cp} as the text prints it.
CONVERGENCE_READINGS: Dict[str, str] = {"max": "t_c_max", "min": "t_c_min"}
FORCES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.5, 2.0, 3.0)
QUICK_FORCES = (0.3, 0.7, 1.5)
#: An error counts as ~0 below this fraction of the success tolerance.
ZERO_FRACTION = 0.25
#: Errors "grow" up to this much noise between neighbours of the sweep [m, rad].
GROWTH_SLACK = 1e-4

_POSES_NOTE = ("start at rest p_L = [0.5, 0.5, 1] m, pitch pi/8, yaw pi/10; target the same position, pitch pi/9, "
               "yaw pi/8; 80 s")
_SETUP_NOTE = (_POSES_NOTE + "; t_L = 1.5 N; steady values at the end, settled = the errors vary less than "
               "2 mm / 0.2 deg over the last 5 s")


def _steady_columns() -> List[Column]:
    return [Column("e_p", "e_p [m]", number("{:.4f}")),
            Column("e_p_theory", "closed form [m]", number("{:.4f}")),
            Column("e_a", "e_a pitch+yaw [deg]", number("{:.2f}", DEG)),
            Column("e_a_theory", "closed form [deg]", number("{:.2f}", DEG)),
            Column("e_axis", "axis err [deg]", number("{:.2f}", DEG)),
            Column("settled", "settled", number("")),
            Column("terminated", "terminated", lambda v: v or "-")]


def _sweep_panels(xlabel: str, x_key: str, rows: List[Dict[str, Any]]) -> List[Panel]:
    x = np.array([row[x_key] for row in rows], dtype=float)
    column = lambda key, scale=1.0: scale * np.array([row[key] for row in rows], dtype=float)  # noqa: E731
    return [Panel(xlabel, "steady e_p [m]", [Series("simulated", x, column("e_p"), style="o-"),
                                             Series("closed form", x, column("e_p_theory"), style="k--")],
                  hlines=[(POSITION_TOLERANCE, "0.02 m")]),
            Panel(xlabel, "steady e_a = |dpitch| + |dyaw| [deg]",
                  [Series("simulated", x, column("e_a", DEG), style="o-", color="C1"),
                   Series("closed form", x, column("e_a_theory", DEG), style="k--")],
                  hlines=[(5.0, "5 deg")])]


def _growth_verdicts(result: ExperimentResult, key: str, center: float, name: str) -> None:
    """The error at the nominal value ~0, and growing with the distance from it on each side."""
    rows = sorted(result.rows, key=lambda row: row[key])
    nominal = [row for row in rows if row[key] == center]
    if nominal:
        row = nominal[0]
        result.verdicts.append(Verdict(
            f"no error at {name} = {center:g}",
            row["e_p"] < ZERO_FRACTION * POSITION_TOLERANCE and row["e_a"] < ZERO_FRACTION * ATTITUDE_TOLERANCE,
            f"e_p {row['e_p']:.4f} m, e_a {row['e_a'] * DEG:.2f} deg"))
    stable = [row for row in rows if row["terminated"] is None]
    above = [row for row in stable if row[key] >= center]
    below = [row for row in stable if row[key] <= center][::-1]
    grows = all(increasing([r["e_p"] for r in side], GROWTH_SLACK) and increasing([r["e_a"] for r in side],
                                                                                     GROWTH_SLACK)
                for side in (above, below))
    result.verdicts.append(Verdict(
        f"the errors grow with |{name} - {center:g}|", grows if len(stable) >= 3 else None,
        ", ".join(f"{row[key]:g}: {row['e_p']:.3f} m/{row['e_a'] * DEG:.1f} deg" for row in stable)))


def run_mass(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """``mass_sensitivity`` (VI-C, Fig 8): the controller believes the load mass Dm m_L."""
    factors = QUICK_MASS_FACTORS if quick else MASS_FACTORS
    cases = [({"mass_factor": f}, {**SENSITIVITY_SETUP, "controller": {"load": {"mass": f * PLANT_MASS}}})
             for f in factors]
    runner = Runner("paper_regulation", robot_model, cases, progress, "mass_sensitivity")
    theory = runner.theory()
    runs = runner.run()
    result = ExperimentResult(
        "mass_sensitivity", "steady errors vs the believed load mass (RA-L 2018 VI-C, Fig 8)", robot_model, quick,
        columns=[Column("mass_factor", "Dm", number("{:.2f}")),
                 Column("believed_mass", "believed m_L [kg]", number("{:.3f}")), *_steady_columns()],
        rows=[{**run.params, "believed_mass": run.params["mass_factor"] * PLANT_MASS, **run.steady(), **closed}
              for run, closed in zip(runs, theory)],
        settings={"setup": SENSITIVITY_SETUP, "mass_factors": list(factors), "plant_mass": PLANT_MASS},
        notes=[_SETUP_NOTE])
    _growth_verdicts(result, "mass_factor", 1.0, "Dm")
    result.verdicts.append(theory_verdict(result.rows, lambda row: f"Dm {row['mass_factor']:g}"))
    within = [row for row in result.rows if abs(row["mass_factor"] - 1.0) <= 0.25 + 1e-9]
    result.verdicts.append(Verdict(
        "stable for mass errors up to 25 %", all(row["settled"] for row in within),
        f"{sum(bool(row['settled']) for row in within)}/{len(within)} settled"))
    beyond = [row for row in result.rows if row["mass_factor"] > 1.3 + 1e-9]
    result.verdicts.append(Verdict(
        "unstable past Dm ~ 1.3 (the paper's quadrotors)",
        any(not row["settled"] for row in beyond) if beyond else None,
        (", ".join(f"Dm {row['mass_factor']:g}: {'settled' if row['settled'] else 'not settled'}" for row in beyond)
         or "the sweep stops at Dm <= 1.3")))
    result.panels = _sweep_panels("Dm (believed / true load mass)", "mass_factor", result.rows)
    return result


def believed_anchors(offset: float, directions: str = "normalised") -> Dict[str, List[float]]:
    """VI-D: Lb'_i = Lb_i + d_i Db |Lb_1| with the `directions` reading's d_i
    (:data:`ANCHOR_DIRECTION_READINGS`) [m], load frame.

    Raises:
        ValueError: an unknown directions reading.
    """
    if directions not in ANCHOR_DIRECTION_READINGS:
        raise ValueError(f"directions={directions!r}: expected one of {', '.join(ANCHOR_DIRECTION_READINGS)}")
    scale = offset * float(np.linalg.norm(NOMINAL_ANCHORS["master"]))
    return {agent: (np.array(NOMINAL_ANCHORS[agent]) + scale * ANCHOR_DIRECTION_READINGS[directions][agent]).tolist()
            for agent in NOMINAL_ANCHORS}


def grasp_commands(env: Any) -> Equilibrium:
    """The commands of eq. (13) solved with the controller's believed grasp matrix G' (its anchors).

    f̄'_i from f̄' = G'⁺ g_L + r'_L t_L: g_L = [m'_L g e3; 0] (the believed weight, world frame),
    G'⁺ the pseudo-inverse of :func:`~cable_comanip_env.core.team_statics.grasp_matrix` with the
    believed anchors b'_i at the target attitude R̄ (rank 5 for two anchors: where g_L is not in
    its range, the least-squares force), and r'_L = [u; -u] spanning its null space, u the unit
    vector of R̄ (b'_1 - b'_2). For the paper's anchors +-d e1 this is Theorem 1's split (the same
    forces to rounding); the robots' positions p̄'_Ri are eq. (7)'s with the believed anchors and
    cables (:func:`~cable_comanip_env.core.team_statics.robot_positions`) and pi'_Ai = K_Ai p̄'_Ri + f̄'_i.

    Args:
        env: the case's env (its config: the controller's model, the task's target and t_L).

    Returns:
        The believed equilibrium (p̄_L, R̄, t_L, f̄'_i [N], p̄'_Ri [m], pi'_Ai [N], cable lengths [m]).
    """
    config = env.config
    model = config.controller_model()
    task = config.task
    rotation = rotation_from_rpy(task.target_rpy)
    anchors = np.asarray(model.anchors_body, dtype=float)
    wrench = np.concatenate([model.load_mass * GRAVITY * E3, np.zeros(3)])
    line = rotation @ (anchors[0] - anchors[1])
    axis = line / np.linalg.norm(line)
    forces = (np.linalg.pinv(grasp_matrix(anchors, rotation, "plate")) @ wrench).reshape(2, 3)
    forces = forces + task.internal_force * np.stack([axis, -axis])
    position = np.asarray(task.target_position, dtype=float)
    robots, lengths = robot_positions(position, rotation, anchors, forces, model.stiffness, model.rest_length)
    return Equilibrium(position, rotation, task.internal_force, forces, robots,
                       forcing_inputs(config, robots, forces), lengths)


def _vector(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"


def run_anchor(robot_model: str, quick: bool, progress: bool, reading: str = "normalised_grasp") -> ExperimentResult:
    """``anchor_sensitivity`` (VI-D, Fig 9): the controller believes anchors moved by d_i Db |Lb_1|,
    d_i per `reading` (:data:`ANCHOR_READINGS`)."""
    offsets = QUICK_ANCHOR_OFFSETS if quick else ANCHOR_OFFSETS
    if reading not in ANCHOR_READINGS:
        raise ValueError(f"reading={reading!r}: expected one of {', '.join(ANCHOR_READINGS)}")
    which, commands = ANCHOR_READINGS[reading]
    directions = ANCHOR_DIRECTION_READINGS[which]
    cases = [({"anchor_offset": db},
              {**SENSITIVITY_SETUP, "controller": {"load": {"anchors": believed_anchors(db, which)}}})
             for db in offsets]
    runner = Runner("paper_regulation", robot_model, cases, progress, "anchor_sensitivity",
                    commands=grasp_commands if commands == "grasp" else None)
    theory = runner.theory()
    runs = runner.run()
    result = ExperimentResult(
        "anchor_sensitivity", "steady errors vs the believed anchors (RA-L 2018 VI-D, Fig 9)", robot_model, quick,
        columns=[Column("anchor_offset", "Db", number("{:.2f}")), *_steady_columns()],
        rows=[{**run.params, **run.steady(), **closed} for run, closed in zip(runs, theory)],
        settings={"setup": SENSITIVITY_SETUP, "anchor_offsets": list(offsets), "reading": reading,
                  "directions": {k: v.tolist() for k, v in directions.items()}, "commands": commands},
        notes=[_SETUP_NOTE, f"reading {reading!r}: d_1 = {_vector(directions['master'])}, "
                            f"d_2 = {_vector(directions['slave'])}; Lb'_i = Lb_i + d_i Db |Lb_1| (the plant keeps "
                            "+-0.433 m); "
                            + ("the commands are Theorem 1's (the weight split equally, +-t_L R̄e1), so the believed "
                               "anchors enter only p̄_Ri" if commands == "theorem1" else
                               "the commands solve eq. (13) with the believed anchors' grasp matrix, "
                               "f̄' = G'⁺ g_L + r'_L t_L")])
    _growth_verdicts(result, "anchor_offset", 0.0, "Db")
    result.verdicts.append(theory_verdict(result.rows, lambda row: f"Db {row['anchor_offset']:g}"))
    last = max(result.rows, key=lambda row: row["anchor_offset"])
    result.verdicts.append(Verdict(
        "still stable at Db = 0.5", bool(last["settled"]) if last["anchor_offset"] >= 0.5 else None,
        f"Db {last['anchor_offset']:g}: {'settled' if last['settled'] else 'not settled'}, "
        f"e_p {last['e_p']:.3f} m"))
    result.panels = _sweep_panels("Db (anchor error / |Lb_1|)", "anchor_offset", result.rows)
    return result


def run_convergence(robot_model: str, quick: bool, progress: bool, reading: str = "max") -> ExperimentResult:
    """``convergence_time`` (VII-A, Fig 10): t_c against the internal force, t_c per `reading`
    (:data:`CONVERGENCE_READINGS`: ``max`` both converged, ``min`` the text's)."""
    if reading not in CONVERGENCE_READINGS:
        raise ValueError(f"reading={reading!r}: expected one of {', '.join(CONVERGENCE_READINGS)}")
    forces = QUICK_FORCES if quick else FORCES
    limit = SENSITIVITY_SETUP["time_limit"]
    cases = [({"internal_force": f}, {**SENSITIVITY_SETUP, "internal_force": f, "time_limit": limit}) for f in forces]
    runs: List[Run] = Runner("paper_regulation", robot_model, cases, progress, "convergence_time").run()
    rows = [{**run.params, **run.convergence_times(), "terminated": run.episode.termination_reason} for run in runs]
    result = ExperimentResult(
        "convergence_time", "convergence time vs the internal force (RA-L 2018 VII-A, Fig 10)", robot_model, quick,
        columns=[Column("internal_force", "t_L [N]", number("{:g}")),
                 Column("t_cp", "t_cp [s]", number("{:.2f}")), Column("t_ca", "t_ca [s]", number("{:.2f}")),
                 Column("t_c_max", "t_c = max [s]", number("{:.2f}")),
                 Column("t_c_min", "t_c = min (literal) [s]", number("{:.2f}")),
                 Column("terminated", "terminated", lambda v: v or "-")],
        rows=rows, settings={"setup": SENSITIVITY_SETUP, "internal_forces": list(forces), "time_limit": limit,
                             "reading": reading},
        notes=[_POSES_NOTE,
               "t_cp: time after which e_p stays below 0.02 m; t_ca: after which e_a = |dpitch| + |dyaw| stays "
               f"below 5 deg; reading {reading!r}: t_c = {reading}(t_cp, t_ca) "
               + ("(both converged; the text's min is shown too)" if reading == "max" else
                  "(the text's definition; max, both converged, is shown too)")])
    result.verdicts.append(_valley_verdict(rows, reading))
    x = np.array(forces, dtype=float)
    result.panels = [Panel("t_L [N]", "convergence time [s]", [
        Series(f"t_c = {reading}(t_cp, t_ca)", x, _times(rows, CONVERGENCE_READINGS[reading]), style="o-"),
        Series("t_cp (position)", x, _times(rows, "t_cp"), style="s--"),
        Series("t_ca (attitude)", x, _times(rows, "t_ca"), style="^--")])]
    return result


def _times(rows: Sequence[Dict[str, Any]], key: str) -> np.ndarray:
    return np.array([math.nan if row[key] is None else row[key] for row in rows], dtype=float)


def _valley(rows: Sequence[Dict[str, Any]], key: str) -> Tuple[Optional[bool], str]:
    """Whether t_c (column `key`) is fastest strictly inside the sweep, in 0.4-1.5 N (None: too few
    forces), and where."""
    times = _times(rows, key)
    if not np.isfinite(times).any():
        return False, "no run converged"
    best = int(np.nanargmin(times))
    force = rows[best]["internal_force"]
    detail = f"fastest at t_L = {force:g} N ({times[best]:.1f} s)"
    if len(rows) < 5:
        return None, detail + "; too few forces to see the shape"
    inside = 0 < best < len(rows) - 1
    valley = inside and 0.4 <= force <= 1.5
    return valley, detail + ("" if valley else "; a minimum outside 0.4-1.5 N" if inside else "; at the sweep's end")


def _valley_verdict(rows: Sequence[Dict[str, Any]], reading: str = "max") -> Verdict:
    """t_c (per `reading`) falls as t_L grows to ~0.7 N, then rises: the fastest t_L lies inside the
    sweep, in 0.4-1.5 N. The detail also says where the other reading's t_c is fastest."""
    claim = f"t_c = {reading}(t_cp, t_ca) falls as t_L grows to ~0.7 N, then rises"
    matches, detail = _valley(rows, CONVERGENCE_READINGS[reading])
    others = []
    for other, key in CONVERGENCE_READINGS.items():
        if other != reading:
            valley, where = _valley(rows, key)
            shape = {True: "a valley", False: "no valley in 0.4-1.5 N", None: "undecided"}[valley]
            others.append(f"{other}: {shape}, {where}")
    return Verdict(claim, matches, "; ".join([detail, *others]))
