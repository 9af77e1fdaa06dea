"""``regulation`` (RA-L 2018, Figs 5-6): the three internal forces from several starts, against Theorem 3.

The paper's scenario (``paper_regulation``: target [0.3, 0.3, 0.2] m, pitch pi/8, yaw pi/7) from
random starts (the scenario's initial-state distribution, one per seed) for t_L = 1.5, 0 and
-1 N. Theorem 3: t_L > 0 converges to the target, t_L = 0 ends at a start-dependent attitude,
t_L < 0 never reaches it (settles in the mirrored configuration Q-). The runs and the check are
:func:`cable_comanip_env.tools.evaluate.evaluate_cases` and :func:`~cable_comanip_env.tools.evaluate.theorem3_check`.
"""

from __future__ import annotations

import math
from typing import Any, Dict

import numpy as np

from cable_comanip_env.tools.evaluate import evaluate_cases, theorem3_check
from cable_comanip_env.tools.experiments.base import (DEG, Column, ExperimentResult, Panel, Series, Verdict,
                                                      number, video_request)
from cable_comanip_env.tools.formatting import force_text

FORCES = (1.5, 0.0, -1.0)
SEEDS, QUICK_SEEDS = 5, 3


def run(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """Run ``regulation`` (see the module docstring)."""
    seeds = range(QUICK_SEEDS if quick else SEEDS)
    videos = video_request()
    recording: Dict[str, Any] = {} if videos is None else {
        "video_dir": videos.directory, "video_camera": videos.camera, "video_fps": videos.fps,
        "video_width": videos.width, "video_height": videos.height}
    cases = evaluate_cases("paper_regulation", FORCES, seeds, progress=progress, robot_model=robot_model,
                           **recording)
    result = ExperimentResult(
        "regulation", "regulation from several starts (RA-L 2018, Figs 5-6)", robot_model, quick,
        columns=[
            Column("internal_force", "t_L [N]", force_text),
            Column("converged", "converged", str),
            Column("median_e_p", "median e_p [m]", number("{:.4f}")),
            Column("min_e_axis", "min axis err [deg]", number("{:.1f}", DEG)),
            Column("max_e_axis", "max axis err [deg]", number("{:.1f}", DEG)),
            Column("reversed", "beam reversed (Q-)", str),
            Column("median_t_c", "median t_c [s]", number("{:.1f}")),
            Column("terminated", "terminated", str),
        ],
        settings={"scenario": "paper_regulation", "internal_forces": list(FORCES), "seeds": list(seeds)},
        notes=["starts: the scenario's initial-state distribution, one per seed (+-0.3 m per axis, "
               "pitch +-0.3 rad, yaw +-0.5 rad around the target); 40 s each",
               "axis err is the angle between the beam axes (the controllable attitude), Q- is at 180 deg"])
    position = Panel("time [s]", "load position error [m]", log=True, hlines=[(0.02, "0.02 m")], ymin=1e-4)
    attitude = Panel("time [s]", "beam axis error [deg]", log=True, hlines=[(5.0, "5 deg")], ymin=1e-2)
    for index, case in enumerate(cases):
        summary = case.summary()
        result.rows.append({
            "internal_force": case.internal_force, "converged": f"{summary.converged}/{summary.episodes}",
            "median_e_p": summary.median_final_position_error,
            "min_e_axis": summary.min_final_attitude_error, "max_e_axis": summary.max_final_attitude_error,
            "reversed": f"{sum(e.final_attitude_error > math.pi / 2 for e in case.episodes)}/{summary.episodes}",
            "median_t_c": summary.median_convergence_time, "terminated": str(summary.terminated),
            "converged_count": summary.converged, "episodes": summary.episodes,
        })
        check = theorem3_check(case)
        result.verdicts.append(Verdict(check.prediction, check.matches, check.detail))
        color = f"C{index}"
        for number_, episode in enumerate(case.episodes):
            label = f"t_L = {force_text(case.internal_force)} N" if number_ == 0 else None
            trace = episode.trace
            position.series.append(Series(label, trace.time, trace.position_error, color=color))
            attitude.series.append(Series(label, trace.time, np.degrees(trace.attitude_error), color=color))
    result.panels = [position, attitude]
    return result
