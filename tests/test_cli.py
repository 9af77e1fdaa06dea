"""The evaluation metrics (on hand-made data), rollouts, and the ``cable-comanip`` command line."""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.tools import cli, evaluate
from cable_comanip_env.tools import compare as compare_module
from cable_comanip_env.tools.evaluate import (
    CaseResult,
    EpisodeResult,
    EpisodeTrace,
    format_case_table,
    format_report,
    results_to_dict,
    summarize,
    theorem3_check,
)

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--set", "task.time_limit=2.0"]  # 100 steps per episode keeps the runs quick
TOL_P, TOL_A = 0.02, math.radians(5.0)


def run_cli(*args: str, env_extra=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg", **(env_extra or {})}
    return subprocess.run([sys.executable, "-m", "cable_comanip_env.tools.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=ROOT, env=env)


# ---------------------------------------------------------------------------- cases and Theorem 3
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
    s = case(1.5, episodes).summary()
    assert s == summarize(episodes)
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


# ---------------------------------------------------------------------------- argument parsing
@pytest.mark.parametrize("tokens, seeds", [(["5"], [0, 1, 2, 3, 4]), (["0", "3"], [0, 3]), (["7:9"], [7, 8]),
                                           (["1", "4:6"], [1, 4, 5])])
def test_parse_seeds(tokens, seeds):
    assert cli.parse_seeds(tokens) == seeds


@pytest.mark.parametrize("tokens, fragment", [
    (["x"], "'x' is not an integer"), (["0"], "selects no seed"), (["-1", "2"], ">= 0"), (["3:3"], "no seed"),
    (["100000000000"], "more than 100,000 seeds"), (["0:100000000000"], "more than 100,000 seeds"),
    (["1" + "0" * 30], "more than 100,000 seeds"), (["-5:" + "9" * 30], "more than 100,000 seeds"),
    (["0:60000", "0:60000"], "more than 100,000 seeds"), (["3:1"], "selects no seed"),
    (["1" * 5000], "5000 characters"),
])
def test_parse_seeds_rejects(tokens, fragment):
    with pytest.raises(ValueError, match=re.escape(fragment)) as error:
        cli.parse_seeds(tokens)
    assert len(str(error.value)) < 200  # a long token is quoted short


def test_parse_set_uses_yaml_values_and_dunder_paths():
    assert cli.parse_set(["task.time_limit=2.0", "cables.slave.stiffness=25", "load={mass: 1.2}", "a.b=[1, 2]"]) == {
        "task__time_limit": 2.0, "cables__slave__stiffness": 25, "load": {"mass": 1.2}, "a__b": [1, 2]}


def one_error_line(capsys) -> str:
    """stderr of the command just run: exactly one line, an error, no traceback."""
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error: " in err and "Traceback" not in err, err
    return err


@pytest.fixture
def no_episodes(monkeypatch):
    """Make running any episode fail the test: bad input must be refused before the run."""
    def refuse(*args, **kwargs):
        raise AssertionError("an episode ran although the input was bad")

    monkeypatch.setattr(evaluate, "rollouts", refuse)
    monkeypatch.setattr(evaluate, "rollout", refuse)
    monkeypatch.setattr(compare_module, "rollouts", refuse)


@pytest.mark.parametrize("argv, fragment", [
    (["evaluate", "--set", "task.time_limt=2.0"], "task.time_limt"),
    (["evaluate", "--set", "time_limit"], "KEY=VALUE"),
    (["evaluate", "--set", "task.time_limit=[1"], "not valid YAML"),
    (["evaluate", "--set", "internal_force=1.0"], "internal_force"),
    (["evaluate", "--set", "task.time_limit=-1.0"], "time_limit"),
    (["evaluate", "--set", "load.mass=-1"], "mass"),
    (["evaluate", "--set", "time_limit=1.7e308"], ""),           # huge: refused, never overflows to a traceback
    (["evaluate", "--scenario", "s" * 5000], ""),                # a 5000-character name
    (["evaluate", "--scenario", "no_such_scenario"], "no_such_scenario"),
    (["evaluate", "--seeds", "two"], "'two'"),
    (["evaluate", "--internal-forces", "nan"], "finite"),
    (["evaluate", "--seed", "3"], "unrecognized arguments: --seed"),   # no abbreviation of --seeds
    (["compare", "--seed", "3"], "unrecognized arguments: --seed"),
    (["bench", "--step", "10"], "unrecognized arguments: --step"),
    (["compare", "--no-baseline"], "nothing to compare"),
    (["compare", "--seeds", "10000", "10000"], "more than once"),
    (["bench", "--steps", "100000000000"], "steps="),
])
def test_bad_input_exits_2_with_one_line_before_any_episode(argv, fragment, capsys, no_episodes):
    assert exit_code([*argv, "--no-progress"] if argv[0] != "bench" else argv) == 2
    err = one_error_line(capsys)
    assert err.startswith("cable-comanip") and fragment in err and len(err) < 500


def exit_code(argv) -> int:
    """cli.main's return value, or the code argparse exits with."""
    try:
        return cli.main(argv)
    except SystemExit as exit_:
        return int(exit_.code or 0)


def test_every_parser_refuses_abbreviations():
    parser = cli.build_parser()
    parsers = [parser, *subparsers(parser).values()]
    assert {p.prog.split()[-1] for p in parsers[1:]} == {"evaluate", "bench", "train", "compare", "reproduce", "team"}
    assert all(p.allow_abbrev is False for p in parsers)


def test_input_errors_from_the_run_are_one_line(monkeypatch, capsys):
    for error in (OSError(28, "No space left on device"), OverflowError("int too large\nsecond line"),
                  cable_comanip_env.ConfigError("x" * 5000)):
        def fail(*args, _error=error, **kwargs):
            raise _error

        monkeypatch.setattr(cli, "evaluate_cases", fail)
        assert cli.main(["evaluate", "--no-progress"]) == 2
        err = one_error_line(capsys)
        assert err.startswith("cable-comanip: error: ") and len(err) <= cli.MAX_MESSAGE + 30


@pytest.mark.parametrize("option", ["--plot", "--json"])
def test_output_into_a_missing_folder_fails_before_the_run(option, tmp_path, capsys, no_episodes):
    target = tmp_path / "no_such_folder" / ("out.png" if option == "--plot" else "out.json")
    for command in ("evaluate", "compare"):
        assert cli.main([command, option, str(target), "--no-progress"]) == 2
        err = one_error_line(capsys)
        assert option in err and "does not exist" in err
    assert not target.parent.exists()


def test_unwritable_or_odd_output_paths_fail_before_the_run(tmp_path, capsys, no_episodes):
    (tmp_path / "a_file").write_text("")
    cases = [(["evaluate", "--plot", str(tmp_path)], "is a directory"),
             (["evaluate", "--plot", str(tmp_path / "errors.xyz")], "image format"),
             (["evaluate", "--json", str(tmp_path / "a_file" / "x.json")], "is not a folder"),
             (["evaluate", "--json", ""], "empty"),
             (["bench", "--json", str(tmp_path / "missing" / "b.json")], "does not exist")]
    if importlib.util.find_spec("stable_baselines3") is not None:  # else train exits 1 before any check
        cases += [(["train", "--env", "shared", "--out", str(tmp_path / "a_file")], "not a directory"),
                  (["train", "--env", "shared", "--out", str(tmp_path / "a_file" / "run")], "is not a folder")]
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        cases.append((["evaluate", "--json", str(locked / "x.json")], "not writable"))
    for argv, fragment in cases:
        assert cli.main(argv) == 2, argv
        assert fragment in one_error_line(capsys), argv


def test_missing_matplotlib_is_explained(monkeypatch, capsys, tmp_path, no_episodes):
    real = cli.importlib.util.find_spec
    monkeypatch.setattr(cli.importlib.util, "find_spec",
                        lambda name, *a: None if name == "matplotlib" else real(name, *a))
    assert cli.main(["evaluate", "--plot", str(tmp_path / "x.png")]) == 1
    assert 'pip install "cable-comanip-env[eval]"' in capsys.readouterr().err


class FakeRun:
    """What compare reads of a loaded run directory."""

    def __init__(self, path):
        self.label, self.path = "fake", path
        self.settings = {"scenario": "paper_regulation", "overrides": {"task__time_limit": 0.2}}

    @staticmethod
    def policy_factory(env):
        return lambda observations: {a: np.zeros(3) for a in observations}


@pytest.mark.parametrize("flags, trusted", [([], False), (["--trust"], True)])
def test_compare_passes_trust_to_load_run(flags, trusted, monkeypatch, capsys, tmp_path):
    policies = pytest.importorskip("cable_comanip_env.learning.policies")
    calls = []

    def load_run(path, trust=False):
        calls.append((path, trust))
        return FakeRun(path)

    monkeypatch.setattr(policies, "load_run", load_run)
    argv = ["compare", str(tmp_path), *flags, "--no-baseline", "--seeds", "10000:10002", "--set",
            "task.time_limit=0.2", "--no-progress"]
    assert cli.main(argv) == 0
    assert calls == [(str(tmp_path), trusted)]
    out = capsys.readouterr().out
    assert "fake" in out and "2 episodes" in out
    help_text = " ".join(subparsers(cli.build_parser())["compare"].format_help().split())
    assert "--trust load old-format run directories by unpickling; only for files you trust" in help_text


def subparsers(parser: argparse.ArgumentParser):
    """Command name -> its parser."""
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices


# ---------------------------------------------------------------------------- whole commands
def test_evaluate_json_to_stdout(capsys):
    assert cli.main(["evaluate", "--seeds", "2", "--json", "-", "--no-progress", *SHORT]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)                      # stdout is pure JSON, the tables went to stderr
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
    assert captured.err.count("Theorem 3 predicts") == 3 and captured.err.count("Theorem 3 check") == 3


def test_evaluate_writes_plot_and_json_file(tmp_path):
    """The one subprocess run of evaluate: the installed entry point's main job, end to end."""
    png, out = tmp_path / "errors.png", tmp_path / "results.json"
    proc = run_cli("evaluate", "--internal-forces", "1.5", "--seeds", "0", "1", "--plot", str(png),
                   "--json", str(out), "--traces", *SHORT)
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "t_L = +1.5 N" in proc.stdout and "Theorem 3 check, t_L = +1.5 N" in proc.stdout
    assert "effort" in proc.stdout.splitlines()[1]
    trace = json.loads(out.read_text())["cases"][0]["episodes"][0]["trace"]
    assert len(trace["time"]) == 101 and len(trace["cable_tension"]["slave"]) == 101


def test_bench_prints_the_ratio_line(capsys):
    assert cli.main(["bench", "--steps", "200", "--repeats", "1", "--warmup", "10", "--no-batched"]) == 0
    out = capsys.readouterr().out
    assert "ratio env/raw = " in out and "AEC/raw = " in out
    assert "mujoco " in out and "steps/s" in out and "bare mujoco.batch" not in out  # nor the quadrotors'


def test_bench_json(capsys):
    assert cli.main(["bench", "--steps", "50", "--repeats", "2", "--warmup", "0", "--json", "-",
                     "--batched", "4:1", "3:2", "--batched-steps", "5", "--batched-quadrotor", "3:1"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["ratio_parallel_to_raw"] > 0 and len(data["timings"]["aec"]["seconds"]) == 2
    assert data["machine"]["mujoco"] and data["settings"]["frame_skip"] == 10
    assert [(b["num_envs"], b["num_threads"]) for b in data["batched"]] == [(4, 1), (3, 2)]
    assert all(b["ratio"] > 0 and len(b["batched_seconds"]) == 2 for b in data["batched"])
    assert [(b["num_envs"], b["num_threads"], b["robot_model"]) for b in data["batched_quadrotor"]] == [
        (3, 1, "quadrotor")]
    assert data["batched_quadrotor"][0]["ratio"] > 0
    assert "bare mujoco.batch" in captured.err  # the tables go to stderr when the JSON goes to stdout
    assert "bare mujoco.batch + inner loop" in captured.err


@pytest.mark.parametrize("value", ["0:1", "4:0", "a:b", "4:1:2", "70000:1", ":2"])
def test_bench_refuses_bad_batched_configurations(value, capsys):
    assert exit_code(["bench", "--batched", value]) == 2
    assert "--batched" in capsys.readouterr().err


def test_bench_batched_configuration_threads_default_to_one():
    assert cli._copies_and_threads("64") == (64, 1) and cli._copies_and_threads("256:2") == (256, 2)


def test_version():
    script = Path(sys.executable).with_name("cable-comanip")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "cable_comanip_env.tools.cli"]
    proc = subprocess.run([*command, "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == f"cable-comanip {cable_comanip_env.__version__}"
