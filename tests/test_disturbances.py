"""Disturbances, sensor faults and per-episode randomisation, each against its definition
(``docs/disturbances.md``; :mod:`cable_comanip_env.task.disturbances`, :mod:`cable_comanip_env.task.sensors`)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.core import frames, statics
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import ConfigError, EnvConfig, RandomizationParams
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.task.disturbances import Disturbances, check_randomization

AGENTS = ("master", "slave")
LEVEL = {"initial_state": {"load_position": [0.2, -0.1, 1.2], "load_rpy": [0.0, 0.0, 0.0]}}
TILTED = {"initial_state": {"load_position": [0.1, 0.0, 1.0], "load_rpy": [0.0, 0.1, 0.2]}}


def make(**overrides) -> CableComanipEnv:
    return cable_comanip_env.parallel_env("paper_regulation", internal_force=1.5, **overrides)


def random_actions(seed: int, steps: int, scale: float = 0.3):
    rng = np.random.default_rng(seed)
    return [{a: (scale * rng.uniform(-1.0, 1.0, 3)).astype(np.float32) for a in AGENTS} for _ in range(steps)]


def measured(observations):
    return {a: observations[a][:9].astype(np.float64) for a in AGENTS}


# ---------------------------------------------------------------------- the default scenario
def test_default_scenario_runs_nothing_per_step(monkeypatch):
    env = make()
    assert not env.task.disturbances.active and not env.task.sensors.active

    def refuse(*args, **kwargs):
        raise AssertionError("a disturbance hook ran in the default scenario")

    for name in ("actuate", "apply"):
        monkeypatch.setattr(env.task.disturbances, name, refuse)
    monkeypatch.setattr(env.task.sensors, "apply", refuse)
    observations, _ = env.reset(seed=0)
    for actions in random_actions(0, 5):
        env.step(actions)


def test_default_draw_is_the_configured_plant_and_draws_nothing():
    config = EnvConfig()
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    draw = Disturbances(config).draw_episode(rng)
    assert rng.bit_generator.state == before
    assert draw.plant == config.plant_model()
    assert draw.force_bias is None and draw.load_inertia is None and draw.first_gust == math.inf


def test_noise_alone_keeps_the_sensor_model_to_the_noise():
    env = cable_comanip_env.parallel_env("paper_noise")
    sensors = env.task.sensors
    assert sensors.active and sensors.enabled
    assert not sensors.delayed and not sensors.biased and not env.task.disturbances.active


# ---------------------------------------------------------------------- constant wrench
@pytest.mark.parametrize("force, torque", [([0.3, -0.2, 1.0], [0.0, 0.0, 0.0]), ([0.0, 0.0, 0.0], [0.05, -0.1, 0.2])])
def test_constant_wrench_reaches_the_load(force, torque):
    """The wrench is in ``xfrc_applied`` for the period, and over one period from rest it changes
    the load's velocity by F T / m_L and its angular velocity by J^-1 R^T tau T (R = I)."""
    pushed, free = make(disturbances={"load_force": force, "load_torque": torque}), make()
    assert pushed.task.disturbances.active
    zero = {a: np.zeros(3, np.float32) for a in AGENTS}
    for env in (pushed, free):
        env.reset(seed=1, options=LEVEL)
        env.step(zero)
    np.testing.assert_array_equal(pushed.task.disturbances.wrench(pushed.physics), force + torque)
    np.testing.assert_array_equal(free.physics.data.xfrc_applied, 0.0)
    period, load = pushed.dt, pushed.config.load
    dv = pushed.physics.load_velocity() - free.physics.load_velocity()
    dw = pushed.physics.load_angular_velocity() - free.physics.load_angular_velocity()
    np.testing.assert_allclose(dv, np.asarray(force) * period / load.mass, rtol=0.01, atol=1e-6)
    np.testing.assert_allclose(dw, np.asarray(torque) * period / np.asarray(load.inertia), rtol=0.01, atol=1e-6)


@pytest.mark.parametrize("internal_force, force", [(1.5, [0.0, 0.0, 1.0]), (3.0, [0.3, -0.2, 1.0])])
def test_constant_force_shifts_the_baseline_equilibrium_as_statics_predicts(internal_force, force):
    """With the admittance baseline at rest: the slave (K_A2 = 0) holds f_2 = f̄_2, so the load's
    force balance f_1 + f_2 + F = m_L g e3 gives f_1 = f̄_1 - F; the master's law at rest,
    K_A1 (p_R1 - p̄_R1) = f̄_1 - f_1, puts it K_A1^-1 F from p̄_R1; the torque balance aligns the
    beam with f_1 - f_2."""
    force = np.asarray(force)
    env = cable_comanip_env.parallel_env("paper_regulation", internal_force=internal_force, time_limit=100.0,
                                         disturbances={"load_force": force.tolist()})
    target = env.target
    observations, _ = env.reset(seed=0, options={"initial_state": {
        "load_position": target.load_position, "load_rpy": env.config.task.target_rpy}})
    policy = AdmittancePolicy(env)
    for _ in range(5000):
        observations, _, terminated, truncated, _ = env.step(policy.act(observations))
        assert not terminated["master"]
    physics = env.physics
    forces = physics.cable_forces()
    np.testing.assert_allclose(forces[0], target.cable_forces[0] - force, atol=1e-4)
    np.testing.assert_allclose(forces[1], target.cable_forces[1], atol=1e-4)
    shift = np.linalg.solve(np.asarray(env.config.gains[0].stiffness), force)
    assert np.linalg.norm(shift) > 0.06  # the prediction is far from the undisturbed equilibrium
    np.testing.assert_allclose(physics.robot_positions()[0], target.robot_positions[0] + shift, atol=1e-5)
    difference = forces[0] - forces[1]
    assert np.linalg.norm(np.cross(physics.load_rotation()[:, 0], difference / np.linalg.norm(difference))) < 1e-3
    assert np.abs(physics.load_velocity()).max() < 1e-4


# ---------------------------------------------------------------------- gusts
def gust_wrenches(seed: int, rate: float, force: float, duration: float, steps: int):
    env = make(time_limit=100.0, disturbances={"gust_rate": rate, "gust_force": force, "gust_duration": duration})
    env.reset(seed=seed, options=LEVEL)
    wrenches, counts = [], []
    actions = {a: np.zeros(3, np.float32) for a in AGENTS}
    for _ in range(steps):
        env.step(actions)
        wrenches.append(env.task.disturbances.wrench(env.physics))
        counts.append(env.task.disturbances.gust_count)
    return np.array(wrenches), np.array(counts), env


def test_gusts_are_seeded():
    first, _, _ = gust_wrenches(4, 2.0, 0.5, 0.2, 300)
    again, _, _ = gust_wrenches(4, 2.0, 0.5, 0.2, 300)
    other, _, _ = gust_wrenches(5, 2.0, 0.5, 0.2, 300)
    assert np.abs(first).max() > 0.0
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_gusts_blow_for_their_duration():
    """A gust of 5 control periods that does not overlap another holds one constant force for
    exactly 5 periods; the torque stays zero."""
    wrenches, counts, env = gust_wrenches(6, 1.0, 0.5, 5 * 0.02, 3000)
    assert np.all(wrenches[:, 3:] == 0.0)
    forces = wrenches[:, :3]
    arrivals = np.diff(np.concatenate([[0], counts]))
    blowing = np.any(forces != 0.0, axis=1)
    isolated = 0
    start = None
    for n, on in enumerate(np.append(blowing, False)):
        if on and start is None:
            start = n
        elif not on and start is not None:
            if arrivals[start:n].sum() == 1:  # one gust alone
                isolated += 1
                assert n - start == 5
                assert np.all(forces[start:n] == forces[start])
            start = None
    assert isolated > 20
    assert counts[-1] > 30


def test_overlapping_gusts_add_to_the_constant_force():
    """The wrench of the period starting at t is the constant force plus every gust with
    arrival <= t < arrival + duration (gusts logged independently as they arrive)."""
    constant, duration, period = np.array([0.1, 0.0, -0.3]), 0.2, 0.02
    env = make(disturbances={"load_force": constant.tolist(), "load_torque": [0.0, 0.01, 0.0], "gust_rate": 20.0,
                             "gust_force": 0.5, "gust_duration": duration})
    disturbances, physics = env.task.disturbances, env.physics
    rng = np.random.default_rng(2)
    disturbances.begin_episode(disturbances.draw_episode(rng), physics)
    log: dict = {}
    most = 0
    for n in range(500):
        t = n * period
        disturbances.apply(physics, rng, t)
        for arrival, force in disturbances.gusts:
            assert arrival <= t
            log.setdefault(arrival, force)
        active = [np.array(f) for a, f in log.items() if a <= t < a + duration]
        most = max(most, len(active))
        np.testing.assert_allclose(disturbances.wrench(physics), np.concatenate([constant + sum(active, np.zeros(3)),
                                                                                 [0.0, 0.01, 0.0]]), atol=1e-12)
    assert most >= 4 and len(log) == disturbances.gust_count


def test_gusts_are_a_poisson_process():
    """Arrivals in [0, L] over many episodes: the mean count is rate * L (within 5 standard
    errors), the variance equals the mean (Poisson dispersion) and each force component has the
    standard deviation ``gust_force``."""
    rate, sigma, period, steps, episodes = 5.0, 0.7, 0.02, 100, 1500
    env = make(disturbances={"gust_rate": rate, "gust_force": sigma, "gust_duration": period})
    disturbances, physics = env.task.disturbances, env.physics
    rng = np.random.default_rng(11)
    counts, forces = [], []
    for _ in range(episodes):
        disturbances.begin_episode(disturbances.draw_episode(rng), physics)
        for n in range(steps):
            disturbances.apply(physics, rng, n * period)
            forces.extend(force for _, force in disturbances.gusts)
        counts.append(disturbances.gust_count)
    counts = np.array(counts)
    horizon = (steps - 1) * period  # arrivals up to the last period's start
    expected = rate * horizon
    assert abs(counts.mean() - expected) < 5 * math.sqrt(expected / episodes)
    assert 0.85 < counts.var(ddof=1) / counts.mean() < 1.15
    forces = np.array(forces)
    assert len(forces) > 0.9 * counts.sum()  # one-period gusts: almost every gust seen once
    np.testing.assert_allclose(forces.std(axis=0), sigma, rtol=0.05)
    np.testing.assert_allclose(forces.mean(axis=0), 0.0, atol=5 * sigma / math.sqrt(len(forces)))


# ---------------------------------------------------------------------- force bias
def test_constant_force_bias_appears_in_the_observation_exactly():
    bias = [0.2, -0.3, 0.5]
    biased, clean = make(disturbances={"force_bias": bias}), make()
    assert biased.task.sensors.active and not biased.task.disturbances.active
    for actions in [None] + random_actions(2, 20):
        if actions is None:
            a, _ = biased.reset(seed=2)
            b, _ = clean.reset(seed=2)
        else:
            a, b = biased.step(actions)[0], clean.step(actions)[0]
        for agent in AGENTS:
            np.testing.assert_array_equal(a[agent][:6], b[agent][:6])
            np.testing.assert_allclose(a[agent][6:9].astype(float) - b[agent][6:9], bias, atol=1e-6)
            np.testing.assert_array_equal(a[agent][9:], b[agent][9:])


def test_random_force_bias_is_drawn_per_episode():
    std = 0.4
    env = make(disturbances={"force_bias": [0.0, 0.0, 1.0], "force_bias_std": std})
    clean = make()
    draws = []
    for seed in (7, 7, 8):
        a, _ = env.reset(seed=seed)
        b, _ = clean.reset(seed=seed)
        bias = env.task.sensors.bias[0].copy()  # (copies, robots, 3): the single env is one copy
        draws.append(bias)
        for actions in [None] + random_actions(seed, 5):
            if actions is not None:
                a, b = env.step(actions)[0], clean.step(actions)[0]
            for i, agent in enumerate(AGENTS):
                np.testing.assert_allclose(a[agent][6:9].astype(float) - b[agent][6:9], bias[i], atol=1e-6)
    np.testing.assert_array_equal(draws[0], draws[1])
    assert not np.array_equal(draws[0], draws[2])
    # the draws' distribution: mean the constant bias, standard deviation force_bias_std
    rng = np.random.default_rng(0)
    samples = np.array([env.task.disturbances.draw_episode(rng).force_bias for _ in range(2000)])
    assert samples.shape == (2000, 2, 3)
    np.testing.assert_allclose(samples.mean(axis=0), [[0, 0, 1]] * 2, atol=5 * std / math.sqrt(2000))
    np.testing.assert_allclose(samples.reshape(-1, 3).std(axis=0), std, rtol=0.05)


def test_bias_then_noise_keeps_the_noise_draws():
    """Bias first, then the unchanged noise draws: with the paper's noise the biased observation
    is the unbiased noisy one plus the bias."""
    bias = [0.1, 0.0, -0.2]
    biased = cable_comanip_env.parallel_env("paper_noise", disturbances={"force_bias": bias})
    noisy = cable_comanip_env.parallel_env("paper_noise")
    a, _ = biased.reset(seed=5)
    b, _ = noisy.reset(seed=5)
    for actions in [None] + random_actions(5, 10):
        if actions is not None:
            a, b = biased.step(actions)[0], noisy.step(actions)[0]
        for agent in AGENTS:
            np.testing.assert_array_equal(a[agent][:6], b[agent][:6])
            np.testing.assert_allclose(a[agent][6:9].astype(float) - b[agent][6:9], bias, atol=1e-6)


# ---------------------------------------------------------------------- delays
def run(env, seed, actions, options=None):
    observations, _ = env.reset(seed=seed, options=options)
    history = [observations]
    for step_actions in actions:
        history.append(env.step(step_actions)[0])
    return history


@pytest.mark.parametrize("observation_steps, force_steps", [(3, 0), (0, 2), (3, 2)])
def test_delays_return_the_true_measurement_k_steps_earlier(observation_steps, force_steps):
    """Open loop, so the delayed env moves exactly like the ideal one: position and velocity are
    those k_o steps earlier, the force k_o + k_f steps earlier, the first ones the first
    measurement; the rest of the observation is undelayed."""
    period = 0.02
    delayed = make(disturbances={"observation_delay": observation_steps * period, "force_delay": force_steps * period})
    assert delayed.task.sensors.active and not delayed.task.disturbances.active
    actions = random_actions(3, 30)
    seen = run(delayed, 3, actions)
    true = run(make(), 3, actions)
    k_o, k_f = observation_steps, observation_steps + force_steps
    for n, observations in enumerate(seen):
        for agent in AGENTS:
            obs = observations[agent]
            np.testing.assert_array_equal(obs[:6], true[max(n - k_o, 0)][agent][:6])
            np.testing.assert_array_equal(obs[6:9], true[max(n - k_f, 0)][agent][6:9])
            np.testing.assert_array_equal(obs[9:], true[n][agent][9:])
    # a reset fills the buffers with the new episode's first measurement
    again = run(delayed, 9, actions[:4], options=TILTED)
    fresh = run(make(), 9, actions[:4], options=TILTED)
    for n in range(min(k_o, 4) + 1):
        for agent in AGENTS:
            np.testing.assert_array_equal(again[n][agent][:6], fresh[0][agent][:6])
    for agent in AGENTS:
        np.testing.assert_array_equal(again[0][agent][6:9], fresh[0][agent][6:9])


def test_delay_then_noise():
    """Noise is drawn at observation time, on the delayed measurement, with the same draws as
    without the delay."""
    k = 4
    delayed = cable_comanip_env.parallel_env("paper_noise", disturbances={"observation_delay": k * 0.02})
    noisy, ideal = cable_comanip_env.parallel_env("paper_noise"), cable_comanip_env.parallel_env("paper_noise")
    ideal_config = dataclasses.replace(ideal.config.task, observation_noise=type(ideal.config.task.observation_noise)())
    ideal = CableComanipEnv(ideal.config.replace(task=ideal_config))
    actions = random_actions(8, 15)
    seen, with_noise, true = (run(env, 8, actions) for env in (delayed, noisy, ideal))
    for n in range(len(actions) + 1):
        for agent in AGENTS:
            noise = with_noise[n][agent][:9].astype(float) - true[n][agent][:9]
            assert np.abs(noise).max() > 0.0
            got = seen[n][agent][:9].astype(float) - true[max(n - k, 0)][agent][:9]
            np.testing.assert_allclose(got, noise, atol=2e-6)


# ---------------------------------------------------------------------- actuation lag
def test_actuation_lag_is_the_exact_first_order_discretisation():
    """A step of the command from 0 (the lag starts at rest): the applied command in the k-th
    period is c (1 - exp(-k T / tau)); the robot's velocity integrates it."""
    tau, period, command = 0.05, 0.02, np.array([0.5, -0.25, 0.1])
    env = make(disturbances={"actuation_lag": tau})
    assert env.task.disturbances.active
    for episode in range(2):  # the lag restarts at every reset
        env.reset(seed=episode, options=LEVEL)
        actions = {a: command.astype(np.float32) for a in AGENTS}
        start = env.physics.robot_velocities()
        applied = []
        for k in range(1, 21):
            env.step(actions)
            expected = np.float32(command).astype(float) * (1.0 - math.exp(-k * period / tau))
            ctrl = np.asarray(env.physics.ctrl).reshape(2, 3)
            np.testing.assert_allclose(ctrl, [expected, expected], rtol=0, atol=1e-12)
            applied.append(expected)
        limit = env.config.robots[0].max_acceleration
        velocity = start + limit * period * np.sum(applied, axis=0)
        np.testing.assert_allclose(env.physics.robot_velocities(), velocity, atol=1e-6)


def test_actuation_lag_gain():
    config = EnvConfig().replace(disturbances=dataclasses.replace(EnvConfig().disturbances, actuation_lag=0.1))
    assert Disturbances(config).lag_gain == pytest.approx(1.0 - math.exp(-0.02 / 0.1), rel=1e-15)
    assert Disturbances(EnvConfig()).lag_gain is None


# ---------------------------------------------------------------------- randomisation
RANDOM = {"load_mass": 0.3, "anchors": 0.05, "stiffness": 0.2}


def test_drawn_plants_lie_in_their_ranges_and_follow_the_seed():
    config = EnvConfig().replace(randomization=RandomizationParams(**RANDOM))
    disturbances = Disturbances(config)
    nominal = config.plant_model()
    rng = np.random.default_rng(0)
    draws = [disturbances.draw_episode(rng) for _ in range(500)]
    mass = np.array([d.plant.load_mass for d in draws]) / nominal.load_mass - 1.0
    anchors = np.array([d.plant.anchors for d in draws]) - nominal.anchors_body
    stiffness = np.array([d.plant.stiffness for d in draws]) / np.array(nominal.stiffness) - 1.0
    for values, half_width in ((mass, 0.3), (anchors, 0.05), (stiffness, 0.2)):
        assert np.all(np.abs(values) <= half_width)
        assert np.abs(values).max() > 0.9 * half_width  # the whole range is used
    inertia = np.array([d.load_inertia for d in draws])
    np.testing.assert_allclose(inertia, np.outer(1.0 + mass, config.load.inertia), rtol=1e-14)
    for d in draws:  # what is not randomised stays nominal
        assert d.plant.rest_length == nominal.rest_length and d.plant.robot_masses == nominal.robot_masses
    same = Disturbances(config).draw_episode(np.random.default_rng(42))
    assert same == Disturbances(config).draw_episode(np.random.default_rng(42))
    assert same.plant != Disturbances(config).draw_episode(np.random.default_rng(43)).plant


def model_values(env):
    m, p = env.physics.model, env.physics
    return (float(m.body_mass[p.load_body]), m.body_inertia[p.load_body].copy(), m.site_pos[p.anchor_sites].copy(),
            m.tendon_stiffness.copy())


def test_the_model_is_drawn_from_nominal_every_episode():
    env = make(randomization=RANDOM)
    nominal = model_values(make())
    env.reset(seed=1)
    first = model_values(env)
    assert first[0] != nominal[0] and not np.array_equal(first[3], nominal[3])
    for seed in (2, 3, 4, 5):
        env.reset(seed=seed)
        assert model_values(env)[0] != first[0]
    env.reset(seed=1)  # no compounding: the same seed gives the same model
    for a, b in zip(model_values(env), first):
        np.testing.assert_array_equal(a, b)
    # the model holds exactly the episode's draw, replayed from the seed
    rng = np.random.default_rng(6)
    env.task.draw_initial_state(rng)
    draw = env.task.draw_episode(rng)
    env.reset(seed=6)
    mass, inertia, anchors, stiffness = model_values(env)
    assert mass == draw.plant.load_mass
    np.testing.assert_array_equal(inertia, draw.load_inertia)
    np.testing.assert_array_equal(anchors, draw.plant.anchors)
    np.testing.assert_array_equal(stiffness, draw.plant.stiffness)


def test_a_refused_reset_leaves_the_drawn_plant_alone(monkeypatch):
    """The draw applies nothing: a reset refused after the draw keeps the model and the generator."""
    env = make(randomization=RANDOM, disturbances={"force_bias_std": 0.1, "gust_rate": 1.0, "gust_force": 0.2})
    env.reset(seed=1)
    before, state, bias = model_values(env), env._rng.bit_generator.state, env.task.sensors.bias.copy()

    def refuse(*args, **kwargs):
        raise ValueError("refused start")

    monkeypatch.setattr(env, "_start_state", refuse)
    with pytest.raises(ValueError, match="refused start"):
        env.reset()
    for a, b in zip(model_values(env), before):
        np.testing.assert_array_equal(a, b)
    assert env._rng.bit_generator.state == state
    np.testing.assert_array_equal(env.task.sensors.bias, bias)


def test_a_randomised_episode_runs_like_a_model_compiled_with_its_draw():
    env = make(randomization=RANDOM)
    env.reset(seed=3, options=TILTED)
    mass, inertia, anchors, stiffness = model_values(env)
    config = env.config
    load = dataclasses.replace(config.load, mass=mass, inertia=tuple(inertia.tolist()),
                               anchors={a: tuple(row) for a, row in zip(AGENTS, anchors.tolist())})
    cables = tuple(dataclasses.replace(c, stiffness=float(k)) for c, k in zip(config.cables, stiffness))
    compiled = CableComanipEnv(config.replace(load=load, cables=cables, randomization=RandomizationParams()))
    compiled.reset(seed=3, options=TILTED)
    np.testing.assert_array_equal(env.physics.data.qpos, compiled.physics.data.qpos)
    for actions in random_actions(3, 200):
        env.step(actions)
        compiled.step(actions)
    np.testing.assert_array_equal(env.physics.data.qpos, compiled.physics.data.qpos)
    np.testing.assert_array_equal(env.physics.data.qvel, compiled.physics.data.qvel)


@pytest.mark.parametrize("randomization", [{"load_mass": 0.3, "stiffness": 0.2}, RANDOM])
def test_the_start_is_the_drawn_plants_equilibrium(randomization):
    """The robots start at Theorem 1's equilibrium of the drawn plant, at rest, the cables pulling
    with its f̄_i: the load's forces balance (zero linear acceleration with the robots held). With
    the paper's symmetric anchors its torques balance too; drawn anchors move the CoM off the
    midpoint (Assumption 1), so the start then turns the load."""
    env = make(randomization=randomization)
    for seed in range(4):
        rng = np.random.default_rng(seed)
        initial = env.task.draw_initial_state(rng)
        draw = env.task.draw_episode(rng)
        env.reset(seed=seed)
        rotation = frames.rotation_from_rpy(initial["load_rpy"])
        equilibrium = statics.equilibrium(env.config, initial["load_position"], rotation, model=draw.plant)
        np.testing.assert_allclose(env.physics.robot_positions(), equilibrium.robot_positions, atol=1e-12)
        np.testing.assert_allclose(env.physics.cable_forces(), equilibrium.cable_forces, atol=1e-9)
        nominal = statics.equilibrium(env.config, initial["load_position"], rotation)
        assert np.abs(nominal.robot_positions - equilibrium.robot_positions).max() > 1e-3
        qacc = env.physics.data.qacc
        np.testing.assert_allclose(qacc[env.physics.load_velocity_dofs], 0.0, atol=1e-9)
        if "anchors" not in randomization:
            np.testing.assert_allclose(qacc[env.physics.load_angular_velocity_dofs], 0.0, atol=1e-9)


def test_the_controller_keeps_the_configured_model():
    env = make(randomization=RANDOM)
    nominal, _ = make().reset(seed=0)
    for seed in range(3):
        observations, _ = env.reset(seed=seed)
        for agent in AGENTS:
            np.testing.assert_array_equal(observations[agent][9:], nominal[agent][9:])


def test_a_randomisation_beyond_the_configs_limits_is_refused():
    with pytest.raises(ConfigError, match="randomization.*softest cables.*stiffness"):
        make(randomization={"stiffness": 0.99999})
    with pytest.raises(ValueError, match="randomization.*lightest load"):
        make(randomization={"load_mass": 1.0 - 1e-9})
    check_randomization(EnvConfig().replace(randomization=RandomizationParams(**RANDOM)))  # accepted


# ---------------------------------------------------------------------- the documentation's example
def test_the_documented_yaml_example_runs(tmp_path):
    page = (Path(__file__).resolve().parents[1] / "docs" / "disturbances.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"^```yaml\n(.*?)^```", page, flags=re.S | re.M)
    path = tmp_path / "robustness.yaml"
    path.write_text(block, encoding="utf-8")
    config = load_config(str(path))
    assert config.disturbances.load_force == (0.0, 0.0, -0.5) and config.randomization.stiffness == 0.1
    env = CableComanipEnv(config)
    assert env.task.disturbances.active and env.task.sensors.active
    assert (env.task.sensors.observation_delay, env.task.sensors.force_delay) == (1, 3)
    observations, _ = env.reset(seed=0)
    policy = AdmittancePolicy(env)
    for _ in range(50):
        observations, _, terminated, _, _ = env.step(policy.act(observations))
        assert not terminated["master"]
        assert all(np.isfinite(obs).all() for obs in observations.values())


@pytest.mark.parametrize("field", ["observation_delay", "force_delay"])
def test_a_delay_must_be_whole_control_periods(field):
    with pytest.raises(ValueError, match=f"disturbances.{field}=0.03 s is not a whole multiple"):
        make(disturbances={field: 0.03})
