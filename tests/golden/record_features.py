"""Record the golden trajectories of the features beyond the paper's default scenario.

Run from the repository root, on the commit whose behaviour is the reference:

    python tests/golden/record_features.py

It writes ``tests/golden/features.npz``: the cases of :data:`CASES` (quadrotors, a transport,
disturbances with sensor delays and a force bias, a randomised plant, every reward term weighted
in the individual mode, a collision) on the parallel env, the ``SlaveOnly-v0`` view, and the batched
env on both of its backends. Every ``RECORD_EVERY``-th step (and the last) stores the observations,
rewards, termination flags, every numeric info and ``state()``. ``tests/test_golden.py`` replays
them. Recorded on the commit before the task was written once (the C step kernel's last commit), so
that the one array implementation is held to what the four implementations before it computed.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np

import cable_comanip_env
from baselines import AdmittancePolicy

RECORD_EVERY = 5
AGENTS = ("master", "slave")
ALL_TERMS = {"reward": {"mode": "individual", "action_rate": 0.3, "tension_band": 0.2, "storage": 0.1}}
DISTURBED = {"disturbances": {"load_force": (0.1, -0.05, 0.0), "gust_rate": 0.5, "gust_force": 0.3,
                              "force_bias": (0.02, 0.0, -0.01), "force_bias_std": 0.01, "force_delay": 0.04,
                              "observation_delay": 0.02, "actuation_lag": 0.03}}
RANDOMISED = {"randomization": {"load_mass": 0.1, "anchors": 0.02, "stiffness": 0.1}}
# name, scenario, overrides, policy ("baseline" or "random:<scale>"), seed, steps
CASES = (
    ("quadrotor_tension_s0", "paper_regulation", {"internal_force": 1.5, "robot_model": "quadrotor"}, "baseline", 0,
     300),
    ("quadrotor_random_s1", "paper_regulation", {"internal_force": 1.0, "robot_model": "quadrotor"}, "random:0.3", 1,
     200),
    ("transport_s2", "paper_transport", {}, "baseline", 2, 400),
    ("disturbed_s3", "paper_noise", DISTURBED, "baseline", 3, 300),
    ("randomised_s4", "paper_regulation", RANDOMISED, "baseline", 4, 300),
    ("all_terms_s5", "paper_regulation", ALL_TERMS, "random:0.6", 5, 300),
    ("collision_s6", "paper_regulation", {"internal_force": -1.0}, "random:1.0", 6, 2000),
)
BATCHED_CASES = (
    ("batched_regulation", "paper_regulation", {"internal_force": 1.5, "time_limit": 3.0}, 4, 10, 450),
    ("batched_all_terms", "paper_regulation", ALL_TERMS, 3, 20, 300),
    ("batched_noise", "paper_noise", {}, 3, 30, 200),
    ("batched_transport", "paper_transport", {"time_limit": 2.0}, 2, 40, 150),
)


def _flatten(infos: dict, agent: str) -> dict:
    """The numbers of one agent's numeric infos."""
    return {key: np.asarray(value, dtype=np.float64) for key, value in infos[agent].items()
            if not key.startswith(("final_", "_final"))}


def record_case(scenario, overrides, policy_name, seed, steps) -> dict:
    env = cable_comanip_env.parallel_env(scenario, info_format="numeric", **overrides)
    observations, infos = env.reset(seed=seed)
    policy = AdmittancePolicy(env) if policy_name == "baseline" else None
    rng = np.random.default_rng(2000 + seed)
    scale = 0.0 if policy is not None else float(policy_name.split(":")[1])
    rows: dict = {}

    def add(step, rewards, terminated, truncated):
        values = {"step": np.array([step]), "terminated": np.array([float(terminated)]),
                  "truncated": np.array([float(truncated)]), "state": env.state()}
        for agent in AGENTS:
            values[f"obs_{agent}"] = observations[agent]
            values[f"reward_{agent}"] = np.array([rewards[agent]])
            for key, value in _flatten(infos, agent).items():
                values[f"info_{agent}_{key}"] = value
        for key, value in values.items():
            rows.setdefault(key, []).append(np.asarray(value, dtype=np.float64).ravel())

    add(0, {a: 0.0 for a in AGENTS}, False, False)
    for step in range(1, steps + 1):
        if policy is not None:
            actions = policy.act(observations)
        else:
            actions = {a: (scale * rng.uniform(-1.0, 1.0, 3)).astype(np.float32) for a in AGENTS}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        done = terminations["master"] or truncations["master"]
        if step % RECORD_EVERY == 0 or done or step == steps:
            add(step, rewards, terminations["master"], truncations["master"])
        if done:
            break
    return {key: np.stack(value) for key, value in rows.items()}


def record_view(seed: int = 7, steps: int = 300) -> dict:
    """``SlaveOnly-v0`` (the baseline master scripted) driven by seeded random slave actions."""
    view = gym.make("CableComanip/SlaveOnly-v0", internal_force=1.5)
    observation, info = view.reset(seed=seed)
    rng = np.random.default_rng(3000 + seed)
    rows: dict = {}
    for step in range(1, steps + 1):
        observation, reward, terminated, truncated, info = view.step(
            (0.3 * rng.uniform(-1.0, 1.0, 3)).astype(np.float32))
        if step % RECORD_EVERY == 0 or terminated or truncated:
            values = {"obs": observation, "reward": np.array([reward]), "terminated": np.array([float(terminated)]),
                      "load_position_error": np.array([info["load_position_error"]]),
                      "storage": np.array([info["storage"]])}
            for key, value in values.items():
                rows.setdefault(key, []).append(np.asarray(value, dtype=np.float64).ravel())
        if terminated or truncated:
            break
    view.close()
    return {key: np.stack(value) for key, value in rows.items()}


def record_batched(scenario, overrides, num_envs, seed, steps) -> dict:
    """The batched env (autoreset included) under the baseline plus seeded noise on the actions."""
    env = cable_comanip_env.batched_env(num_envs, scenario, **overrides)
    policy = AdmittancePolicy(env._template)
    observations, infos = env.reset(seed=seed)
    rng = np.random.default_rng(4000 + seed)
    rows: dict = {}
    for step in range(1, steps + 1):
        actions = policy.act_batch(observations)
        actions = {a: (u + 0.2 * rng.uniform(-1.0, 1.0, u.shape)).astype(np.float32) for a, u in actions.items()}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        if step % RECORD_EVERY == 0 or step == steps:
            values = {"terminated": terminations["master"], "truncated": truncations["master"], "state": env.state()}
            for agent in AGENTS:
                values[f"obs_{agent}"] = observations[agent]
                values[f"reward_{agent}"] = rewards[agent]
                for key, value in _flatten(infos, agent).items():
                    values[f"info_{agent}_{key}"] = value
            for key, value in values.items():
                rows.setdefault(key, []).append(np.asarray(value, dtype=np.float64).ravel())
    env.close()
    return {key: np.stack(value) for key, value in rows.items()}


def record_all() -> dict:
    """Every case, keyed ``<case>/<quantity>``."""
    arrays = {}
    for name, scenario, overrides, policy_name, seed, steps in CASES:
        for key, value in record_case(scenario, overrides, policy_name, seed, steps).items():
            arrays[f"{name}/{key}"] = value
    for key, value in record_view().items():
        arrays[f"view_slave_only/{key}"] = value
    for name, scenario, overrides, num_envs, seed, steps in BATCHED_CASES:
        for key, value in record_batched(scenario, overrides, num_envs, seed, steps).items():
            arrays[f"{name}/{key}"] = value
    return arrays


def save(name: str, arrays: dict) -> None:
    """Write `arrays` and the commit they were recorded at to ``tests/golden/<name>``."""
    out = Path(__file__).with_name(name)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    arrays["recorded_at_commit"] = np.array(commit)
    np.savez_compressed(out, **arrays)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB, {len(arrays)} arrays) at commit {commit}")


def main() -> None:
    save("features.npz", record_all())


if __name__ == "__main__":
    main()
