"""The task's one implementation (``task.kernels``) against core's closed forms and against itself.

Tolerances: 1e-12 absolute against the NumPy statements of ``core`` (the same formulas summed in
another order: a few ulps on numbers of order 1-100); exact where the kernels must agree with
themselves (a batch of copies against one copy at a time, a row of the read-outs against the
physics' own accessors).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.core import energy, frames, geometry, statics
from cable_comanip_env.sim.readouts import READOUT_FIELDS, readout_columns, readout_offsets
from cable_comanip_env.task import kernels
from cable_comanip_env.task.rewards import TERM_NAMES, TERMS, cable_bands, learner_terms, weighted_reward
from cable_comanip_env.task.termination import CHECK_CODES, TERMINATION_REASONS, TerminationReason

FULL_GAINS = {"master": {"inertia": [[3.0, 0.5, 0.0], [0.5, 3.0, 0.2], [0.0, 0.2, 2.0]]},
              "slave": {"stiffness": [1.0, 2.0, 3.0]}}


def _random_readouts(env, count, seed, spread=1.5):
    """(count, K) read-outs of random (not necessarily physical) states through the env's own
    physics, and the states: (robots (2, 3), robot velocities, load, rotation, load velocity, w)."""
    rng = np.random.default_rng(seed)
    rows, states = [], []
    for _ in range(count):
        rotation = frames.rotation_from_rpy(rng.uniform(-1, 1, 3))
        load = env.target.load_position + rng.uniform(-1, 1, 3)
        robots = load + rng.uniform(-spread, spread, (2, 3)) + [0, 0, 1]
        v_r, v_l, w = rng.uniform(-1, 1, (2, 3)), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        env.physics.set_state(robots, load, frames.quaternion_from_rpy(frames.rpy_from_rotation(rotation)),
                              robot_velocities=v_r, load_velocity=v_l, load_angular_velocity=w)
        rows.append(env.physics.readouts()[0])
        states.append((robots, v_r, load, env.physics.load_rotation(), v_l, w))
    return np.array(rows), states


def test_a_readouts_row_holds_the_physics_readouts():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=1)
    row = env.physics.readouts()[0]
    columns = readout_columns(2)
    p = env.physics
    expected = {"robot_positions": p.robot_positions(), "robot_velocities": p.robot_velocities(),
                "load_position": p.load_position(), "load_quaternion": p.load_quaternion(),
                "load_velocity": p.load_velocity(), "load_angular_velocity": p.load_angular_velocity(),
                "cable_forces": p.cable_forces(), "load_axis": p.load_rotation()[:, 0],
                "anchors": p.anchor_positions()}
    assert tuple(columns) == READOUT_FIELDS and readout_offsets(2)[-1] == row.size == 12 * 2 + 16
    for name, value in expected.items():
        np.testing.assert_array_equal(row[columns[name]], np.ravel(value), err_msg=name)


@pytest.mark.parametrize("overrides", [{}, {"gains": FULL_GAINS, "internal_force": -1.0}],
                         ids=["diagonal-gains", "full-gains"])
def test_the_quantities_agree_with_core(overrides):
    """Tensions, V, the load's errors and the internal force of 30 random states, as one batch."""
    env = cable_comanip_env.parallel_env(**overrides)
    arrays = env.task.arrays
    readouts, states = _random_readouts(env, 30, seed=3)
    tensions = kernels.cable_tensions(readouts, 2)
    storage = kernels.storage_function(readouts, tensions, arrays.scalars, arrays.params)
    metrics = kernels.load_metrics(readouts, 2, arrays.scalars, arrays.params)
    target = env.target
    for c, (robots, v_r, load, rotation, v_l, w) in enumerate(states):
        forces = statics.cable_forces(env.config, robots, load, rotation)
        np.testing.assert_allclose(tensions[c], np.linalg.norm(forces, axis=1), rtol=0, atol=1e-12)
        assert storage[c] == pytest.approx(
            energy.storage_function(env.config, target, robots, v_r, load, rotation, v_l, w), abs=1e-12)
        assert metrics[c, 0] == pytest.approx(np.linalg.norm(load - target.load_position), abs=1e-12)
        assert metrics[c, 1] == pytest.approx(frames.attitude_error(rotation, target.load_rotation), abs=1e-12)
        assert metrics[c, 2] == pytest.approx(frames.pitch_yaw_error(rotation, target.load_rotation), abs=1e-12)
        assert metrics[c, 3] == pytest.approx(statics.internal_force(forces, target.load_rotation), abs=1e-12)


def test_a_batch_is_its_copies_one_at_a_time():
    env = cable_comanip_env.parallel_env(reward={"action_rate": 0.2, "tension_band": 0.3, "storage": 0.1})
    readouts, _ = _random_readouts(env, 12, seed=4, spread=3.0)
    rng = np.random.default_rng(0)
    actions, previous = rng.uniform(-1, 1, (12, 2, 3)), rng.uniform(-1, 1, (12, 2, 3))
    previous[3] = np.nan  # an episode's first step
    a = env.task.arrays
    args = (a.scalars, a.params, a.clearances, env.task.commands(0.0), a.sizes, a.low, a.high, kernels.CLIP_VIOLATED)
    def run(rows, now, before):
        observations = np.empty((len(rows), 2, a.low.shape[1]), np.float32)
        values = np.empty((len(rows), kernels.output_width(2)))
        kernels.evaluate(rows, now, before, *args, observations, values)
        return observations, values

    batch = run(readouts, actions, previous)
    for c in range(12):
        one = run(readouts[c:c + 1], actions[c:c + 1], previous[c:c + 1])
        for whole, single in zip(batch, one):
            np.testing.assert_array_equal(whole[c:c + 1], single)
    numbers = env.task.measure(readouts, actions, previous, env.task.commands(0.0), [None] * 12)
    np.testing.assert_array_equal(numbers.values, batch[1])
    assert numbers.terms[3, :, TERM_NAMES.index("action_rate")].tolist() == [0.0, 0.0]


@pytest.mark.parametrize("mode", ["team", "individual"])
def test_reward_terms_and_rewards_are_the_learner_forms(mode):
    """The kernels' terms are ``rewards.learner_terms`` of each agent (team: of the whole team, one
    learner owning both robots), and each reward is ``rewards.weighted_reward`` of its terms."""
    weights = {"action_rate": 0.2, "tension_band": 0.3, "storage": 0.1, "mode": mode}
    env = cable_comanip_env.parallel_env(reward=weights)
    readouts, _ = _random_readouts(env, 10, seed=5, spread=3.0)
    rng = np.random.default_rng(1)
    actions, previous = rng.uniform(-1, 1, (10, 2, 3)), rng.uniform(-1, 1, (10, 2, 3))
    a = env.task.arrays
    tensions = kernels.cable_tensions(readouts, 2)
    storage = kernels.storage_function(readouts, tensions, a.scalars, a.params)
    metrics = kernels.load_metrics(readouts, 2, a.scalars, a.params)
    terms = kernels.reward_terms(metrics[:, 0].copy(), metrics[:, 1].copy(), storage, actions, previous, tensions,
                                 a.scalars, a.params)
    rewards = kernels.weighted_rewards(terms, a.scalars)
    bands = cable_bands(env.config)
    for c in range(10):
        for i in range(2):
            owned = slice(0, 2) if mode == "team" else slice(i, i + 1)
            expected = learner_terms(metrics[c, 0], metrics[c, 1], actions[c, owned], previous[c, owned],
                                     tensions[c, owned], bands[owned], storage[c])
            for k, name in enumerate(TERM_NAMES):
                assert terms[c, i, k] == pytest.approx(expected[name], rel=1e-14, abs=1e-15), (c, i, name)
            assert rewards[c, i] == weighted_reward(dict(zip(TERM_NAMES, terms[c, i].tolist())), env.config.reward)
    assert [term.name for term in TERMS] == list(kernels.TERM_ORDER)


def _checks(env, readouts):
    a = env.task.arrays
    tensions = kernels.cable_tensions(readouts, 2)
    return CHECK_CODES[kernels.termination_checks(readouts, tensions, a.scalars, a.params, a.clearances)]


def test_each_termination_check_and_its_order():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    row = env.physics.readouts()
    o = readout_columns(2)
    code = {reason: TERMINATION_REASONS.index(reason.value) for reason in TerminationReason}
    assert _checks(env, row).tolist() == [0]

    def changed(field, index, value):
        new = row.copy()
        new[0, o[field].start + index] = value
        return new

    cases = [(changed("load_position", 1, math.nan), TerminationReason.LOAD_LEFT_WORKSPACE),
             (changed("robot_positions", 5, math.nan), TerminationReason.ROBOT_LEFT_WORKSPACE),
             (changed("robot_positions", 3, env.config.task.workspace_high[0] + 10.0),
              TerminationReason.ROBOT_LEFT_WORKSPACE),
             (changed("robot_velocities", 0, 100.0), TerminationReason.OVERSPEED),
             (changed("load_angular_velocity", 2, 1e3), TerminationReason.OVERSPEED),
             (changed("cable_forces", 2, 1e4), TerminationReason.CABLE_BROKEN)]
    both = row.copy()
    both[0, o["robot_positions"].start + 3:o["robot_positions"].start + 6] = row[0, o["robot_positions"]][:3]
    cases.append((both, TerminationReason.ROBOT_COLLISION))
    beam = row.copy()  # the master on the beam's axis, midway between the anchors
    anchors = row[0, o["anchors"]].reshape(2, 3)
    beam[0, o["robot_positions"].start:o["robot_positions"].start + 3] = anchors.mean(axis=0)
    cases.append((beam, TerminationReason.ROBOT_HIT_BEAM))
    # earlier checks win: a broken cable and an overspeed at once is a broken cable
    first = changed("cable_forces", 2, 1e4)
    first[0, o["robot_velocities"].start] = 100.0
    cases.append((first, TerminationReason.CABLE_BROKEN))
    batch = np.concatenate([c for c, _ in cases])
    assert _checks(env, batch).tolist() == [code[reason] for _, reason in cases]


def test_the_beam_check_uses_the_point_segment_distance():
    """A robot on a sphere around points of the beam's axis: inside its clearance of the segment
    (core.geometry) it hits the beam, outside it does not."""
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    row = env.physics.readouts()
    o = readout_columns(2)
    anchors = row[0, o["anchors"]].reshape(2, 3)
    clearance = env.task.arrays.params[0, 0, kernels.P_BEAM_CLEARANCE]
    rng = np.random.default_rng(2)
    rows, expected = [], []
    for _ in range(200):
        point = anchors[0] + rng.uniform(-0.3, 1.3) * (anchors[1] - anchors[0]) + rng.normal(size=3) * clearance
        if abs(geometry.point_segment_distance(point, anchors[0], anchors[1]) - clearance) < 1e-9:
            continue
        new = row.copy()
        new[0, o["robot_positions"].start:o["robot_positions"].start + 3] = point
        rows.append(new)
        expected.append(geometry.point_segment_distance(point, anchors[0], anchors[1]) < clearance)
    hit = TERMINATION_REASONS.index("robot_hit_beam")
    codes = _checks(env, np.concatenate(rows))
    # a robot near the beam may also be near the other robot or leave nothing else violated
    assert [c == hit for c in codes.tolist()] == expected


def test_observations_are_the_float32_rounding_of_the_readouts():
    env = cable_comanip_env.parallel_env()
    observations, _ = env.reset(seed=3)
    row = env.physics.readouts()[0]
    o = readout_columns(2)
    commands = env.task.reference.commands_at(0.0)
    for i, agent in enumerate(env.possible_agents):
        expected = np.concatenate([row[o[name]][3 * i:3 * i + 3] for name in
                                   ("robot_positions", "robot_velocities", "cable_forces")] + [commands[i]])
        np.testing.assert_array_equal(observations[agent], expected.astype(np.float32))
        assert observations[agent].dtype == np.float32 and observations[agent].flags.writeable


def test_a_change_of_the_constants_is_seen_by_the_next_step():
    """The kernels read the task's arrays at every step: a change takes effect, never silently ignored."""
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    zero = {a: np.zeros(3, np.float32) for a in env.agents}
    assert env.step(zero)[4]["master"]["is_success"] is False
    env.task.arrays.scalars[0, kernels.S_SUCCESS_POSITION] = 10.0  # any position error is a success
    env.task.arrays.scalars[0, kernels.S_SUCCESS_ATTITUDE] = 10.0
    assert env.step(zero)[4]["master"]["is_success"] is True


def test_the_single_env_runs_step_data_s_own_compiled_code():
    """The single env binds :func:`kernels.step_data`'s machine code for its argument types
    (``compiled_for``): the same numbers, bit for bit, as calling through numba's dispatcher, and a
    pickled env binds it again."""
    import pickle

    bound, dispatched = cable_comanip_env.parallel_env(), cable_comanip_env.parallel_env()
    for env in (bound, dispatched):
        env.reset(seed=4)
    dispatched.task._step_data = kernels.step_data  # the dispatcher: types every argument per call
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = {a: rng.uniform(-1, 1, 3) for a in bound.possible_agents}
        a, b = bound.step(actions), dispatched.step(actions)
        for agent in bound.possible_agents:
            np.testing.assert_array_equal(a[0][agent], b[0][agent])
            assert a[1][agent] == b[1][agent] and a[4][agent] == b[4][agent]
    assert bound.task._step_data is not None and bound.task._step_data is not kernels.step_data
    copy = pickle.loads(pickle.dumps(bound))
    actions = {a: np.full(3, 0.2) for a in bound.possible_agents}
    np.testing.assert_array_equal(copy.step(actions)[0]["slave"], bound.step(actions)[0]["slave"])


@pytest.mark.parametrize("form", ["big-endian", "strided", "float16", "int", "list", "float32"])
def test_actions_of_any_accepted_form_give_the_same_ctrl(form):
    """The same numbers in any byte order, stride or dtype the env accepts reach ctrl alike (the
    former C kernel read a big-endian [0.1, -0.2, 0.3] as [-1.5e-180, ...]); the batched env too."""
    values = {"master": [0.1, -0.2, 0.3], "slave": [-1.0, 0.0, 1.0]}

    def make(v):
        if form == "big-endian":
            return np.array(v, dtype=">f8")
        if form == "strided":
            return np.repeat(np.array(v), 2)[::2]
        if form == "float16":
            return np.array(v, np.float16)
        if form == "int":
            return np.rint(v).astype(np.int64)
        return list(v) if form == "list" else np.array(v, np.float32)

    actions = {a: make(v) for a, v in values.items()}
    expected = np.concatenate([np.asarray(actions[a], dtype=np.float64) for a in ("master", "slave")])
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    env.step(actions)
    np.testing.assert_array_equal(env.physics.ctrl, expected)
    batch = cable_comanip_env.batched_env(2)
    batch.reset(seed=0)
    batch.step({a: np.stack([make(v), make(v)]) if form != "list" else [list(v)] * 2 for a, v in values.items()})
    np.testing.assert_array_equal(batch._physics.ctrl, np.stack([expected, expected]))
