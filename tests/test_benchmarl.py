"""BenchMARL out of the box: the shipped tasks (cable_comanip_env.benchmarl), their specs, and MAPPO and
IPPO running on them.

The import-error test runs in the main suite; the rest is marked ``clients`` and skips without BenchMARL
(the ``benchmarl`` extra). BenchMARL 1.5 pins torchrl<0.12, older than the ``clients`` extra's, so CI runs
``pytest -m clients tests/test_benchmarl.py`` in a venv of its own (``.ci/run``).
"""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path

import pytest

from cable_comanip_env.core.config import ConfigError

try:  # the experiments' recorder is a BenchMARL callback; BenchMARL pickles callbacks, so it is module-level
    from benchmarl.experiment.callback import Callback
except ImportError:  # those tests skip
    Callback = object

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.stem for p in (ROOT / "configs").glob("*.yaml"))


def _module():
    pytest.importorskip("benchmarl", reason="BenchMARL is not installed (the benchmarl extra)")
    return importlib.import_module("cable_comanip_env.benchmarl")


def test_without_benchmarl_the_import_error_says_what_to_install(monkeypatch):
    for name in ("cable_comanip_env.benchmarl", "cable_comanip_env.envs.benchmarl_task"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.setitem(sys.modules, "benchmarl", None)  # import benchmarl -> ImportError
    monkeypatch.setitem(sys.modules, "benchmarl.environments.common", None)
    with pytest.raises(ImportError, match=r'pip install "cable-comanip-env\[benchmarl\]"'):
        importlib.import_module("cable_comanip_env.benchmarl")


@pytest.mark.clients
def test_a_task_per_shipped_scenario():
    module = _module()
    assert sorted(task.name.lower() for task in module.CableComanipTask) == SHIPPED
    for task in module.CableComanipTask:
        task_class = task.get_task()
        assert isinstance(task_class, module.CableComanipClass)
        assert task_class.scenario == task.name.lower() and task_class.config == module.DEFAULT_CONFIG
        assert task_class.env_name() == "cable_comanip"


@pytest.mark.clients
def test_episode_lengths():
    module = _module()
    task = module.CableComanipTask
    assert task.PAPER_REGULATION.get_task().max_steps(None) == 2000  # 40 s of 0.02 s
    assert task.PAPER_TRANSPORT.get_task().max_steps(None) == 3000  # 60 s
    assert task.PAPER_NOISE.get_task({"max_cycles": 8}).max_steps(None) == 8
    assert task.PAPER_REGULATION.get_task({"overrides": {"time_limit": 1.0}}).max_steps(None) == 50


@pytest.mark.clients
def test_specs_of_a_group_per_agent():
    module = _module()
    task = module.CableComanipTask.PAPER_REGULATION.get_task({"max_cycles": 5})
    assert task.supports_continuous_actions() and not task.supports_discrete_actions()
    env = task.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    assert task.group_map(env) == {"master": ["master"], "slave": ["slave"]} == env.group_map
    observations = task.observation_spec(env)
    assert set(observations.keys()) == {"master", "slave"}
    assert observations["master", "observation"].shape == (1, 18)
    assert observations["slave", "observation"].shape == (1, 15)
    assert set(observations["master"].keys()) == {"observation"}
    assert task.state_spec(env)["state"].shape == (39,)
    infos = task.info_spec(env)
    assert {"is_success", "load_position_error", "termination_code"} <= set(infos["slave", "info"].keys())
    actions = task.action_spec(env)
    for group in ("master", "slave"):
        spec = actions[group, "action"]
        assert spec.shape == (1, 3)
        assert float(spec.space.low.min()) == -1.0 and float(spec.space.high.max()) == 1.0
    assert task.action_mask_spec(env) is None
    rollout = env.rollout(7, break_when_any_done=False)  # one episode of 5 steps, then a reset
    assert rollout["next", "done"].squeeze(-1).tolist() == [False] * 4 + [True] + [False] * 2
    env.close()


@pytest.mark.clients
def test_specs_of_one_group():
    module = _module()
    task = module.CableComanipTask.PAPER_REGULATION.get_task({"one_group": True, "max_cycles": 5})
    env = task.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    assert task.group_map(env) == {module.ONE_GROUP: ["master", "slave"]} == env.group_map
    assert task.observation_spec(env)[module.ONE_GROUP, "observation"].shape == (2, 20)
    assert task.action_spec(env)[module.ONE_GROUP, "action"].shape == (2, 3)
    env.close()


@pytest.mark.clients
def test_the_copies_of_one_env_function_start_apart_and_reproducibly():
    module = _module()
    from torchrl.envs import SerialEnv

    task = module.CableComanipTask.PAPER_REGULATION.get_task({"max_cycles": 5})

    def starts(seed):
        env = SerialEnv(3, task.get_env_fun(num_envs=3, continuous_actions=True, seed=seed, device="cpu"))
        state = env.reset()["state"]
        env.close()
        return state

    first, again = starts(4), starts(4)
    assert (first == again).all()
    load = first[:, 18:21]  # the load's position in env.state()
    assert not (load[0] == load[1]).all() and not (load[1] == load[2]).all()


@pytest.mark.clients
def test_overrides_reach_the_env():
    module = _module()
    task = module.CableComanipTask.PAPER_REGULATION.get_task({"overrides": {"internal_force": 0.25}})
    env = task.make_parallel_env()
    assert env.config.task.internal_force == 0.25
    assert env.info_format == "numeric" and env.render_mode == "rgb_array"
    # the env's rendering keywords ride along (for BenchMARL's evaluation videos)
    task = module.CableComanipTask.PAPER_REGULATION.get_task({"overrides": {"camera": "side", "render_width": 320}})
    env = task.make_parallel_env()
    assert env.camera == "side" and env.render_width == 320
    assert task.max_steps(None) == 2000
    with pytest.raises(ValueError, match="camera="):
        module.CableComanipTask.PAPER_REGULATION.get_task({"overrides": {"camera": "nope"}})


@pytest.mark.clients
@pytest.mark.parametrize("config, message", [
    ({"max_cycle": 5}, "unknown task config keys"),
    ({"max_cycles": 0}, "max_cycles=0"),
    ({"max_cycles": 2.5}, "max_cycles="),
    ({"one_group": "yes"}, "one_group="),
    ({"overrides": [("internal_force", 1.0)]}, "overrides="),
    ({"overrides": {"info_format": "readable"}}, "may not set"),
    ({"overrides": {"max_cycles": 5}}, "may not set"),
    ({"max_cycles": 5, "overrides": {"time_limit": 3.0}}, "max_cycles=5 and a time_limit"),
    ("paper_regulation", "must be a mapping"),
])
def test_bad_task_configs_are_refused(config, message):
    module = _module()
    with pytest.raises(ValueError, match=message):
        module.CableComanipTask.PAPER_REGULATION.get_task(config)


@pytest.mark.clients
def test_a_bad_override_is_refused_before_any_experiment():
    module = _module()
    with pytest.raises(ConfigError, match="internal_forc"):
        module.CableComanipTask.PAPER_REGULATION.get_task({"overrides": {"internal_forc": 1.0}})


@pytest.mark.clients
def test_a_task_name_that_is_no_scenario_is_refused():
    module = _module()
    with pytest.raises(ValueError, match="names no shipped scenario"):
        module.CableComanipClass("PAPER_NOTHING", {})


@pytest.mark.clients
def test_get_from_yaml(tmp_path):
    module = _module()
    path = tmp_path / "task.yaml"
    path.write_text("max_cycles: 12\none_group: true\noverrides:\n  internal_force: 0.5\n", encoding="utf-8")
    task = module.CableComanipTask.PAPER_NOISE.get_from_yaml(str(path))
    assert task.config == {"max_cycles": 12, "one_group": True, "overrides": {"internal_force": 0.5}}
    assert task.max_steps(None) == 12
    path.write_text("max_cycles: 12\nepisodes: 3\n", encoding="utf-8")
    with pytest.raises(ValueError, match="unknown task config keys"):
        module.CableComanipTask.PAPER_NOISE.get_from_yaml(str(path))


# ----------------------------------------------------------------------------- experiments
FRAMES_PER_BATCH = 20
EPISODE = 8  # control steps: episodes end inside each batch of 2 envs x 10 steps


class Record(Callback):
    """What an experiment collected, trained on and evaluated."""

    def __init__(self):
        super().__init__()
        self.batches, self.training, self.evaluations = [], [], []

    def on_batch_collected(self, batch):
        self.batches.append(batch)

    def on_train_end(self, training_td, group):
        self.training.append((group, training_td))

    def on_evaluation_end(self, rollouts):
        self.evaluations.append(rollouts)


def _experiment(module, algorithm, task_config, tmp_path):
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    config = ExperimentConfig.get_from_yaml()
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    config.max_n_iters, config.max_n_frames = 2, None
    config.on_policy_collected_frames_per_batch = FRAMES_PER_BATCH
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_n_minibatch_iters, config.on_policy_minibatch_size = 1, 10
    config.evaluation, config.evaluation_interval, config.evaluation_episodes = True, FRAMES_PER_BATCH, 1
    config.render = False
    config.loggers, config.create_json = ["csv"], False
    config.checkpoint_interval, config.checkpoint_at_end = 0, False
    config.save_folder = str(tmp_path)
    model = MlpConfig.get_from_yaml()
    model.num_cells = [16]
    record = Record()
    task = module.CableComanipTask.PAPER_REGULATION.get_task({"max_cycles": EPISODE, **task_config})
    experiment = Experiment(task=task, algorithm_config=algorithm.get_from_yaml(), model_config=model, seed=0,
                            config=config, callbacks=[record])
    return experiment, record


@pytest.mark.clients
@pytest.mark.parametrize("algorithm_name, task_config", [("MappoConfig", {}), ("IppoConfig", {}),
                                                         ("MappoConfig", {"one_group": True})])
def test_ppo_runs_two_iterations(algorithm_name, task_config, tmp_path):
    module = _module()
    import benchmarl.algorithms
    import torch

    algorithm = getattr(benchmarl.algorithms, algorithm_name)
    experiment, record = _experiment(module, algorithm, task_config, tmp_path)
    experiment.run()
    assert experiment.n_iters_performed == 2
    assert experiment.total_frames == 2 * FRAMES_PER_BATCH
    groups = {module.ONE_GROUP} if task_config.get("one_group") else {"master", "slave"}
    assert {group for group, _ in record.training} == groups and len(record.training) == 2 * len(groups)
    for _, training in record.training:
        for loss in ("loss_objective", "loss_critic"):
            assert torch.isfinite(training[loss]).all(), loss
    for batch in record.batches:
        assert batch["next", "done"].any()  # episodes of 8 steps end inside a batch of 10 steps per env
        for group in groups:
            assert torch.isfinite(batch["next", group, "reward"]).all()
        metrics = module.CableComanipClass.log_info(batch)
        assert set(metrics) == {"collection/success_rate", "collection/final_load_position_error"}
        assert all(math.isfinite(value) for value in metrics.values())
    # the evaluations (after each iteration) roll out one whole episode: max_steps is the episode's length
    assert len(record.evaluations) == 2
    assert all(rollout.batch_size[-1] == EPISODE for rollouts in record.evaluations for rollout in rollouts)
    assert math.isfinite(experiment.mean_return)
