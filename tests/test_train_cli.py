"""End to end: one ``cable-comanip train`` in a subprocess (tiny budget), the data-only run
directory it writes, reloading and evaluating it, and ``cable-comanip compare`` on it, on the
shipped runs and on an old-format (pickled) run, in-process.

Every learner and algorithm is trained in-process in ``test_learning.py``; the comparison's
plot and its other outputs are tested in ``test_comparison.py`` and ``test_cli.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import cable_comanip_env  # noqa: E402
from cable_comanip_env.analysis.rollout import rollout  # noqa: E402
from cable_comanip_env.core.config import load_config  # noqa: E402
from cable_comanip_env.learning.algorithms import algorithm_class  # noqa: E402
from cable_comanip_env.learning.hyperparams import entry_from_dict  # noqa: E402
from cable_comanip_env.learning.learner_envs import AUTO_BATCHED_MIN_COPIES, make_vec_env  # noqa: E402
from cable_comanip_env.learning.policies import load_run  # noqa: E402
from cable_comanip_env.learning.pretrained import pretrained_runs, pretrained_teams  # noqa: E402
from cable_comanip_env.learning.train import QUALITY_SUCCESS_RATE, time_to_quality  # noqa: E402
from cable_comanip_env.tools import cli  # noqa: E402

# The tests share a costly module-scoped fixture (cli_run, the one subprocess training run): one xdist worker runs
# them all, so it is built once per suite, not once per worker (pyproject's --dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_train_cli")

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--set", "task.time_limit=1.0"]  # 50-step episodes
TINY = """\
slave-only:
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy_kwargs: {net_arch: [16, 16], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    alive_bonus: {bonus: 10.0}
"""


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """The suite's one subprocess training run: ``(run directory, completed process)``."""
    base = tmp_path_factory.mktemp("cli")
    (base / "tiny.yaml").write_text(TINY)
    out = base / "run"
    env = {**os.environ, "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, "-m", "cable_comanip_env.tools.cli", "train", "--env", "slave-only", "--hyperparams",
         str(base / "tiny.yaml"), "--timesteps", "128", "--n-envs", "1", "--seed", "3", "--out", str(out),
         "--eval-freq", "64", "--eval-episodes", "1", "--no-progress", *SHORT],
        capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert result.returncode == 0, result.stderr
    return out, result


def test_cli_train_writes_a_data_only_run_that_reloads_and_evaluates(cli_run):
    out, result = cli_run
    assert "eval @" in result.stderr and "done:" in result.stderr
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file() and "tb" not in p.parts)
    assert files == ["best/normalization.json", "best/policy.pt", "config.yaml", "metadata.json",
                     "normalization.json", "policy.pt", "train.yaml"]
    settings = yaml.safe_load((out / "train.yaml").read_text())
    assert (settings["env"], settings["algo"], settings["seed"], settings["timesteps"]) == ("slave-only", "ppo", 3, 128)
    assert settings["overrides"] == {"task__time_limit": 1.0}
    assert settings["hyperparams"]["policy_kwargs"]["net_arch"] == [16, 16]
    assert load_config(out / "config.yaml") == load_config("paper_regulation", task__time_limit=1.0)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["run_format"] == 1 and meta["timesteps"] == 128 and meta["env_steps"] == 128
    assert [e["timesteps"] for e in meta["evaluations"]] == [64, 128]
    seconds = [e["wall_seconds"] for e in meta["evaluations"]]
    assert 0 < seconds[0] < seconds[1] <= meta["wall_time_seconds"] + 60  # the last evaluation follows learn()
    quality = meta["time_to_quality"]
    assert quality["validation_episodes"] == 1 and quality["measured_on_enough_episodes"] is False
    assert quality == time_to_quality(meta["evaluations"], 1) and "time to quality" in result.stderr
    assert meta["versions"]["stable-baselines3"] and meta["versions"]["cable-comanip-env"]
    if (ROOT / ".git").exists():  # from a source checkout the run names its commit
        assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", meta["git_commit"]), meta["git_commit"]

    run = load_run(out)
    assert (run.env_kind, run.algo, run.run_format) == ("slave-only", "ppo", "data")
    env = cable_comanip_env.parallel_env(time_limit=1.0)
    episode = rollout(env, run.policy_factory(env), seed=10_000)
    assert episode.steps == 50 and np.isfinite(episode.final_position_error)
    assert load_run(out / "best").env_kind == "slave-only"


def test_train_help_states_the_auto_threshold_the_code_uses():
    """The CLI builds its help without importing learner_envs (SB3, torch), so the help repeats the
    threshold as a literal: it must say what resolve_vec_env does."""
    commands = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    train_parser = commands.choices["train"]
    help_text = " ".join(train_parser.format_help().split())
    assert f"batched from {AUTO_BATCHED_MIN_COPIES} copies on" in help_text


def test_compare_runs_the_baseline_a_run_and_the_shipped_runs_on_the_same_starts(cli_run, capsys):
    out, _ = cli_run
    assert cli.main(["compare", str(out), "--pretrained", "--seeds", "10000:10002", "--json", "-", "--no-progress",
                     *SHORT]) == 0
    captured = capsys.readouterr()
    payload = json.loads(captured.out)
    labels = [c["label"] for c in payload["contenders"]]
    assert labels[:2] == ["admittance", "ppo slave-only (run)"]
    assert len(labels) == 2 + len(pretrained_runs()) + len(pretrained_teams())
    assert payload["seeds"] == [10000, 10001]
    assert "success" in captured.err
    for contender in payload["contenders"]:
        assert [e["seed"] for e in contender["episodes"]] == [10000, 10001]


def test_compare_markdown_and_bad_run_directories(cli_run, tmp_path, capsys):
    out, _ = cli_run
    assert cli.main(["compare", str(out), "--seeds", "10000:10001", "--markdown", "--no-progress", *SHORT]) == 0
    captured = capsys.readouterr()
    assert "|---" in captured.out and "ppo slave-only" in captured.out
    assert cli.main(["compare", str(tmp_path), "--no-progress", *SHORT]) == 2
    assert "policy.pt is missing" in capsys.readouterr().err


def test_compare_refuses_an_old_format_run_unless_trusted(cli_run, tmp_path, capsys):
    """An old pickled run (SB3's model.zip, a pickled VecNormalize) needs --trust."""
    out, _ = cli_run
    old = tmp_path / "old"
    old.mkdir()
    for name in ("train.yaml", "config.yaml"):
        (old / name).write_text((out / name).read_text())
    settings = yaml.safe_load((out / "train.yaml").read_text())
    hyperparams = entry_from_dict("ppo", "slave-only", settings["hyperparams"])
    vec_env, normalizer = make_vec_env(hyperparams, overrides={"task__time_limit": 1.0})
    model = algorithm_class("ppo")(hyperparams.policy, vec_env, device="cpu",
                                   policy_kwargs=hyperparams.sb3_policy_kwargs(), **hyperparams.algo_kwargs)
    model.save(old / "model.zip")
    assert normalizer is not None
    normalizer.save(str(old / "vecnormalize.pkl"))
    vec_env.close()
    assert cli.main(["compare", str(old), "--seeds", "10000:10001", "--no-progress", *SHORT]) == 2
    error = capsys.readouterr().err
    assert "old-format run directory" in error and "--trust" in error and "Traceback" not in error
    assert cli.main(["compare", str(old), "--trust", "--seeds", "10000:10001", "--json", "-", "--no-progress",
                     *SHORT]) == 0
    assert [c["label"] for c in json.loads(capsys.readouterr().out)["contenders"]] == ["admittance",
                                                                                        "ppo slave-only (old)"]


def test_train_refuses_bad_arguments_before_training(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["train", "--env", "slave-only", "--out", str(out), "--set", "internal_forc=1"]) == 2
    assert "internal_forc" in capsys.readouterr().err
    assert cli.main(["train", "--env", "slave-only", "--out", str(out), "--seed", "4500"]) == 2
    assert "validation seeds" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("slave-only: {n_step: 64}\n")
    assert cli.main(["train", "--env", "slave-only", "--out", str(out), "--hyperparams", str(bad)]) == 2
    assert "did you mean 'n_steps'" in capsys.readouterr().err
    assert not out.exists()  # nothing written
    with pytest.raises(SystemExit):
        cli.main(["train", "--env", "pilot", "--out", str(out)])


def test_train_refuses_to_overwrite_a_run(cli_run, capsys):
    out, _ = cli_run
    assert cli.main(["train", "--env", "slave-only", "--out", str(out), "--timesteps", "64"]) == 2
    assert "policy.pt exists" in capsys.readouterr().err


def test_missing_sb3_gives_the_install_hint(monkeypatch, capsys, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "stable_baselines3" else real(name, *a))
    assert cli.main(["train", "--env", "slave-only", "--out", str(tmp_path / "x")]) == 1
    assert "pip install" in capsys.readouterr().err
    assert cli.main(["compare", str(tmp_path)]) == 1
    assert "cable-comanip-env[train]" in capsys.readouterr().err


def test_time_to_quality_is_the_first_evaluation_at_19_of_20():
    records = [{"timesteps": 100, "success_rate": 0.9, "wall_seconds": 10.0},
               {"timesteps": 200, "success_rate": 0.95, "wall_seconds": 21.5},
               {"timesteps": 300, "success_rate": 1.0, "wall_seconds": 33.0}]
    quality = time_to_quality(records, 20)
    assert (quality["reached"], quality["seconds"], quality["timesteps"]) == (True, 21.5, 200)
    assert quality["measured_on_enough_episodes"] and quality["success_rate_threshold"] == QUALITY_SUCCESS_RATE
    never = time_to_quality(records[:1], 20)
    assert (never["reached"], never["seconds"], never["timesteps"]) == (False, None, None)
    assert time_to_quality(records, 5)["measured_on_enough_episodes"] is False
