"""`cable-comanip reproduce`: the paper's eight experiments, their reduced (--quick) runs on the ideal robots.

Each experiment runs once (module-scoped fixtures) and the tests check what the paper claims
for it, on the numbers the run produced.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cable_comanip_env.tools import reproduce
from cable_comanip_env.tools.cli import main
from cable_comanip_env.tools.experiments.base import ATTITUDE_TOLERANCE, POSITION_TOLERANCE
from cable_comanip_env.tools.reproduce import EXPERIMENTS, run_experiment

_cache: dict = {}


def quick(name: str):
    """The experiment's --quick result on the ideal robots, run once per test session."""
    if name not in _cache:
        _cache[name] = run_experiment(name, quick=True)
    return _cache[name]


def exit_code(argv) -> int:
    """main(argv)'s exit code, argparse's own exits (SystemExit) included."""
    try:
        return main(argv)
    except SystemExit as done:
        return int(done.code)


def rows_by(result, key):
    return {row[key]: row for row in result.rows}


# ---------------------------------------------------------------------------- API and CLI
def test_list_names_every_experiment_once(capsys):
    assert main(["reproduce", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(EXPERIMENTS)
    assert len(EXPERIMENTS) == 10  # the paper's eight, n_robots and delay_margin


@pytest.mark.parametrize("argv, message", [
    (["reproduce"], "name an experiment"),
    (["reproduce", "nope"], "invalid choice"),
    (["reproduce", "thrust_cost", "--robot-model", "blimp"], "invalid choice"),
    (["reproduce", "thrust_cost", "--json", "/no/such/folder/x.json"], "does not exist"),
    (["reproduce", "thrust_cost", "--plot", "figure.nosuchformat"], "suffix"),
])
def test_bad_arguments_are_one_line_errors(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert exit_code(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kwargs", [{"name": "nope"}, {"name": ["regulation"]},
                                    {"name": "regulation", "robot_model": "blimp"},
                                    {"name": "regulation", "quick": "no"}, {"name": "regulation", "progress": 1}])
def test_run_experiment_refuses_unknown_names(kwargs):
    with pytest.raises(ValueError):
        run_experiment(**kwargs)


def test_cli_writes_table_json_and_plot(tmp_path, capsys):
    json_path, plot_path = tmp_path / "thrust.json", tmp_path / "thrust.png"
    assert main(["reproduce", "thrust_cost", "--quick", "--no-progress", "--json", str(json_path),
                 "--plot", str(plot_path)]) == 0
    out = capsys.readouterr().out
    assert "Delta f_R [%]" in out and "MATCHES: below 0.5 % at t_L = 1 N" in out
    payload = json.loads(json_path.read_text())
    assert payload["name"] == "thrust_cost" and payload["quick"] is True and payload["skipped"] is None
    assert [row["internal_force"] for row in payload["rows"]] == [0.0, 1.0, 2.0]
    assert plot_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_json_to_stdout_keeps_stdout_pure(capsys):
    assert main(["reproduce", "thrust_cost", "--quick", "--no-progress", "--json", "-"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["name"] == "thrust_cost"
    assert "Delta f_R [%]" in captured.err


def test_a_model_that_does_not_run_is_skipped_with_its_reason(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(reproduce, "robot_model_problem", lambda model: f"the {model} model does not run yet")
    result = run_experiment("regulation", robot_model="quadrotor", quick=True)
    assert result.skipped == "the quadrotor model does not run yet" and result.rows == []
    assert "SKIPPED: the quadrotor model does not run yet" in result.table()
    assert result.to_dict()["skipped"] == result.skipped
    with pytest.raises(ValueError, match="nothing to plot"):
        result.plot(tmp_path / "x.png")
    assert main(["reproduce", "regulation", "--robot-model", "quadrotor", "--no-progress"]) == 0
    assert "SKIPPED" in capsys.readouterr().out


def test_results_are_strict_json():
    for name in ("thrust_cost", "convergence_time"):
        text = json.dumps(quick(name).to_dict(), allow_nan=False)
        assert json.loads(text)["rows"]


# ---------------------------------------------------------------------------- the experiments
def test_regulation_matches_theorem3_for_tension_and_compression():
    result = quick("regulation")
    rows = rows_by(result, "internal_force")
    assert rows[1.5]["converged_count"] == rows[1.5]["episodes"] == 3
    assert rows[1.5]["median_e_p"] < POSITION_TOLERANCE
    assert rows[-1.0]["converged_count"] == 0
    assert rows[-1.0]["min_e_axis"] > math.pi / 2  # every start ended with the beam reversed (Q-)
    verdicts = {v.claim.split(":")[0]: v.matches for v in result.verdicts}
    assert verdicts["t_L > 0 (tension)"] is True and verdicts["t_L < 0 (compression)"] is True
    assert "t_L = 0" in verdicts


def test_transport_stops_at_the_pose_with_tension_only():
    rows = rows_by(quick("transport"), "internal_force")
    assert rows[1.5]["at_pose"] and rows[1.5]["terminated"] is None
    assert rows[1.5]["e_p"] < POSITION_TOLERANCE and rows[1.5]["e_axis"] < ATTITUDE_TOLERANCE
    assert not rows[-1.0]["at_pose"] and rows[-1.0]["e_axis"] > math.pi / 2
    assert 0 < rows[1.5]["max_ref_e_p"] < 5.0  # bounded tracking error during the 4 s transport


def test_noise_still_reaches_the_pose():
    result = quick("noise")
    clean, noisy = result.rows
    assert clean["noise"] == "none" and noisy["noise"] == "VI-A"
    assert noisy["e_p"] != clean["e_p"]  # the noise reached the controller
    assert noisy["terminated"] is None and noisy["e_p_mean"] < POSITION_TOLERANCE
    assert abs(noisy["e_p_mean"] - clean["e_p_mean"]) < 0.01


def test_uncertainty_settles_near_not_at_the_pose():
    result = quick("uncertainty")
    assert all(row["terminated"] is None for row in result.rows)
    for row in result.rows:
        assert POSITION_TOLERANCE < row["e_p_mean"] < 0.5
    assert all(v.matches is True for v in result.verdicts)
    closed = result.settings["closed_form"]
    assert result.rows[0]["e_p"] == pytest.approx(closed["e_p_theory"], abs=5e-3)


def test_mass_sensitivity_error_is_zero_at_the_true_mass_and_grows():
    rows = rows_by(quick("mass_sensitivity"), "mass_factor")
    assert rows[1.0]["e_p"] < 0.005 and rows[1.0]["e_a"] < math.radians(0.5)
    for factor in (0.8, 1.2):
        assert rows[factor]["e_p"] > 10 * rows[1.0]["e_p"] + 0.05
        assert rows[factor]["e_a"] > math.radians(5.0)
    assert all(row["terminated"] is None for row in rows.values())
    assert rows[0.8]["believed_mass"] == pytest.approx(0.72)
    for row in rows.values():  # the rest state of core.statics.plant_equilibrium_under
        assert row["settled"]
        assert row["e_p"] == pytest.approx(row["e_p_theory"], abs=1e-3)
        assert row["e_a"] == pytest.approx(row["e_a_theory"], abs=math.radians(0.1))


def test_anchor_sensitivity_error_grows_with_the_offset():
    result = quick("anchor_sensitivity")
    rows = rows_by(result, "anchor_offset")
    assert rows[0.0]["e_p"] < 0.005
    assert rows[0.0]["e_p"] < rows[0.25]["e_p"] < rows[0.5]["e_p"]
    assert rows[0.5]["terminated"] is None
    assert rows[0.5]["e_p"] == pytest.approx(rows[0.5]["e_p_theory"], abs=1e-3)
    assert reproduce.sensitivity.believed_anchors(0.0) == {"master": [0.433, 0.0, 0.0], "slave": [-0.433, 0.0, 0.0]}


@pytest.mark.parametrize("reading, scale", [("normalised", 1.0), ("printed", math.sqrt(3.0))])
def test_anchor_sensitivity_theorem1_readings_only_displace_the_load(reading, scale):
    """Theorem 1's commands (the weight split equally) use the believed anchors only in p̄_Ri: the
    load rests displaced by exactly the anchor offset |d_i| Db |Lb_1| (0.2165 m normalised, sqrt(3)
    times that printed, at Db = 0.5), with no attitude error."""
    result = run_experiment("anchor_sensitivity", quick=True, reading=reading)
    assert result.settings["reading"] == reading and result.settings["commands"] == "theorem1"
    assert any(f"reading {reading!r}" in note for note in result.notes)
    rows = rows_by(result, "anchor_offset")
    offset = scale * 0.5 * 0.433
    assert rows[0.5]["e_p_theory"] == pytest.approx(offset, abs=1e-9)
    assert rows[0.5]["e_p"] == pytest.approx(offset, abs=1e-3)
    assert rows[0.5]["e_a"] < math.radians(0.1) and rows[0.5]["e_a_theory"] < 1e-9 and rows[0.5]["settled"]
    if reading == "printed":
        assert result.settings["directions"] == {"master": [1.0, 1.0, 1.0], "slave": [-1.0, -1.0, 1.0]}


@pytest.mark.parametrize("directions", ["normalised", "printed"])
def test_grasp_commands_are_theorem1_for_the_nominal_anchors_and_least_squares_otherwise(directions):
    """Eq. (13) with the believed grasp matrix G': for the paper's anchors the commands are
    Theorem 1's (to 1e-12); for the moved anchors (off the line through the CoM) the believed
    weight g_L is not in G''s range, and f̄' = G'⁺ g_L + r' t_L is its least-squares solution: the
    normal equations G'ᵀ (g_L - G' f̄') = 0 hold, and its believed wrench residual is smaller than
    Theorem 1's split's."""
    from cable_comanip_env.core.constants import GRAVITY
    from cable_comanip_env.core.statics import equilibrium
    from cable_comanip_env.core.team_statics import grasp_matrix
    from cable_comanip_env.envs.parallel import CableComanipEnv
    from cable_comanip_env.tools.experiments.base import SENSITIVITY_SETUP
    sensitivity = reproduce.sensitivity
    env = CableComanipEnv("paper_regulation", **SENSITIVITY_SETUP)
    ours, theorem1 = sensitivity.grasp_commands(env), equilibrium(env.config, model=env.config.controller_model())
    assert np.allclose(ours.forcing_inputs, theorem1.forcing_inputs, atol=1e-12)
    assert np.allclose(ours.robot_positions, theorem1.robot_positions, atol=1e-12)
    env.close()
    env = CableComanipEnv("paper_regulation", **SENSITIVITY_SETUP,
                          controller={"load": {"anchors": sensitivity.believed_anchors(0.5, directions)}})
    model = env.config.controller_model()
    ours, theorem1 = sensitivity.grasp_commands(env), equilibrium(env.config, model=model)
    env.close()
    grasp = grasp_matrix(model.anchors_body, ours.load_rotation, "plate")
    weight = np.concatenate([[0.0, 0.0, model.load_mass * GRAVITY], np.zeros(3)])
    residual = weight - grasp @ ours.cable_forces.reshape(6)
    assert np.allclose(grasp.T @ residual, 0.0, atol=1e-9)
    assert np.linalg.norm(residual) > 1e-3  # not exact: the believed load cannot hang at R̄
    assert np.linalg.norm(residual) < np.linalg.norm(weight - grasp @ theorem1.cable_forces.reshape(6))
    line = ours.load_rotation @ (np.array(model.anchors_body[0]) - np.array(model.anchors_body[1]))
    tension = 0.5 * np.dot(ours.cable_forces[0] - ours.cable_forces[1], line / np.linalg.norm(line))
    assert tension == pytest.approx(SENSITIVITY_SETUP["internal_force"], abs=1e-9)


def test_anchor_sensitivity_default_grasp_reading_tilts_the_load_where_the_closed_form_says():
    rows = rows_by(quick("anchor_sensitivity"), "anchor_offset")
    assert rows[0.0]["e_a"] < math.radians(0.01)
    assert rows[0.5]["e_a"] > math.radians(20.0) and rows[0.25]["e_a"] > math.radians(10.0)
    for row in rows.values():
        assert row["settled"]
        assert row["e_a"] == pytest.approx(row["e_a_theory"], abs=math.radians(0.1))
        assert row["e_p"] == pytest.approx(row["e_p_theory"], abs=1e-3)


def test_the_default_readings_are_recorded():
    result = quick("anchor_sensitivity")
    assert result.settings["reading"] == "normalised_grasp" and result.settings["commands"] == "grasp"
    assert quick("convergence_time").settings["reading"] == "max"
    assert EXPERIMENTS["anchor_sensitivity"].readings == ("normalised_grasp", "normalised", "printed",
                                                          "printed_grasp")
    assert EXPERIMENTS["convergence_time"].readings == ("max", "min")
    assert EXPERIMENTS["thrust_cost"].readings == ()


def test_convergence_time_min_reading_judges_the_literal_min():
    result = run_experiment("convergence_time", quick=True, reading="min")
    assert result.settings["reading"] == "min"
    assert result.verdicts[0].claim.startswith("t_c = min(t_cp, t_ca)")
    assert "max:" in result.verdicts[0].detail  # where the other reading is fastest
    curve = result.panels[0].series[0]
    assert curve.label == "t_c = min(t_cp, t_ca)"
    assert curve.y.tolist() == [row["t_c_min"] for row in result.rows]
    assert [row["t_c_min"] for row in result.rows] == [row["t_c_min"] for row in quick("convergence_time").rows]


def test_valley_verdict_says_which_reading_has_the_valley():
    """A t_c_max with its minimum at 0.7 N and a t_c_min that falls all the way: the max reading
    MATCHES, and the detail says the min reading has no valley (fastest at the last force)."""
    forces = [0.1, 0.3, 0.5, 0.7, 0.9, 1.5, 3.0]
    t_max = [9.0, 7.0, 5.0, 3.0, 4.0, 6.0, 8.0]
    t_min = [6.0, 5.0, 4.0, 3.5, 3.0, 2.5, 2.0]
    rows = [{"internal_force": f, "t_c_max": a, "t_c_min": b} for f, a, b in zip(forces, t_max, t_min)]
    on_max = reproduce.sensitivity._valley_verdict(rows, "max")
    assert on_max.matches is True and "fastest at t_L = 0.7 N" in on_max.detail
    assert "min: no valley in 0.4-1.5 N, fastest at t_L = 3 N (2.0 s); at the sweep's end" in on_max.detail
    on_min = reproduce.sensitivity._valley_verdict(rows, "min")
    assert on_min.matches is False and "max: a valley, fastest at t_L = 0.7 N (3.0 s)" in on_min.detail
    rows[-1]["t_c_min"] = 2.6  # now the min reading's minimum is at 1.5 N, inside: a valley
    assert reproduce.sensitivity._valley_verdict(rows, "min").matches is True
    rows[-2]["t_c_min"] = rows[-1]["t_c_min"] = 9.0  # at 0.9 N, but also inside 0.4-1.5
    rows[1]["t_c_min"] = 1.0  # fastest at 0.3 N: inside the sweep, outside 0.4-1.5 N
    assert "a minimum outside 0.4-1.5 N" in reproduce.sensitivity._valley_verdict(rows, "min").detail


@pytest.mark.parametrize("kwargs", [{"name": "anchor_sensitivity", "reading": "nope"},
                                    {"name": "convergence_time", "reading": "normalised"},
                                    {"name": "thrust_cost", "reading": "max"},
                                    {"name": "anchor_sensitivity", "reading": 1}])
def test_run_experiment_refuses_a_reading_it_does_not_have(kwargs):
    with pytest.raises(ValueError, match="reading"):
        run_experiment(quick=True, **kwargs)
    with pytest.raises(ValueError, match="directions"):
        reproduce.sensitivity.believed_anchors(0.1, "nope")


def test_cli_reading_is_recorded_in_json_and_listed(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["reproduce", "convergence_time", "--quick", "--no-progress", "--reading", "min",
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["settings"]["reading"] == "min"
    assert any("reading 'min'" in note for note in result["notes"])
    assert result["verdicts"][0]["claim"].startswith("t_c = min")
    capsys.readouterr()
    assert main(["reproduce", "--list"]) == 0
    listed = capsys.readouterr().out
    assert "(--reading max | min, default max)" in listed
    assert "(--reading normalised_grasp | normalised | printed | printed_grasp, default normalised_grasp)" in listed


def test_cli_refuses_a_bad_reading_in_one_line(capsys):
    assert main(["reproduce", "anchor_sensitivity", "--quick", "--no-progress", "--reading", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert "reading" in err and "normalised_grasp, normalised, printed, printed_grasp" in err
    assert len(err.splitlines()) == 1


def test_convergence_times_are_consistent():
    for row in quick("convergence_time").rows:
        assert row["t_cp"] is not None and row["t_ca"] is not None
        assert row["t_c_max"] == max(row["t_cp"], row["t_ca"]) and row["t_c_min"] == min(row["t_cp"], row["t_ca"])
        assert 0 < row["t_c_max"] < 80.0


def test_thrust_cost_is_zero_without_internal_force_and_grows():
    result = quick("thrust_cost")
    rows = rows_by(result, "internal_force")
    assert rows[0.0]["delta"] == 0.0
    assert 0 < rows[1.0]["delta"] < rows[2.0]["delta"]
    assert rows[1.0]["delta"] < 0.005  # the paper's bound
    for row in rows.values():  # at rest at the equilibrium: Theorem 1's thrusts
        assert row["f_R"] == pytest.approx(row["f_R_theory"], rel=1e-4)
    assert [v.matches for v in result.verdicts] == [True, True]


def test_n_robots_agrees_with_the_criterion_and_reports_infeasible_commands(monkeypatch):
    """A reduced sweep: a plate and a point of 3, a beam of 4, t = -1.5 and 3 N, one seed. The beam at
    3 N would ask a cable to push: reported, not run; every other row as the criterion says."""
    from cable_comanip_env.tools.experiments import team_size

    monkeypatch.setattr(team_size, "QUICK_TEAMS", (("beam", (4,)), ("plate", (3,)), ("point", (3,))))
    monkeypatch.setattr(team_size, "QUICK_FORCES", (-1.5, 3.0))
    monkeypatch.setattr(team_size, "QUICK_SEEDS", 1)
    result = quick("n_robots")
    rows = {(row["shape"], row["num_robots"], row["internal_force"]): row for row in result.rows}
    assert rows["beam", 4, 3.0]["success"] == "infeasible" and rows["beam", 4, 3.0]["episodes"] == 0
    assert rows["beam", 4, -1.5]["successes"] == 0 and rows["beam", 4, -1.5]["turned_over"] == "1/1"
    assert rows["plate", 3, 3.0]["successes"] == 1 and rows["plate", 3, -1.5]["successes"] == 0
    assert rows["point", 3, -1.5]["successes"] == rows["point", 3, 3.0]["successes"] == 1
    assert all(row["agrees"] for row in result.rows if row["episodes"])
    assert [v.matches for v in result.verdicts] == [True, True, True, True]


def test_delay_margin_quick_run_fails_where_the_linear_loop_is_unstable():
    """No lag: converges, predicted stable; 80 ms of lag or 40 ms of delay: fails, predicted unstable
    (a growing mode); the ideal robot has no motor rows; a reduced sweep decides no verdict."""
    result = quick("delay_margin")
    rows = {(row["kind"], row["value"]): row for row in result.rows}
    assert set(rows) == {("actuation_lag", 0.0), ("actuation_lag", 0.08), ("observation_delay", 0.04)}
    assert rows["actuation_lag", 0.0]["successes"] == 1 and rows["actuation_lag", 0.0]["predicted_stable"] is True
    assert rows["actuation_lag", 0.0]["growth"] < 0
    for key in (("actuation_lag", 0.08), ("observation_delay", 0.04)):
        assert rows[key]["successes"] == 0 and rows[key]["predicted_stable"] is False and rows[key]["growth"] > 0
    assert 0.030 < result.settings["predicted_critical_lag"] < 0.045
    assert result.settings["predicted_critical_delay"] == pytest.approx(0.04)
    assert result.verdicts and all(v.matches is None for v in result.verdicts)
    assert [p.ylabel for p in result.panels] == ["success [%]", "predicted growth rate -zeta omega [1/s]"]


def test_figures_have_the_papers_axes(tmp_path):
    result = quick("mass_sensitivity")
    assert [p.ylabel for p in result.panels] == ["steady e_p [m]", "steady e_a = |dpitch| + |dyaw| [deg]"]
    path = result.plot(tmp_path / "fig8.png")
    assert path.stat().st_size > 1000


def test_every_curve_of_a_figure_is_in_its_legend():
    """Every line of every axes (curves and tolerance lines) carries a label its legend shows; the
    transport's dotted curves are its runs' errors to the moving reference, one per run."""
    pyplot = pytest.importorskip("matplotlib.pyplot")
    for name in ("transport", "mass_sensitivity"):
        result = quick(name)
        figure = result.figure()
        try:
            for axis in figure.axes:
                entries = [text.get_text() for text in axis.get_legend().get_texts()]
                assert axis.get_lines()
                for line in axis.get_lines():
                    label = line.get_label()
                    assert not label.startswith("_"), f"{name}: a {line.get_linestyle()} curve without a label"
                    assert label in entries, label
            if name == "transport":
                dotted = [line for line in figure.axes[0].get_lines() if line.get_linestyle() == ":"]
                assert len(dotted) == len(result.rows) == 2
                assert all(line.get_label().endswith(", to reference") for line in dotted)
        finally:
            pyplot.close(figure)


# ---------------------------------------------------------------------------- quadrotors
def test_quadrotor_thrust_cost_smoke():
    problem = reproduce.robot_model_problem("quadrotor")
    if problem is not None:
        pytest.skip(problem)
    result = run_experiment("thrust_cost", robot_model="quadrotor", quick=True)
    assert result.skipped is None and result.robot_model == "quadrotor"
    rows = rows_by(result, "internal_force")
    assert rows[0.0]["delta"] == 0.0 and 0 < rows[1.0]["delta"] < rows[2.0]["delta"]
    assert all(row["terminated"] is None for row in rows.values())


def test_videos_of_an_experiments_episodes(tmp_path):
    """Inside recording_videos every episode an experiment's runner plays is an mp4 named after
    its case and seed; at the control rate (fps=50) with steps + 1 frames (the reset state and the
    state after every step)."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    pytest.importorskip("imageio")
    from cable_comanip_env.tools.experiments.base import Runner, recording_videos
    from cable_comanip_env.tools.video import read_video_frames

    try:
        with recording_videos(tmp_path, fps=50):
            runs = Runner("paper_regulation", "double_integrator", [({"internal_force": 1.5}, {"time_limit": 0.1})],
                          False, "probe", seeds=(0, 1)).run()
    except Exception as error:  # no offscreen GL on this machine
        if "GL" in str(error) or "EGL" in str(error):
            pytest.skip(f"no offscreen GL: {error}")
        raise
    assert len(runs) == 2
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["probe_internal_force1.5_seed0.mp4", "probe_internal_force1.5_seed1.mp4"]
    assert len(read_video_frames(tmp_path / names[0])) in (5, 6)  # 5 steps; the encoder may drop the last


def test_reproduce_video_into_a_missing_directory_fails_before_running(tmp_path, capsys):
    """The folder is created only when its parent exists (the one policy of every command)."""
    assert main(["reproduce", "thrust_cost", "--quick", "--video", str(tmp_path / "missing" / "videos")]) == 2
    error = capsys.readouterr().err
    assert "--video" in error and "does not exist" in error
    assert not (tmp_path / "missing").exists()


def test_reproduce_set_reaches_every_case_and_is_recorded(tmp_path, capsys):
    """``reproduce --set``: the override is in every case's env (a slave thrust limit of 1.55 m g,
    Dm* = 1.08 by ``core.thrust_limits``, cannot hold the quick sweep's Dm = 1.2, which then does
    not settle, while 1.0 still does), in the JSON's settings and in the notes."""
    out = tmp_path / "r.json"
    assert main(["reproduce", "mass_sensitivity", "--quick", "--robot-model", "quadrotor", "--no-progress",
                 "--set", "robots.slave.thrust_to_weight=1.55", "--set", "controller.load.mass=5.0",
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["settings"]["overrides"] == {"robots__slave__thrust_to_weight": 1.55, "controller__load__mass": 5.0}
    # the swept believed mass wins over an override of the same field: at Dm = 1 the controller
    # believes the true mass (no error), not 5 kg
    at_one = next(row for row in result["rows"] if row["mass_factor"] == 1.0)
    assert at_one["e_p"] < 1e-3 and at_one["e_p_theory"] < 1e-9
    assert any("robots.slave.thrust_to_weight=1.55" in note for note in result["notes"])
    settled = {row["mass_factor"]: row["settled"] for row in result["rows"]}
    assert settled[1.0] and not settled[1.2]


@pytest.mark.parametrize("item, message", [("robots.slave.thrust_to_weight=0.5", "thrust_to_weight"),
                                           ("robot_model=quadrotor", "robot_model"),
                                           ("no_such_field=1", "no_such_field")])
def test_reproduce_refuses_a_bad_set_before_running(item, message, capsys):
    assert main(["reproduce", "mass_sensitivity", "--quick", "--no-progress", "--set", item]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
