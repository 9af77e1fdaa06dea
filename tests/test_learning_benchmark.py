"""The learning benchmark (``cable_comanip_env.learning.benchmark``): its overrides, its checks, the
rows it times and the ratios it reports. Never its timings (noise on a shared machine): only that
they are what they claim to be (positive, finite, consistent with each other)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("stable_baselines3")

from cable_comanip_env.core.params import ConfigError  # noqa: E402
from cable_comanip_env.learning import benchmark  # noqa: E402
from cable_comanip_env.learning.hyperparams import load_hyperparams  # noqa: E402

TINY = """\
shared:
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy_kwargs: {net_arch: [16, 16], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 16
  batch_size: 32
  n_epochs: 1
  gamma: 0.995
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    alive_bonus: {bonus: 10.0}
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


def test_overrides_replace_only_the_named_ppo_keywords():
    shipped = load_hyperparams("ppo", "shared")
    entry = benchmark.bench_hyperparams("shared", "ppo", n_steps=64, batch_size=4096, n_epochs=5)
    named = ("n_steps", "batch_size", "n_epochs")
    assert tuple(entry.algo_kwargs[k] for k in named) == (64, 4096, 5)
    rest = {k: v for k, v in entry.algo_kwargs.items() if k not in named}
    assert rest == {k: v for k, v in shipped.algo_kwargs.items() if k not in named}
    assert entry.n_envs == shipped.n_envs
    assert load_hyperparams("ppo", "shared").to_dict() == shipped.to_dict()  # the file is untouched
    assert benchmark.bench_hyperparams("shared", "ppo").to_dict() == shipped.to_dict()


@pytest.mark.parametrize("kwargs, message", [
    ({"batch_size": 1}, "batch_size=1"),
    ({"n_epochs": 0}, "n_epochs=0"),
    ({"n_steps": 2.5}, "n_steps=2.5"),
    ({"n_steps": True}, "n_steps=True"),
])
def test_bad_overrides_are_refused_by_name(kwargs, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        benchmark.bench_hyperparams("shared", "ppo", **kwargs)


def test_ppo_overrides_of_a_sac_entry_are_refused():
    with pytest.raises(ConfigError, match="PPO keyword"):
        benchmark.bench_hyperparams("slave-only", "sac", n_steps=64)
    assert "n_steps" not in benchmark.bench_hyperparams("slave-only", "sac").algo_kwargs


def test_a_hyperparameter_file_is_read(tiny):
    entry = benchmark.bench_hyperparams("shared", "ppo", tiny, batch_size=16)
    assert entry.n_envs == 2 and entry.algo_kwargs["n_steps"] == 16 and entry.algo_kwargs["batch_size"] == 16
    with pytest.raises(ConfigError, match="no entry"):
        benchmark.bench_hyperparams("slave-only", "ppo", tiny)


@pytest.mark.parametrize("vec_env, kind", [("batched", "batched"), ("dummy", "dummy"), ("auto", "dummy")])
def test_bench_learner_times_the_layout_it_reports(tiny, vec_env, kind):
    result = benchmark.bench_learner("shared", "ppo", 64, vec_env_kind=vec_env, n_envs=3, n_steps=8, batch_size=16,
                                     n_epochs=2, hyperparams_file=tiny)
    assert (result["vec_env"], result["copies"], result["n_steps"], result["batch_size"], result["n_epochs"]) == (
        kind, 3, 8, 16, 2)
    assert result["mujoco_threads"] == 1
    # 3 copies x 2 slots x 8 steps per rollout: learn stops at the first whole rollout past 64
    assert result["timesteps"] == 96
    for key in ("env_only_timesteps_per_second", "learn_wall_time_seconds", "learn_timesteps_per_second",
                "learn_env_steps_per_second"):
        assert math.isfinite(result[key]) and result[key] > 0, key
    # SB3 counts two agent-steps per env step on the shared learner
    assert result["learn_timesteps_per_second"] == pytest.approx(2 * result["learn_env_steps_per_second"])
    assert result["learn_timesteps_per_second"] == pytest.approx(96 / result["learn_wall_time_seconds"])


def test_bench_learner_passes_mujoco_threads_to_the_batched_env(tiny):
    result = benchmark.bench_learner("shared", "ppo", 16, vec_env_kind="batched", n_envs=2, hyperparams_file=tiny,
                                     mujoco_threads=2)
    assert result["mujoco_threads"] == 2


def _row(rate, shipped=False, shape="4 x 256", env="shared"):
    return {"env": env, "algo": "ppo", "vec_env": "dummy" if shipped else "batched", "shipped": shipped,
            "shape": shape, "mujoco_threads": 1, "timesteps": 1000, "learn_wall_time_seconds": 1.0,
            "learn_timesteps_per_second": 2 * rate, "learn_env_steps_per_second": rate,
            "env_only_timesteps_per_second": 10 * rate}


def test_ratios_are_to_the_median_of_the_shipped_repeats_of_the_same_learner():
    rows = [_row(1000.0, shipped=True), _row(4000.0), _row(3000.0, shipped=True), _row(6000.0),
            _row(2000.0, shipped=True), _row(5000.0, env="slave-only")]
    benchmark.add_ratios(rows)
    assert rows[1]["ratio_to_shipped"] == pytest.approx(2.0)  # 4,000 / median(1,000, 3,000, 2,000)
    assert rows[3]["ratio_to_shipped"] == pytest.approx(3.0)
    assert "ratio_to_shipped" not in rows[0] and "ratio_to_shipped" not in rows[5]  # no shipped slave-only row
    table = benchmark.format_results(rows)
    assert table.splitlines()[0].endswith("x shipped |")
    assert "| 2.00 |" in table and "| 3.00 |" in table and "1 (shipped)" in table
    summary = benchmark.summary(rows)
    assert "median 5,000 env-steps/s in learn over 2 repeat(s); 2.50x the shipped entry" in summary
    assert "median 2,000 env-steps/s in learn over 3 repeat(s); the shipped entry" in summary
    assert summary.splitlines()[-1].endswith("over 1 repeat(s)")


def test_format_results_without_shipped_rows_has_no_ratio_column():
    table = benchmark.format_results([_row(1500.0, shape="32 x 32")])
    assert "x shipped" not in table
    assert "| shared | ppo | batched (1 MuJoCo threads) | 32 x 32 | 1,000 | 1.0 | 3,000 | 1,500 | 15,000 |" in table


def test_main_times_the_shipped_entry_alongside_the_candidate(tiny, capsys):
    assert benchmark.main(["--env", "shared", "--against-shipped", "--vec-env", "batched", "--hyperparams", str(tiny),
                           "--n-envs", "2", "--batch-size", "16", "--timesteps", "32"]) == 0
    out = capsys.readouterr().out
    # the shipped entry as train runs it: auto batches its 4 copies
    assert "| shared | ppo | batched (1 MuJoCo threads) | 4 x 256, batch 512, 10 epochs (shipped) |" in out
    assert "| shared | ppo | batched (1 MuJoCo threads) | 2 x 16, batch 16, 1 epochs |" in out
    assert "x the shipped entry" in out


@pytest.mark.parametrize("argv, message", [
    (["--env", "shared", "--batch-size", "1"], "batch_size=1"),
    (["--env", "slave-only", "--algo", "sac", "--n-steps", "64"], "PPO keyword"),
    (["--env", "shared", "--n-epochs", "0"], "must be at least 1"),
    (["--env", "shared", "--timesteps", "many"], "not a whole number"),
    (["--env", "shared", "--seed", "-1"], "must be at least 0"),
])
def test_main_refuses_bad_arguments_before_timing_anything(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        benchmark.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr()
    assert message in err.err and "|" not in err.out
