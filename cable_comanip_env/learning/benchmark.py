"""Learning benchmark: wall time and env-steps per second inside SB3's ``learn``.

A script, not a test (timings on shared machines are noise for pass/fail)::

    python -m cable_comanip_env.learning.benchmark                       # PPO on slave-only and shared
    python -m cable_comanip_env.learning.benchmark --env slave-only --algo sac --timesteps 10000
    python -m cable_comanip_env.learning.benchmark --env shared --vec-env dummy batched --timesteps 200000
    python -m cable_comanip_env.learning.benchmark --env shared --n-envs 32 --n-steps 32   # same samples per update

For each learner it times, in one process: stepping the learner's vector env with random
actions (no learning), and ``model.learn`` with the shipped hyperparameters for the same number
of timesteps (no periodic evaluation, no progress bar). The ratio shows what SB3 and torch add
on top of the env. ``--vec-env`` chooses the vector env (``batched``: the copies as one batched env,
the default of ``cable-comanip train``; ``dummy``: the original loop over single envs), ``--n-envs``
and ``--n-steps`` override the entry's copies and rollout length.
"""

from __future__ import annotations

import argparse
import time
from typing import Dict, List, Optional, Sequence

import numpy as np
import torch

from cable_comanip_env.learning.algorithms import algorithm_class
from cable_comanip_env.learning.hyperparams import ENV_KINDS, load_hyperparams
from cable_comanip_env.learning.learner_envs import VEC_ENV_KINDS, make_vec_env


def bench_learner(env_kind: str, algo: str, timesteps: int, seed: int = 0, threads: int = 1,
                  vec_env_kind: str = "auto", n_envs: Optional[int] = None,
                  n_steps: Optional[int] = None) -> Dict[str, float]:
    """Time the vector env alone and ``learn`` for `timesteps` (SB3 timesteps).

    Args:
        env_kind, algo: the learner and the algorithm (the shipped hyperparameters).
        timesteps: SB3 timesteps of each part (agent-steps for ``shared``).
        seed: the training seed. threads: torch threads.
        vec_env_kind: ``"auto"``, ``"batched"`` or ``"dummy"`` (``make_vec_env``'s ``vec_env``).
        n_envs, n_steps: override the entry's copies and (PPO) rollout length.
    """
    torch.set_num_threads(threads)
    hyperparams = load_hyperparams(algo, env_kind)
    if n_steps is not None:
        hyperparams.algo_kwargs["n_steps"] = n_steps
    vec_env, _ = make_vec_env(hyperparams, seed=seed, n_envs=n_envs, vec_env=vec_env_kind)
    rng = np.random.default_rng(seed)
    vec_env.reset()
    steps = max(1, timesteps // vec_env.num_envs)
    start = time.perf_counter()
    for _ in range(steps):
        vec_env.step(rng.uniform(-0.05, 0.05, (vec_env.num_envs, 3 * (2 if env_kind == "centralized" else 1))))
    env_only = time.perf_counter() - start
    model = algorithm_class(algo)(hyperparams.policy, vec_env, seed=seed, device="cpu", verbose=0,
                                  policy_kwargs=hyperparams.sb3_policy_kwargs(), **hyperparams.algo_kwargs)
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    learn = time.perf_counter() - start
    vec_env.close()
    per_env_step = 2 if env_kind == "shared" else 1  # SB3 counts agent-steps on the shared learner
    trained = model.num_timesteps
    return {"env_only_timesteps_per_second": steps * vec_env.num_envs / env_only,
            "learn_wall_time_seconds": learn,
            "learn_timesteps_per_second": trained / learn,
            "learn_env_steps_per_second": trained / per_env_step / learn,
            "timesteps": trained}


def format_results(rows: List[Dict[str, object]]) -> str:
    lines = ["| learner | algo | vec env | copies x n_steps | timesteps | learn wall time [s] | timesteps/s in learn "
             "| env-steps/s in learn | vec env alone [timesteps/s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['env']} | {r['algo']} | {r['vec_env']} | {r['shape']} | {r['timesteps']:,} "
                     f"| {r['learn_wall_time_seconds']:.1f} "
                     f"| {r['learn_timesteps_per_second']:,.0f} | {r['learn_env_steps_per_second']:,.0f} "
                     f"| {r['env_only_timesteps_per_second']:,.0f} |")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cable_comanip_env.learning.benchmark", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", nargs="+", choices=ENV_KINDS, default=["slave-only", "shared"])
    parser.add_argument("--algo", nargs="+", choices=["ppo", "sac"], default=["ppo"])
    parser.add_argument("--timesteps", type=int, default=50_000)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--vec-env", nargs="+", choices=VEC_ENV_KINDS, default=["batched"])
    parser.add_argument("--n-envs", type=int, default=None, help="env copies (default: the entry's)")
    parser.add_argument("--n-steps", type=int, default=None, help="PPO rollout length (default: the entry's)")
    args = parser.parse_args(argv)
    rows = []
    for algo in args.algo:
        for env_kind in args.env:
            entry = load_hyperparams(algo, env_kind)
            shape = (f"{args.n_envs or entry.n_envs} x "
                     f"{args.n_steps or entry.algo_kwargs.get('n_steps', '-')}")
            for kind in args.vec_env:
                rows.append({"env": env_kind, "algo": algo, "vec_env": kind, "shape": shape,
                             **bench_learner(env_kind, algo, args.timesteps, threads=args.threads, vec_env_kind=kind,
                                             n_envs=args.n_envs, n_steps=args.n_steps)})
                print(format_results(rows[-1:]).splitlines()[-1], flush=True)
    print(format_results(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
