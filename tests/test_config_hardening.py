"""Hardening of the config layer: bounded YAML, real bounded numbers, stable steps, short messages.

Each test here failed before the hardening (fuzzing found the inputs): an alias bomb, huge or
deep YAML, a long scenario name, numbers that are not numbers, episodes and steps that overflow,
a step beyond the cables' stability limit, gains that make the baseline emit inf.
"""

import copy
import itertools
import math
import tracemalloc

import mujoco
import numpy as np
import pytest

import cable_comanip_env
from baselines.admittance import AdmittancePolicy
from cable_comanip_env.core import params
from cable_comanip_env.core.config import (
    MAX_YAML_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    config_to_dict,
    config_to_yaml,
    load_config,
    overrides_to_tree,
    read_yaml,
)
from cable_comanip_env.core.params import AGENTS, ConfigError, EnvConfig, max_stable_physics_step
from cable_comanip_env.core.validation import QUOTE_LIMIT, quote

MESSAGE_LIMIT = 600  # characters: a refusal is a readable line or two, never a dump of the value


def refusal(message=None, **overrides):
    """The ConfigError that load_config(**overrides) raises (checked short)."""
    with pytest.raises(ConfigError, match=message) as caught:
        load_config(**overrides)
    text = str(caught.value)
    assert len(text) < MESSAGE_LIMIT, text[:200]
    return text


# --- YAML ---------------------------------------------------------------------------------------

# "Billion laughs" inside a real field: 9 levels of 9 aliases, 9^9 "lol"s once expanded. The
# unbounded loader built it, then spent 7.8 s and 1.3 GB writing its repr into the error message.
BILLION_LAUGHS = "task:\n  internal_force: [" + ", ".join(
    ['&a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    + [f"&{b} [{','.join(['*' + a] * 9)}]" for a, b in zip("abcdefgh", "bcdefghi")]) + "]\n"


def test_alias_bomb_is_refused_during_composition(tmp_path):
    file = tmp_path / "bomb.yaml"
    file.write_text(BILLION_LAUGHS)
    assert len(BILLION_LAUGHS) < 400
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=r"anchors and aliases .* not allowed in scenario files \(line 2"):
            load_config(file)
        # where aliases are allowed (hyperparameter files), their expansion is bounded instead
        with pytest.raises(ConfigError, match=f"expands to more than {MAX_YAML_NODES} nodes"):
            read_yaml(file)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6  # bytes; the unbounded loader needed 1.3 GB


def test_bounded_aliases_still_work_where_allowed(tmp_path):
    file = tmp_path / "hyper.yaml"
    file.write_text("default: &default {gamma: 0.99, n_steps: 64}\nppo:\n  <<: *default\n  n_steps: 128\n")
    assert read_yaml(file) == {"default": {"gamma": 0.99, "n_steps": 64}, "ppo": {"gamma": 0.99, "n_steps": 128}}
    file.write_text("a: &a [1, *a]\n")
    with pytest.raises(ConfigError, match="refers to a node that contains it"):
        read_yaml(file)
    # each anchor wraps the previous one: real nesting 2, expanded nesting one more per line
    file.write_text("\n".join(["a0: &a0 1"] + [f"a{i}: &a{i} [*a{i - 1}]" for i in range(1, 40)]) + "\n")
    with pytest.raises(ConfigError, match=f"expands to more than {MAX_YAML_DEPTH} levels"):
        read_yaml(file)
    file.write_text("task:\n  internal_force: &f 1.0\n")
    with pytest.raises(ConfigError, match="not allowed in scenario files"):
        load_config(file)


def test_file_size_is_bounded_before_parsing(tmp_path):
    file = tmp_path / "big.yaml"
    file.write_text("task: {target_position: [" + "1, " * (MAX_YAML_BYTES // 3 + 10) + "]}\n")
    with pytest.raises(ConfigError, match=f"larger than {MAX_YAML_BYTES} bytes"):
        load_config(file)


def test_node_count_is_bounded(tmp_path):
    file = tmp_path / "long.yaml"
    file.write_text("task:\n  target_position: [" + "1, " * 200_000 + "]\n")
    assert file.stat().st_size < MAX_YAML_BYTES
    with pytest.raises(ConfigError, match=f"more than {MAX_YAML_NODES} YAML nodes"):
        load_config(file)


@pytest.mark.parametrize("text", [
    "a: " + "[" * 1000 + "]" * 1000,
    "a: " + "{b: " * 1000 + "1" + "}" * 1000,
    "".join("  " * i + f"k{i}:\n" for i in range(MAX_YAML_DEPTH + 2)) + "  " * (MAX_YAML_DEPTH + 2) + "leaf\n",
], ids=["flow-lists", "flow-maps", "block-maps"])
def test_nesting_is_bounded(tmp_path, text):
    file = tmp_path / "deep.yaml"
    file.write_text(text)
    with pytest.raises(ConfigError, match=f"nested more than {MAX_YAML_DEPTH} levels"):
        load_config(file)


def test_nesting_within_the_bound_is_read(tmp_path):
    file = tmp_path / "nested.yaml"
    file.write_text("a: " + "[" * (MAX_YAML_DEPTH - 1) + "1" + "]" * (MAX_YAML_DEPTH - 1) + "\n")
    tree = read_yaml(file)
    depth, node = 0, tree["a"]
    while isinstance(node, list):
        depth, node = depth + 1, node[0]
    assert (depth, node) == (MAX_YAML_DEPTH - 1, 1)  # plus the top-level mapping: MAX_YAML_DEPTH
    file.write_text("a: " + "[" * MAX_YAML_DEPTH + "1" + "]" * MAX_YAML_DEPTH + "\n")
    with pytest.raises(ConfigError, match="nested more than"):
        read_yaml(file)


def test_long_scalars_are_refused_and_quoted_short(tmp_path):
    file = tmp_path / "scalar.yaml"
    file.write_text("task: {internal_force: '" + "x" * 100_000 + "'}\n")
    with pytest.raises(ConfigError, match="a scalar of 100000 characters") as caught:
        load_config(file)
    assert len(str(caught.value)) < MESSAGE_LIMIT


def test_unreadable_files_are_config_errors(tmp_path):
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(ConfigError, match="cannot read"):
        read_yaml(tmp_path / "dir.yaml")
    with pytest.raises(ConfigError, match="cannot read"):
        read_yaml(tmp_path / "missing.yaml")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"task: {internal_force: \xff\xfe}\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_config(binary)
    binary.write_bytes(b"task: {internal_force: 1.0\x00}\n")  # PyYAML's reader refuses it on construction
    with pytest.raises(ConfigError, match="not valid YAML: unacceptable character"):
        load_config(binary)


@pytest.mark.parametrize("scenario, message", [
    ("x" * 5000, "too long"),
    ("x" * 300 + ".yaml", "File name too long"),
    ("x" * 65, "must be 1 to 64 letters"),
    ("paper regulation", "must be 1 to 64 letters"),
    ("", "must be 1 to 64 letters"),
    ("a\0b.yaml", "cannot be used|does not exist"),
    (42, "scenario must be a name, a path"),
    (["paper_regulation"], "scenario must be a name, a path"),
])
def test_scenario_names_are_bounded(scenario, message):
    with pytest.raises(ConfigError, match=message) as caught:
        load_config(scenario)
    assert len(str(caught.value)) < MESSAGE_LIMIT


def test_numbers_written_like_1e_3_are_numbers(tmp_path):
    """PyYAML reads 1e-3 as a string; such numeric strings are accepted as numbers everywhere."""
    file = tmp_path / "strings.yaml"
    file.write_text("load: {mass: 9e-1, inertia: [1.12e-1, '5.681', 5.681]}\n"
                    "gains: {slave: {damping: [13e-1, 1.3, 1.3]}}\ntask: {physics_step: 2e-3}\n")
    config = load_config(file)
    assert config == load_config(None)
    assert isinstance(config.load.mass, float) and config.task.physics_step == 0.002
    assert load_config(internal_force="1.5e0").task.internal_force == 1.5
    refusal("is not a number", internal_force="1.5 N")
    refusal("not finite", internal_force="1e400")


# --- numbers ------------------------------------------------------------------------------------

def _leaves(tree, prefix=()):
    for key, value in tree.items():
        if isinstance(value, dict):
            yield from _leaves(value, prefix + (key,))
        else:
            yield prefix + (key,), value


def _numeric(value) -> bool:
    """A number, or (nested) lists of numbers: the leaves every bad number must be refused at."""
    if isinstance(value, (list, tuple)):
        return all(_numeric(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# Optional fields (None by default: the controller's beliefs, 3-D anchors, a start pose) and
# names (robot_model, mode, ...) are not numbers; their own tests cover them.
NUMERIC_LEAVES = ["__".join(p) for p, value in _leaves(config_to_dict(EnvConfig())) if _numeric(value)]
# Each case builds its value anew, so that a call cannot spoil the next case's (built rather than
# deep-copied: a deep copy of the 100,000-item list took 24 ms a case, 1.5 s of the suite).
BAD_NUMBERS = {
    "int-too-big-for-float": lambda: 10**400,
    "int-too-big-to-print": lambda: 10**5000,
    "complex": lambda: 1j,
    "dict": lambda: {"a": 1.0},
    "none": lambda: None,
    "bool": lambda: True,
    "long-string": lambda: "x" * 5000,
    "huge-list": lambda: [1.0] * 100_000,
    "deep-list": lambda: [[[[[[[[[[1.0]]]]]]]]]],
    "inf": lambda: math.inf,
    "nan": lambda: math.nan,
    "too-large": lambda: 1e300,
}


# reward.* is validated by core/reward_weights.py, whose messages quote with repr() (refused for
# ints of more than 4300 digits): that one combination is left to that module's own tests.
# load.inertia may be None: the load shape's default inertia (tested in test_n_robots.py).
NUMBER_CASES = [(leaf, kind) for leaf in NUMERIC_LEAVES for kind in BAD_NUMBERS
                if not (kind == "int-too-big-to-print" and leaf.startswith("reward__"))
                and not (kind == "none" and leaf == "load__inertia")]


@pytest.mark.parametrize("leaf, kind", NUMBER_CASES)
def test_every_number_refuses_non_numbers_with_a_short_config_error(leaf, kind):
    """No OverflowError, TypeError or RecursionError: a ConfigError naming the field, quoted short."""
    value = BAD_NUMBERS[kind]()
    text = refusal(None, **{leaf: value})
    field = leaf.split("__")[-1]
    assert field in text, text
    assert "x" * (QUOTE_LIMIT + 1) not in text and "1.0, " * 20 not in text


@pytest.mark.parametrize("overrides", [
    {"load": {"mass": True}},
    {"load": {"inertia": [True, 5.681, 5.681]}},
    {"gains__master__stiffness": [[15.0, 0, 0], [0, 15.0, 0], [0, 0, np.True_]]},
    {"internal_force": np.bool_(False)},
])
def test_bools_are_not_numbers(overrides):
    refusal("must be a number, not a bool", **overrides)


def test_numpy_numbers_are_numbers():
    config = load_config(load={"mass": np.float32(0.9), "inertia": np.array([0.112, 5.681, 5.681])},
                         gains__slave__inertia=np.array(0.5), slave_knows_target_position=np.True_)
    assert config.load.mass == pytest.approx(0.9) and type(config.load.mass) is float
    assert config.gains[1] == load_config(None).gains[1]
    assert config.task.slave_knows_target_position is True


@pytest.mark.parametrize("overrides, message", [
    ({"time_limit": 1.7e308}, r"time_limit=1.7e\+308 is too large \(at most 1e\+06\)"),
    ({"time_limit": 1e6, "control_period": 1e-4, "physics_step": 1e-5}, r"1e\+10 control steps.*at most 1e\+08"),
    ({"physics_step": 1e-12}, r"physics_step=1e-12 must be >= 1e-06"),
    ({"physics_step": 1e-6, "control_period": 1.0}, "1000000 physics steps.*at most 100000"),
    ({"target_position": [1e5, 0.0, 0.0]}, "at most 10000 per axis"),
    ({"workspace_low": [-1e300, -5.0, -5.0]}, "at most 10000 per axis"),
    ({"load": {"mass": 1e10}}, r"load.mass=1e\+10 is too large \(at most 1e\+09\)"),
    ({"cables__slave__rest_length": 1e7}, r"at most 1e\+06"),
    ({"cables__slave__stiffness": 1e-6}, r"stiffness=1e-06 must be >= 0.001"),
    ({"cables__slave__breaking_tension": 1e9}, r"reach .* too long"),
    ({"robots__master__max_acceleration": 1e-9}, "must be >= 0.001"),
    ({"internal_force": -1e10}, "too large in magnitude"),
    ({"load": {"mass": 1e9}, "cables__master__stiffness": 0.01},
     r"cables.master: the start tension .* 4.91e\+09 N\) stretches cable.stiffness=0.01 N/m by up to 4.91e\+11 m"),
    ({"internal_force": 1e9, "cables__master__stiffness": 2e4, "cables__slave__stiffness": 0.01},
     r"cables.slave: the start tension"),
    ({"robots__master__max_acceleration": 1e9, "physics_step": 0.1, "control_period": 100.0, "time_limit": 1e3},
     r"robots.master.max_acceleration: an acceleration of 1e\+09 m/s\^2 gains 1e\+11 m/s in one "
     r"task.control_period=100 s and travels 5e\+12 m; each must be at most 1e\+09"),
    ({"load": {"mass": 1e-3, "inertia": [1e-3] * 3}, "cables__slave__breaking_tension": 1.9e7},
     r"the load pulled by its cables at breaking tension .* an acceleration of 1.9e\+10 m/s\^2"),
    ({"load": {"mass": 10.0, "anchor_offset": 1e3, "inertia": [1e3] * 3}, "cables__slave__breaking_tension": 1e9,
      "cables__slave__stiffness": 1e4, "physics_step": 1e-4},
     r"the load turned by its cables .* rad/s\^2"),
])
def test_bounds_refuse_what_would_overflow(overrides, message):
    refusal(message, **overrides)


def test_the_bounds_themselves_are_accepted_and_simulate():
    assert load_config(time_limit=1e6).task.max_episode_steps == 5 * 10**7
    env = cable_comanip_env.parallel_env(time_limit=1e4, physics_step=1e-6, control_period=1e-4)
    assert env.max_episode_steps == 10**8 and env.config.task.frame_skip == 100
    observations, _ = env.reset(seed=0)
    for _ in range(3):
        observations, rewards, terminations, truncations, infos = env.step(
            {a: np.zeros(3, np.float32) for a in env.agents})
    assert all(np.isfinite(o).all() for o in observations.values()) and not any(terminations.values())


# --- the cables' stable step --------------------------------------------------------------------

def test_table_one_stable_step_is_one_over_omega():
    config = load_config(None)
    load = config.load
    omega = math.sqrt(40.0 * (1 / 0.9 + 0.433**2 / 5.681))
    assert max_stable_physics_step(load, config.cables) == pytest.approx(1 / omega, rel=1e-12)
    assert max_stable_physics_step(load, config.cables) == pytest.approx(0.1478, abs=1e-4)


def test_shipped_scenarios_are_within_the_stable_step():
    for name in cable_comanip_env.available_scenarios():
        config = load_config(name)
        assert config.task.physics_step < max_stable_physics_step(config.load, config.cables) / 10


@pytest.mark.parametrize("stiffness, message", [
    (1e12, r"stiffness=1e\+12 is too large"),
    (1e6, r"physics_step=0.002 s is beyond the stability limit of the cables: stiffness 1e\+06 \+ 1e\+06 N/m"
          r".*needs physics_step <= 0.000661 s"),
])
def test_stiff_cables_need_a_small_step(stiffness, message):
    refusal(message, cables__master__stiffness=stiffness, cables__slave__stiffness=stiffness)
    if stiffness <= 1e9:  # the same cables with a step below the limit are accepted
        load_config(cables__master__stiffness=stiffness, cables__slave__stiffness=stiffness,
                    physics_step=0.0005, control_period=0.02)


def test_a_long_beam_on_a_light_rotor_needs_a_small_step():
    """The rotational mode counts: k d^2 (d the farthest anchor's reach) against the smaller
    inertia normal to the beam."""
    text = refusal("beyond the stability limit", load={"anchor_offset": 1e3, "inertia": [0.01, 0.01, 0.01]})
    assert "reach=1000 m" in text and "J_perp=0.01" in text


def _max_speed(env, step, steps=400, kick=1e-3):
    """Max |qvel| over `steps` MuJoCo steps of `step` s from the reset state with the load kicked down."""
    model, data = env.model, mujoco.MjData(env.model)
    data.qpos[:] = env.data.qpos
    data.qpos[model.joint("load_z").qposadr[0]] -= kick
    model.opt.timestep = step
    speed = 0.0
    for _ in range(steps):
        mujoco.mj_step(model, data)
        speed = max(speed, float(np.abs(data.qvel).max()))
    return speed


def test_the_stability_limit_is_real_and_the_accepted_step_is_stable():
    """Semi-implicit Euler: bounded below 2/omega, exponential growth above. The check accepts the
    limit it computes, which is below 2/omega."""
    k = 1e4
    env = cable_comanip_env.parallel_env(cables__master__stiffness=k, cables__slave__stiffness=k,
                                         physics_step=0.005, control_period=0.02)
    env.reset(seed=0)
    config = env.config
    limit = max_stable_physics_step(config.load, config.cables)
    two_over_omega = 2.0 / math.sqrt(2 * k / config.load.mass)  # the vertical mode of equal taut cables
    assert limit < two_over_omega
    assert _max_speed(env, limit) < 1.0  # m/s: the 1 mm kick rings at omega * 1 mm = 0.15 m/s
    assert _max_speed(env, 0.9 * two_over_omega) < 10.0  # bounded, if amplified near the limit
    assert _max_speed(env, 1.2 * two_over_omega) > 1e3
    with pytest.raises(ConfigError, match="beyond the stability limit"):
        load_config(config, physics_step=0.01)


# --- gains and the baseline's output ------------------------------------------------------------

EXTREME = dict(
    gains={agent: {"inertia": 1e-6, "damping": [[1e6, 0, 0], [0, 1e6, 0], [0, 0, 1e6]], "stiffness": 1e6}
           for agent in AGENTS},
    cables={agent: {"stiffness": 1e-3, "rest_length": 1e5, "breaking_tension": 5e2} for agent in AGENTS},
    robots={agent: {"max_acceleration": 1e-3, "radius": 1e5} for agent in AGENTS},
    load={"anchor_offset": 1e5, "radius": 1e5, "inertia": [1e9, 1e9, 1e9]},
    workspace_low=[-1e4] * 3, workspace_high=[1e4] * 3, max_speed=1e9, internal_force=1e2, physics_step=5e-4,
)


@pytest.mark.parametrize("overrides, message", [
    ({"gains__slave__inertia": 1e-300}, "smallest eigenvalue 1e-300 kg; it must be >= 1e-06"),
    ({"gains__slave__inertia": [1.0, 1.0, 1e-7]}, "it must be >= 1e-06"),
    ({"gains__master__damping": 2e6}, r"entries at most 1e\+06"),
    ({"gains__master__stiffness": [[15.0, 0, 0], [0, 15.0, 0], [0, 0, 1e300]]}, r"entries at most 1e\+06"),
])
def test_gains_that_would_overflow_eq3_are_refused(overrides, message):
    refusal(message, **overrides)


@pytest.mark.parametrize("overrides", [{}, EXTREME], ids=["table-1", "extreme"])
def test_eq3_is_finite_at_every_corner_of_the_observation_space(overrides):
    env = cable_comanip_env.parallel_env(**overrides)
    policy = AdmittancePolicy(env)
    for agent in env.possible_agents:
        space = env.observation_space(agent)
        assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
        layout = env.observation_layout(agent)
        used = np.r_[layout["position"], layout["velocity"], layout["cable_force"], layout["forcing_input"]]
        corners = np.array(list(itertools.product([0, 1], repeat=used.size)), dtype=bool)
        for corner in corners:
            observation = space.high.copy()
            observation[used] = np.where(corner, space.high[used], space.low[used])
            u = policy.agents[agent].acceleration(observation)
            action = policy(agent, observation)
            assert np.isfinite(u).all() and np.isfinite(action).all(), (agent, corner)


# --- everything accepted simulates finitely -----------------------------------------------------

CORNERS = {
    "extreme": EXTREME,
    "light-stiff": dict(load={"mass": 1e-3, "inertia": [1e-3, 1e-3, 1e-3]}, cables__master__stiffness=1.0,
                        cables__slave__stiffness=1.0, physics_step=1e-3),
    "fast-robots": dict(robots={a: {"max_acceleration": 1e9} for a in AGENTS}, max_speed=1e9),
    "stiff-cables": dict(cables={a: {"stiffness": 1e6, "breaking_tension": 4e8} for a in AGENTS},
                         physics_step=5e-4, control_period=0.02),
    "fast-robots-long-period": dict(robots={a: {"max_acceleration": 1e9} for a in AGENTS}, max_speed=1e9,
                                    physics_step=0.01, control_period=1.0, time_limit=100.0),
    "noisy": dict(task__observation_noise={"position": 1e9, "velocity": 1e9, "force": 1e9}),
}


@pytest.mark.parametrize("name", list(CORNERS))
def test_extreme_accepted_configs_simulate_finitely(name):
    env = cable_comanip_env.parallel_env(**CORNERS[name])
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=0)
    for _ in range(20):
        observations, rewards, terminations, truncations, infos = env.step(policy.act(observations))
        assert all(np.isfinite(o).all() for o in observations.values())
        assert all(np.isfinite(r) for r in rewards.values())
        reasons = {info.get("termination_reason") for info in infos.values()}
        assert "non_finite_state" not in reasons, name
        if not env.agents:
            break


def test_extreme_configs_round_trip_through_yaml(tmp_path):
    config = load_config(**EXTREME)
    file = tmp_path / "extreme.yaml"
    file.write_text(config_to_yaml(config))
    assert load_config(file) == config


# --- overrides, messages, agents ----------------------------------------------------------------

def test_refused_overrides_change_nothing():
    base = load_config(internal_force=0.5)
    before = copy.deepcopy(base)
    overrides = {"internal_force": 1.0, "gains": {"master": {"stiffness": [1.0, 2.0]}}, "load": {"mass": 2.0}}
    kept = copy.deepcopy(overrides)
    with pytest.raises(ConfigError, match="gains.master"):
        load_config(base, **overrides)
    assert overrides == kept and base == before
    assert load_config(base, internal_force=1.0).task.internal_force == 1.0


def test_unknown_overrides_keep_their_hint_and_are_quoted_short():
    refusal("unknown override 'internal_forse'; did you mean 'internal_force'", internal_forse=1.0)
    text = refusal("unknown override", **{"y" * 5000: 1.0})
    assert "did you mean" not in text
    text = refusal("unknown config key", load={"mas" + "s" * 5000: 1.0})
    with pytest.raises(ConfigError, match="override names must be strings"):
        overrides_to_tree({1: 2.0})
    with pytest.raises(ConfigError, match="must be a mapping"):
        overrides_to_tree([("internal_force", 1.0)])


def test_quote_is_short_and_never_raises():
    class Broken:
        def __repr__(self):
            raise RuntimeError("no repr")

    deep = []
    for _ in range(5000):
        deep = [deep]
    for value in (10**5000, "z" * 10**6, list(range(10**6)), deep, Broken(), {str(i): i for i in range(1000)}):
        assert len(quote(value)) <= QUOTE_LIMIT + 3
    assert quote(1.5) == "1.5" and quote("abc") == "'abc'"


def test_agents_are_named_in_robot_order():
    config = EnvConfig()
    assert config.agents == AGENTS == ("master", "slave")
    tree = config_to_dict(config)
    for section in ("cables", "robots", "gains"):
        assert tuple(tree[section]) == config.agents
    with pytest.raises(ConfigError, match="one per agent"):
        EnvConfig(cables=(params.CableParams(),))


def test_params_docstring_stands_alone():
    assert "../shared" not in (params.__doc__ or "")
    assert "Tognon" in params.__doc__
