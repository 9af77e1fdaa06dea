"""End to end: ``cable-comanip train`` for every algorithm and learner (tiny budgets, in a
subprocess), the run directory it writes, reloading and evaluating it, and ``compare``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")

import cable_comanip_env  # noqa: E402
from cable_comanip_env.tools import cli  # noqa: E402
from cable_comanip_env.core.config import load_config  # noqa: E402
from cable_comanip_env.tools.evaluate import rollout  # noqa: E402
from cable_comanip_env.learning.hyperparams import ENV_KINDS  # noqa: E402
from cable_comanip_env.learning.policies import load_run  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--set", "task.time_limit=1.0"]  # 50-step episodes
# Tiny budgets: one PPO rollout of 256 steps; SAC past its 5,000 learning_starts by 256 steps.
BUDGETS = {"ppo": "256", "sac": "5256"}


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "cable_comanip_env.tools.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env=env)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """``trained(algo, env_kind)`` -> run directory, trained once per module."""
    runs = {}

    def get(algo: str, env_kind: str) -> Path:
        if (algo, env_kind) not in runs:
            out = tmp_path_factory.mktemp("runs") / f"{algo}-{env_kind}"
            result = run_cli("train", "--env", env_kind, "--algo", algo, "--timesteps", BUDGETS[algo],
                             "--n-envs", "1", "--seed", "3", "--out", str(out), "--eval-freq", "128",
                             "--eval-episodes", "1", "--no-progress", *SHORT)
            assert result.returncode == 0, result.stderr
            runs[(algo, env_kind)] = (out, result)
        return runs[(algo, env_kind)]

    return get


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("env_kind", ENV_KINDS)
def test_train_writes_a_complete_run_that_reloads_and_evaluates(trained, algo, env_kind):
    out, result = trained(algo, env_kind)
    assert "eval @" in result.stderr and "done:" in result.stderr
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "train.yaml", "metadata.json",
                 "best/model.zip", "best/vecnormalize.pkl"):
        assert (out / name).is_file(), name
    settings = yaml.safe_load((out / "train.yaml").read_text())
    assert (settings["env"], settings["algo"], settings["seed"]) == (env_kind, algo, 3)
    assert settings["overrides"] == {"task__time_limit": 1.0}
    # config.yaml is the exact config trained on.
    assert load_config(out / "config.yaml") == load_config("paper_regulation", task__time_limit=1.0)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["versions"]["stable-baselines3"] and meta["versions"]["cable-comanip-env"]
    assert meta["timesteps"] >= int(BUDGETS[algo])
    assert meta["env_steps"] == (meta["timesteps"] // 2 if env_kind == "shared" else meta["timesteps"])
    assert meta["env_steps_per_second"] > 0 and meta["evaluations"]
    assert "git_commit" in meta

    run = load_run(out)
    assert (run.env_kind, run.algo) == (env_kind, algo)
    env = cable_comanip_env.parallel_env(time_limit=1.0)
    episode = rollout(env, run.policy_factory(env), seed=10_000)
    assert episode.steps > 0
    best = load_run(out / "best")
    assert best.env_kind == env_kind


def test_compare_runs_the_baseline_and_trained_runs_on_the_same_held_out_starts(trained, tmp_path):
    slave, _ = trained("ppo", "slave-only")
    shared, _ = trained("ppo", "shared")
    plot = tmp_path / "compare.png"
    result = run_cli("compare", str(slave), str(shared), "--seeds", "10000:10002", "--json", "-", "--no-progress",
                     "--plot", str(plot), *SHORT)
    assert result.returncode == 0, result.stderr
    payload = json.loads(result.stdout)
    labels = [c["label"] for c in payload["contenders"]]
    assert labels[0] == "admittance" and len(labels) == 3
    assert payload["seeds"] == [10000, 10001]
    assert "success" in result.stderr and plot.stat().st_size > 0
    for contender in payload["contenders"]:
        assert [e["seed"] for e in contender["episodes"]] == [10000, 10001]


def test_compare_markdown_and_bad_run_directory(trained, tmp_path):
    slave, _ = trained("ppo", "slave-only")
    result = run_cli("compare", str(slave), "--seeds", "10000:10001", "--markdown", "--no-progress", *SHORT)
    assert result.returncode == 0, result.stderr
    assert "|---" in result.stdout and "ppo slave-only" in result.stdout
    missing = run_cli("compare", str(tmp_path), "--no-progress", *SHORT)
    assert missing.returncode == 2 and "model.zip is missing" in missing.stderr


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


def test_train_refuses_to_overwrite_a_run(trained, capsys):
    out, _ = trained("ppo", "slave-only")
    assert cli.main(["train", "--env", "slave-only", "--out", str(out), "--timesteps", "64"]) == 2
    assert "exists" in capsys.readouterr().err


def test_missing_sb3_gives_the_install_hint(monkeypatch, capsys, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "stable_baselines3" else real(name, *a))
    assert cli.main(["train", "--env", "slave-only", "--out", str(tmp_path / "x")]) == 1
    assert "pip install" in capsys.readouterr().err
    assert cli.main(["compare", str(tmp_path)]) == 1
    assert "cable-comanip-env[train]" in capsys.readouterr().err


def test_pretrained_runs_are_small_complete_and_compare_quickly():
    from cable_comanip_env.learning.pretrained import pretrained_runs

    runs = pretrained_runs()
    assert {load_run(path).env_kind for path in runs} >= {"slave-only", "shared"}
    for path in runs:
        assert sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) < 1_000_000  # bytes
        meta = json.loads((path / "metadata.json").read_text())
        assert meta["git_commit"] and meta["versions"]["stable-baselines3"]
        settings = yaml.safe_load((path / "train.yaml").read_text())
        assert settings["scenario"] == "paper_regulation" and settings["seed"] < 5_000
    result = run_cli("compare", "--pretrained", "--seeds", "10000:10002", "--json", "-", "--no-progress", *SHORT)
    assert result.returncode == 0, result.stderr
    payload = json.loads(result.stdout)
    assert len(payload["contenders"]) == 1 + len(runs)
