"""The evaluation metrics (on hand-made data), rollouts, and the ``cable-comanip`` command line."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.tools import cli
from cable_comanip_env.tools.evaluate import (
    CaseResult,
    EpisodeResult,
    EpisodeTrace,
    convergence_time,
    format_case_table,
    format_report,
    results_to_dict,
    rollout,
    summarize,
    theorem3_check,
)

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--set", "task.time_limit=2.0"]  # 100 steps per episode keeps the subprocess tests quick


def run_cli(*args: str, env_extra=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", **(env_extra or {})}
    return subprocess.run([sys.executable, "-m", "cable_comanip_env.tools.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=ROOT, env=env)


# ---------------------------------------------------------------------------- convergence time
TOL_P, TOL_A = 0.02, math.radians(5.0)
TIMES = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
SMALL_ANGLE = [0.01] * 6


def test_convergence_time_is_the_last_crossing_into_tolerance():
    # Inside at 0.5 s, out again at 1.0 s, inside from 1.5 s to the end -> 1.5 s.
    position = [0.5, 0.01, 0.03, 0.01, 0.005, 0.001]
    assert convergence_time(TIMES, position, SMALL_ANGLE, TOL_P, TOL_A) == 1.5


def test_convergence_time_needs_both_errors_inside():
    position = [0.5, 0.01, 0.01, 0.01, 0.01, 0.01]       # inside from 0.5 s
    attitude = [0.3, 0.3, 0.3, 0.01, 0.3, 0.01]          # inside for good only from 2.5 s
    assert convergence_time(TIMES, position, attitude, TOL_P, TOL_A) == 2.5


def test_convergence_time_none_when_outside_at_the_end():
    position = [0.5, 0.01, 0.01, 0.01, 0.01, 0.03]
    assert convergence_time(TIMES, position, SMALL_ANGLE, TOL_P, TOL_A) is None
    assert convergence_time([], [], [], TOL_P, TOL_A) is None


def test_convergence_time_zero_when_always_inside():
    assert convergence_time(TIMES, [0.01] * 6, SMALL_ANGLE, TOL_P, TOL_A) == 0.0


def test_convergence_time_is_strict_and_nan_counts_as_outside():
    on_the_boundary = [0.5, 0.01, 0.01, 0.02, 0.01, 0.01]  # 0.02 is not < 0.02
    assert convergence_time(TIMES, on_the_boundary, SMALL_ANGLE, TOL_P, TOL_A) == 2.0
    with_nan = [0.01, 0.01, math.nan, 0.01, 0.01, 0.01]
    assert convergence_time(TIMES, with_nan, SMALL_ANGLE, TOL_P, TOL_A) == 1.5


def test_convergence_time_rejects_mismatched_lengths():
    with pytest.raises(ValueError, match="same shape"):
        convergence_time([0.0, 1.0], [0.0], [0.0, 0.0], TOL_P, TOL_A)


# ---------------------------------------------------------------------------- summaries and Theorem 3
def episode(seed, success, position, attitude_deg, converge=None, tension=5.0, reason=None) -> EpisodeResult:
    trace = EpisodeTrace(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros((1, 2)))
    return EpisodeResult(seed=seed, label=str(seed), success=success, final_position_error=position,
                         final_attitude_error=math.radians(attitude_deg), final_pitch_yaw_error=0.0,
                         convergence_time=converge, peak_tension=tension, termination_reason=reason,
                         episode_return=-1.0, control_effort=1e-4, steps=2000, trace=trace)


def case(force, episodes) -> CaseResult:
    return CaseResult(scenario="paper_regulation", internal_force=force, overrides={}, position_tolerance=TOL_P,
                      attitude_tolerance=TOL_A, anchor_offset=0.433, time_limit=40.0, episodes=episodes)


def test_summary_of_hand_made_episodes():
    episodes = [episode(0, True, 0.01, 1.0, converge=10.0, tension=5.0),
                episode(1, False, 0.30, 30.0, tension=9.0),
                episode(2, True, 0.002, 2.0, converge=20.0, tension=4.0)]
    s = summarize(episodes)
    assert (s.episodes, s.successes, s.converged) == (3, 2, 2)
    assert s.success_rate == pytest.approx(2 / 3)
    assert s.median_final_position_error == pytest.approx(0.01)
    assert math.degrees(s.median_final_attitude_error) == pytest.approx(2.0)
    assert math.degrees(s.final_attitude_error_spread) == pytest.approx(29.0)
    assert s.median_convergence_time == pytest.approx(15.0)   # of the converged ones only
    assert s.max_peak_tension == 9.0


def test_theorem3_positive_force_needs_every_episode_converged():
    good = case(1.5, [episode(0, True, 0.01, 1.0, converge=12.0), episode(1, True, 0.01, 1.0, converge=20.0)])
    assert theorem3_check(good).matches is True
    assert "20.0 s" in theorem3_check(good).detail
    bad = case(1.5, [episode(0, True, 0.01, 1.0, converge=12.0), episode(1, False, 0.1, 10.0)])
    assert theorem3_check(bad).matches is False


def test_theorem3_zero_force_needs_a_spread_of_final_attitudes():
    spread = case(0.0, [episode(0, False, 0.1, 3.0), episode(1, False, 0.2, 25.0)])
    assert theorem3_check(spread).matches is True
    same = case(0.0, [episode(0, False, 0.1, 10.0), episode(1, False, 0.1, 10.5)])
    assert theorem3_check(same).matches is False
    assert theorem3_check(case(0.0, [episode(0, False, 0.1, 3.0)])).matches is None  # one seed cannot tell


def test_theorem3_negative_force_needs_no_success():
    mirrored = case(-1.0, [episode(0, False, 0.866, 179.0), episode(1, False, 0.866, 176.0)])
    check = theorem3_check(mirrored)
    assert check.matches is True and "2/2 ended with the beam reversed" in check.detail
    assert theorem3_check(case(-1.0, [episode(0, True, 0.01, 1.0, converge=5.0)])).matches is False


def test_case_table_has_aligned_columns_and_a_summary_row():
    table = format_case_table(case(1.5, [episode(0, True, 0.01, 1.0, converge=12.0, tension=5.0),
                                         episode(11, False, 0.123456, 33.3, tension=7.25, reason="cable_broken")]))
    lines = table.splitlines()
    header, first, second, rule, summary = lines[:5]
    assert header.split()[0] == "start" and set(rule) == {"-"}
    # Right-aligned numeric columns: each row ends its "peak T [N]" cell at the same column.
    end = header.index("peak T [N]") + len("peak T [N]")
    assert first[:end].endswith("5.00") and second[:end].endswith("7.25") and summary[:end].endswith("7.25")
    assert "33.30" in second and "cable_broken" in second and "0.1235" in second
    assert summary.split()[:2] == ["all", "1/2"]
    assert "success 1/2 (50 %)" in lines[5]


def test_report_has_a_header_per_case_and_the_check_lines_last():
    cases = [case(1.5, [episode(0, True, 0.01, 1.0, converge=12.0)]), case(-1.0, [episode(0, False, 0.866, 178.0)])]
    lines = format_report(cases).splitlines()
    headers = [line for line in lines if line.startswith("== t_L")]
    assert len(headers) == 2 and "converges from every start" in headers[0] and "Q-" in headers[1]
    assert lines[-2].startswith("Theorem 3 check, t_L = +1.5 N: MATCHES")
    assert lines[-1].startswith("Theorem 3 check, t_L = -1 N: MATCHES")


def test_results_dict_is_json_with_null_for_missing_values():
    data = results_to_dict([case(0.0, [episode(0, False, math.nan, 3.0), episode(1, False, 0.2, 25.0)])],
                           theorem3=True)
    text = json.dumps(data, allow_nan=False)
    first = json.loads(text)["cases"][0]["episodes"][0]
    assert first["final_position_error"] is None and first["convergence_time"] is None
    assert json.loads(text)["cases"][0]["theorem3"]["matches"] is True


# ---------------------------------------------------------------------------- rollouts
def constant_policy(value):
    action = np.full(3, value, dtype=np.float32)
    return lambda observations: {agent: action for agent in observations}


def test_rollout_records_every_step_and_hand_computable_metrics():
    env = cable_comanip_env.parallel_env(time_limit=0.1)   # 5 steps
    result = rollout(env, constant_policy(0.5), seed=3)
    trace = result.trace
    assert result.steps == 5 and trace.time.shape == (6,) and trace.cable_tension.shape == (6, 2)
    assert trace.time[0] == 0.0 and trace.time[-1] == pytest.approx(0.1)
    assert result.control_effort == pytest.approx(0.25)    # every component 0.5
    # The team reward per step is -(e_p + e_R + 0.01 * |a|^2) with |a|^2 = 3 * 0.25 for both agents.
    expected = -np.sum(trace.position_error[1:] + trace.attitude_error[1:] + 0.01 * 0.75)
    assert result.episode_return == pytest.approx(expected)
    assert result.peak_tension == pytest.approx(trace.cable_tension.max())
    assert result.final_position_error == trace.position_error[-1]
    assert result.termination_reason is None


def test_rollout_clips_the_effort_and_reports_a_termination():
    env = cable_comanip_env.parallel_env(time_limit=5.0)
    result = rollout(env, lambda obs: {"master": np.ones(3) * 3.0, "slave": -np.ones(3) * 3.0}, seed=0)
    assert result.control_effort == pytest.approx(1.0)      # clipped to +-1 like the env does
    assert result.termination_reason is not None and result.steps < 250
    assert not result.success and result.convergence_time is None


class DivergingEnv:
    """Two steps, then the infos the real env gives when MuJoCo diverges (no error keys)."""

    def __init__(self):
        self.config = cable_comanip_env.load_config()
        self.agents = []

    def _infos(self, t, error):
        return {a: {"time": t, "load_position_error": error, "load_attitude_error": error,
                    "load_pitch_yaw_error": error, "cable_tension": 4.0 + t, "is_success": False,
                    "termination_reason": None} for a in ("master", "slave")}

    def reset(self, seed=None, options=None):
        self.agents, self.t = ["master", "slave"], 0
        return {a: np.zeros(15) for a in self.agents}, self._infos(0.0, 0.1)

    def step(self, actions):
        self.t += 1
        done = self.t == 2
        infos = ({a: {"termination_reason": "non_finite_state", "is_success": False, "time": 0.04}
                  for a in self.agents} if done else self._infos(0.02, 0.05))
        if done:
            self.agents = []
        return ({a: np.zeros(15) for a in actions}, {a: -1.0 for a in actions}, {a: done for a in actions},
                {a: False for a in actions}, infos)


def test_rollout_survives_the_divergence_infos():
    result = rollout(DivergingEnv(), constant_policy(0.0), seed=0)
    assert result.steps == 2 and result.termination_reason == "non_finite_state" and not result.success
    assert math.isnan(result.final_position_error) and result.convergence_time is None
    assert result.peak_tension == pytest.approx(4.02) and result.episode_return == -2.0
    assert json.loads(json.dumps(result.to_dict(), allow_nan=False))["final_position_error"] is None


# ---------------------------------------------------------------------------- argument parsing
@pytest.mark.parametrize("tokens, seeds", [(["5"], [0, 1, 2, 3, 4]), (["0", "3"], [0, 3]), (["7:9"], [7, 8]),
                                           (["1", "4:6"], [1, 4, 5])])
def test_parse_seeds(tokens, seeds):
    assert cli.parse_seeds(tokens) == seeds


@pytest.mark.parametrize("tokens", [["x"], ["0"], ["-1", "2"], ["3:3"]])
def test_parse_seeds_rejects(tokens):
    with pytest.raises(ValueError):
        cli.parse_seeds(tokens)


def test_parse_set_uses_yaml_values_and_dunder_paths():
    assert cli.parse_set(["task.time_limit=2.0", "cables.slave.stiffness=25", "load={mass: 1.2}", "a.b=[1, 2]"]) == {
        "task__time_limit": 2.0, "cables__slave__stiffness": 25, "load": {"mass": 1.2}, "a__b": [1, 2]}


@pytest.mark.parametrize("argv, fragment", [
    (["evaluate", "--set", "task.time_limt=2.0"], "task.time_limt"),
    (["evaluate", "--set", "time_limit"], "KEY=VALUE"),
    (["evaluate", "--set", "task.time_limit=[1"], "not valid YAML"),
    (["evaluate", "--set", "internal_force=1.0"], "internal_force"),
    (["evaluate", "--set", "task.time_limit=-1.0"], "time_limit"),
    (["evaluate", "--seeds", "two"], "'two'"),
])
def test_bad_values_exit_2_with_one_line(argv, fragment, capsys):
    assert cli.main(argv + ["--no-progress"]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and "error" in err


def test_missing_matplotlib_is_explained(monkeypatch, capsys, tmp_path):
    real = cli.importlib.util.find_spec
    monkeypatch.setattr(cli.importlib.util, "find_spec",
                        lambda name, *a: None if name == "matplotlib" else real(name, *a))
    assert cli.main(["evaluate", "--plot", str(tmp_path / "x.png")]) == 1
    assert 'pip install "cable-comanip-env[eval]"' in capsys.readouterr().err


# ---------------------------------------------------------------------------- subprocess smoke tests
def test_evaluate_json_to_stdout():
    proc = run_cli("evaluate", "--seeds", "2", "--json", "-", "--no-progress", *SHORT)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)                      # stdout is pure JSON, the tables went to stderr
    assert [c["internal_force"] for c in data["cases"]] == [1.5, 0.0, -1.0]
    assert data["seeds"] == [0, 1] and data["overrides"] == {"task__time_limit": 2.0}
    for c in data["cases"]:
        assert c["time_limit"] == 2.0 and set(c["summary"]) >= {"success_rate", "max_peak_tension"}
        assert c["theorem3"]["matches"] in (True, False, None)
        assert [e["seed"] for e in c["episodes"]] == [0, 1, None]  # None: the near-target start
        assert [e["start"] for e in c["episodes"]] == ["0", "1", "near"]
        for e in c["episodes"]:
            assert e["steps"] == 100 and e["termination_reason"] is None
            for key in ("final_position_error", "final_attitude_error", "peak_tension", "control_effort"):
                assert math.isfinite(e[key]) and e[key] >= 0, (key, e[key])
            assert math.isfinite(e["episode_return"]) and e["episode_return"] <= 0
            assert e["final_attitude_error"] <= math.pi and 0 < e["peak_tension"] < 40
            assert e["convergence_time"] is None or 0 <= e["convergence_time"] <= 2.0
    assert proc.stderr.count("Theorem 3 predicts") == 3 and proc.stderr.count("Theorem 3 check") == 3


def test_evaluate_writes_plot_and_json_file(tmp_path):
    png, out = tmp_path / "errors.png", tmp_path / "results.json"
    proc = run_cli("evaluate", "--internal-forces", "1.5", "--seeds", "0", "1", "--plot", str(png),
                   "--json", str(out), "--traces", *SHORT)
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "t_L = +1.5 N" in proc.stdout and "Theorem 3 check, t_L = +1.5 N" in proc.stdout
    trace = json.loads(out.read_text())["cases"][0]["episodes"][0]["trace"]
    assert len(trace["time"]) == 101 and len(trace["cable_tension"]["slave"]) == 101


@pytest.mark.parametrize("args, fragment", [(["--scenario", "no_such_scenario"], "no_such_scenario"),
                                             (["--set", "load.mas=1.0"], "load.mas")])
def test_evaluate_config_errors_exit_2(args, fragment):
    proc = run_cli("evaluate", *args, "--seeds", "1", *SHORT)
    assert proc.returncode == 2
    assert fragment in proc.stderr and proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr


def test_bench_prints_the_ratio_line():
    proc = run_cli("bench", "--steps", "200", "--repeats", "1", "--warmup", "10")
    assert proc.returncode == 0, proc.stderr
    assert "ratio env/raw = " in proc.stdout and "AEC/raw = " in proc.stdout
    assert "mujoco " in proc.stdout and "steps/s" in proc.stdout


def test_bench_json(capsys):
    assert cli.main(["bench", "--steps", "50", "--repeats", "2", "--warmup", "0", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ratio_parallel_to_raw"] > 0 and len(data["timings"]["aec"]["seconds"]) == 2
    assert data["machine"]["mujoco"] and data["settings"]["frame_skip"] == 10


def test_version():
    script = Path(sys.executable).with_name("cable-comanip")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "cable_comanip_env.tools.cli"]
    proc = subprocess.run([*command, "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == f"cable-comanip {cable_comanip_env.__version__}"
