"""Scenario YAMLs, overrides and strict validation."""

import math
from pathlib import Path

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.core.config import config_to_yaml, load_config, read_yaml, scenario_path
from cable_comanip_env.core.params import ConfigError, EnvConfig

CONFIGS = sorted((Path(__file__).resolve().parent.parent / "configs").glob("*.yaml"))


def test_paper_scenario_is_table_one():
    config = load_config("paper_regulation")
    assert config.load.mass == 0.9 and config.load.inertia == (0.112, 5.681, 5.681)
    assert config.load.anchor_offset == 0.433
    assert [c.stiffness for c in config.cables] == [20.0, 20.0]
    assert [c.rest_length for c in config.cables] == [1.0, 1.0]
    assert [r.mass for r in config.robots] == [1.02, 0.993]
    master, slave = config.gains
    np.testing.assert_array_equal(master.inertia, 3 * np.eye(3))
    np.testing.assert_array_equal(master.damping, 18 * np.eye(3))
    np.testing.assert_array_equal(master.stiffness, 15 * np.eye(3))
    np.testing.assert_array_equal(slave.inertia, 0.5 * np.eye(3))
    np.testing.assert_array_equal(slave.damping, 1.3 * np.eye(3))
    assert slave.is_zero_stiffness
    assert config.task.target_position == (0.3, 0.3, 0.2)
    np.testing.assert_allclose(config.task.target_rpy, [0.0, math.pi / 8, math.pi / 7])
    assert config.task.internal_force == 1.5
    assert load_config(None) == config  # the YAML restates the defaults


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_yaml_loads_and_steps(path):
    env = cable_comanip_env.parallel_env(str(path))
    observations, _ = env.reset(seed=0)
    for _ in range(5):
        observations, rewards, *_ = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert all(np.isfinite(o).all() for o in observations.values())
    assert scenario_path(path.stem) is not None


def test_yaml_round_trip(tmp_path):
    config = load_config(internal_force=-0.5, cables__slave__stiffness=25.0,
                         gains={"slave": {"damping": [1.0, 2.0, 3.0]}})
    file = tmp_path / "round.yaml"
    file.write_text(config_to_yaml(config))
    assert load_config(file) == config


def test_plain_keyword_overrides():
    env = cable_comanip_env.parallel_env(internal_force=0.0, time_limit=10.0)
    assert env.config.task.internal_force == 0.0
    assert env.max_episode_steps == 500
    env = cable_comanip_env.parallel_env(load={"mass": 1.2}, robots__slave__max_acceleration=5.0)
    assert env.config.load.mass == 1.2 and env.config.robots[1].max_acceleration == 5.0
    assert env.config.robots[1].mass == 0.993  # untouched per-agent defaults survive


@pytest.mark.parametrize("overrides, message", [
    ({"internal_forse": 1.0}, "unknown override 'internal_forse'; did you mean 'internal_force'"),
    ({"mass": 1.0}, "ambiguous"),
    ({"load": {"mas": 1.0}}, "unknown config key 'load.mas'; did you mean 'mass'"),
    ({"load": {"mass": -1.0}}, r"load: load.mass=-1.0 must be > 0"),
    ({"load": {"mass": 0.0}}, "must be > 0"),
    ({"cables__master__stiffness": 0.0}, r"cables.master: cable.stiffness=0.0 must be > 0"),
    ({"cables__slave__rest_length": -1.0}, "rest_length"),
    ({"gains__master__stiffness": 0.0}, "gains.master.stiffness.*positive definite"),
    ({"gains__slave__damping": [1.0, -1.0, 1.0]}, "gains.slave: gains.damping.*not positive definite"),
    ({"gains__slave__inertia": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
    ({"gains__master__inertia": [[1, 2]]}, "3x3"),
    ({"physics_step": 0.003}, "control_period=0.02 is not a whole multiple of task.physics_step=0.003"),
    ({"load": {"inertia": [0.1, 0.1, 5.0]}}, "triangle inequality"),
    ({"target_position": [0.0, 0.0, 9.0]}, "outside the workspace"),
    ({"time_limit": float("nan")}, "not finite"),
    ({"reward__mode": "selfish"}, "reward.mode='selfish' must be one of"),
    ({"slave_knows_target_position": "yes"}, "true or false"),
    ({"internal_force": "strong"}, "is not a number"),
])
def test_invalid_configs_name_the_field(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(**overrides)


def test_yaml_must_be_a_mapping(tmp_path):
    file = tmp_path / "list.yaml"
    file.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must hold a YAML mapping"):
        load_config(file)
    file.write_text("task: [1, 2]\n")
    with pytest.raises(ConfigError, match="task must be a mapping"):
        load_config(file)


def test_yaml_is_loaded_safely(tmp_path):
    file = tmp_path / "evil.yaml"
    file.write_text("task: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(file)


def test_unknown_scenario_lists_the_available_ones():
    with pytest.raises(ConfigError, match="unknown scenario 'paper_regulatoin'.*paper_regulation"):
        load_config("paper_regulatoin")
    with pytest.raises(ConfigError, match="does not exist"):
        load_config("missing/file.yaml")


def test_config_errors_are_value_errors():
    assert issubclass(ConfigError, ValueError)
    with pytest.raises(ValueError):
        cable_comanip_env.parallel_env(control_period=0.0)


def test_empty_yaml_means_defaults(tmp_path):
    file = tmp_path / "empty.yaml"
    file.write_text("")
    assert read_yaml(file) == {}
    assert load_config(file) == EnvConfig()
