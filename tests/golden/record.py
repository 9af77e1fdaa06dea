"""Record the golden trajectories the refactored core must reproduce (to 1e-9).

Run from the repository root, on the commit whose behaviour is the reference:

    python tests/golden/record.py

It writes ``tests/golden/trajectories.npz``. Each case is one episode of the parallel env from
a fixed seed, driven by the admittance baseline or by seeded random actions; every
``RECORD_EVERY``-th step (and the last) stores the observations, rewards, the numeric infos, the
full ``state()`` and the float64 named physics read-outs. Re-record only on purpose (a change
of dynamics, which also bumps the env's version).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

import cable_comanip_env
from baselines import AdmittancePolicy

AGENTS = ("master", "slave")
RECORD_EVERY = 5
INFO_KEYS = ("load_position_error", "load_attitude_error", "load_pitch_yaw_error", "cable_tension",
             "internal_force", "storage", "time")
# name, scenario, overrides, policy ("baseline" or "random:<scale>"), seed, steps
CASES = (
    ("baseline_tension_s0", "paper_regulation", {"internal_force": 1.5}, "baseline", 0, 2000),
    ("baseline_tension_s1", "paper_regulation", {"internal_force": 1.5}, "baseline", 1, 300),
    ("baseline_tension_s2", "paper_regulation", {"internal_force": 1.5}, "baseline", 2, 300),
    ("baseline_compression_s0", "paper_regulation", {"internal_force": -1.0}, "baseline", 0, 600),
    ("baseline_compression_s3", "paper_regulation", {"internal_force": -1.0}, "baseline", 3, 300),
    ("baseline_zero_s4", "paper_regulation", {"internal_force": 0.0}, "baseline", 4, 300),
    ("baseline_noise_s5", "paper_noise", {}, "baseline", 5, 400),
    ("random_small_s6", "paper_regulation", {"internal_force": 1.5}, "random:0.2", 6, 300),
    ("random_full_s7", "paper_regulation", {"internal_force": -1.0}, "random:1.0", 7, 300),
    ("random_stiff_s8", "paper_regulation", {"cables__slave__stiffness": 25.0, "internal_force": 0.8},
     "random:0.5", 8, 300),
)


def physics_readouts(env) -> dict:
    p = env.physics
    return {"robot_positions": p.robot_positions().ravel(), "robot_velocities": p.robot_velocities().ravel(),
            "cable_forces": np.asarray(p.cable_forces()).ravel(), "load_position": p.load_position(),
            "load_quaternion": p.load_quaternion(), "load_velocity": p.load_velocity(),
            "load_angular_velocity": p.load_angular_velocity()}


def record_case(scenario, overrides, policy_name, seed, steps) -> dict:
    env = cable_comanip_env.parallel_env(scenario, **overrides)
    observations, infos = env.reset(seed=seed)
    policy = AdmittancePolicy(env) if policy_name == "baseline" else None
    rng = np.random.default_rng(1000 + seed)
    scale = 0.0 if policy is not None else float(policy_name.split(":")[1])
    rows: dict = {}

    def add(step, observations, rewards, infos, terminated):
        values = {"step": np.array([step])}
        for agent in AGENTS:
            values[f"obs_{agent}"] = observations[agent]
            values[f"reward_{agent}"] = np.array([rewards[agent]])
            for key in INFO_KEYS:
                values[f"info_{agent}_{key}"] = np.array([infos[agent][key]], dtype=float)
            values[f"info_{agent}_is_success"] = np.array([float(infos[agent]["is_success"])])
        values["terminated"] = np.array([float(terminated)])
        values["state"] = env.state()
        values.update(physics_readouts(env))
        for key, value in values.items():
            rows.setdefault(key, []).append(np.asarray(value, dtype=np.float64).ravel())

    add(0, observations, {a: 0.0 for a in AGENTS}, infos, False)
    for step in range(1, steps + 1):
        if policy is not None:
            actions = policy.act(observations)
        else:
            actions = {a: (scale * rng.uniform(-1.0, 1.0, 3)).astype(np.float32) for a in AGENTS}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        done = terminations["master"] or truncations["master"]
        if step % RECORD_EVERY == 0 or done or step == steps:
            add(step, observations, rewards, infos, terminations["master"])
        if done:
            break
    return {key: np.stack(value) for key, value in rows.items()}


def main() -> None:
    out = Path(__file__).with_name("trajectories.npz")
    arrays = {}
    for name, scenario, overrides, policy_name, seed, steps in CASES:
        for key, value in record_case(scenario, overrides, policy_name, seed, steps).items():
            arrays[f"{name}/{key}"] = value
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    arrays["recorded_at_commit"] = np.array(commit)
    np.savez_compressed(out, **arrays)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB) at commit {commit}")


if __name__ == "__main__":
    main()
