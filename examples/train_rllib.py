"""Multi-agent PPO on the cable co-manipulation env with RLlib, on one machine or a Ray cluster.

Install: ``pip install "cable-comanip-env[rllib]" -c c.txt`` (c.txt pinning the torch you have, e.g.
``torch==2.13.0``; see docs/distributed.md). Then, on one machine (a local Ray is started)::

    python examples/train_rllib.py --policies shared --num-env-runners 2 --iterations 10 --output runs/rllib

or on an existing cluster (``ray start --head`` on one node, ``ray start --address=<head>:6379`` on the
others; run this on a node of the cluster, or through Ray Client with ``ray://<head>:10001``)::

    python examples/train_rllib.py --address auto --num-env-runners 16 --iterations 100 --output runs/rllib

Policies: ``shared`` maps both agents (``master``, ``slave``) to one policy; that needs one observation space,
so the env runs with ``observation_format="shared"`` (the local observation zero-padded to 18, then a one-hot
agent id). ``per-agent`` trains one policy per agent on the local observations (master 18, slave 15).

Output (``--output DIR``): ``DIR/checkpoint`` (RLlib's ``Algorithm.save_to_path``; restore it with
``Algorithm.from_checkpoint``) and ``DIR/results.json``: the settings and, per iteration, the mean episode
return (null while no episode has finished), the env steps sampled and the throughput (env steps per second
of the iteration, sampling and learning; one env step is one step of the parallel env, both agents acting).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

#: The name the env is registered under in Ray's registry.
ENV_NAME = "cable_comanip"
#: Agent ids of the env; kept here so that ``--help`` needs no heavy import.
AGENTS = ("master", "slave")


def make_env(env_config: Dict[str, Any]):
    """RLlib's env creator: the shipped PettingZoo parallel env behind RLlib's ``ParallelPettingZooEnv``.

    It runs in every env runner process, so it is also where each worker's torch threads are capped.

    Args:
        env_config: ``scenario``, ``observation_format``, ``max_cycles`` (None: the scenario's episode length)
            and ``torch_threads`` (intra-op threads of torch in this process).
    """
    import torch  # optional dependency (the rllib extra)
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    import cable_comanip_env

    threads = int(env_config.get("torch_threads", 1))
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)
    env = cable_comanip_env.parallel_env(env_config.get("scenario", "paper_regulation"),
                                         observation_format=env_config.get("observation_format", "local"),
                                         info_format="numeric", max_cycles=env_config.get("max_cycles"))
    return ParallelPettingZooEnv(env)


def build_config(args: argparse.Namespace):
    """The PPO ``AlgorithmConfig`` (new API stack) for the parsed command line."""
    from ray.rllib.algorithms.ppo import PPOConfig  # optional dependency (the rllib extra)
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    shared = args.policies == "shared"
    policies = {"shared"} if shared else set(AGENTS)
    env_config = {"scenario": args.scenario, "observation_format": "shared" if shared else "local",
                  "max_cycles": args.max_cycles, "torch_threads": args.torch_threads}
    # Every env runner samples rollout_fragment_length steps per round; the learner gets train_batch_size.
    runners = max(args.num_env_runners, 1)
    fragment = max(1, math.ceil(args.train_batch_size / (runners * args.num_envs_per_env_runner)))
    config = (
        PPOConfig()
        .environment(ENV_NAME, env_config=env_config)
        .framework("torch")
        .env_runners(num_env_runners=args.num_env_runners, num_envs_per_env_runner=args.num_envs_per_env_runner,
                     num_cpus_per_env_runner=1, rollout_fragment_length=fragment)
        .multi_agent(policies=policies,
                     policy_mapping_fn=(lambda agent_id, *a, **k: "shared") if shared
                     else (lambda agent_id, *a, **k: agent_id))
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={p: RLModuleSpec() for p in policies}),
                   model_config=DefaultModelConfig(fcnet_hiddens=list(args.hidden), vf_share_layers=False))
        .training(train_batch_size_per_learner=args.train_batch_size, minibatch_size=args.minibatch_size,
                  num_epochs=args.num_epochs, lr=args.lr)
        .learners(num_learners=0)
        .debugging(seed=args.seed)
    )
    return config


def _finite_or_none(value: Any) -> Optional[float]:
    """A JSON-safe number: a float if finite, else None (RLlib reports NaN before the first episode ends)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def summarize(iteration: int, result: Dict[str, Any], wall_seconds: float) -> Dict[str, Any]:
    """The per-iteration row of results.json from RLlib's result dict.

    Args:
        iteration: 1-based iteration number.
        result: what ``Algorithm.train()`` returned.
        wall_seconds: wall time of the ``train()`` call [s], used if RLlib reports no iteration time.
    """
    runners = result.get("env_runners", {})
    steps = int(runners.get("num_env_steps_sampled", 0) or 0)
    per_agent = runners.get("agent_episode_returns_mean", {}) or {}
    agent_steps = runners.get("num_agent_steps_sampled", {}) or {}
    # RLlib's own timers are smoothed over iterations (EMA); the iteration's wall time is not.
    seconds = _finite_or_none(result.get("time_this_iter_s")) or wall_seconds
    return {
        "iteration": iteration,
        "episode_return_mean": _finite_or_none(runners.get("episode_return_mean")),
        "agent_episode_returns_mean": {str(k): _finite_or_none(v) for k, v in per_agent.items()},
        "episodes": int(runners.get("num_episodes", 0) or 0),
        "env_steps": steps,
        "agent_steps": int(sum(int(v) for v in agent_steps.values())),
        "env_steps_lifetime": int(result.get("num_env_steps_sampled_lifetime", 0) or 0),
        "seconds": seconds,
        "env_steps_per_s": steps / seconds if seconds > 0 else None,
    }


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--policies", choices=("shared", "per-agent"), default="shared",
                        help="one policy for both agents (shared observations) or one per agent (local ones)")
    parser.add_argument("--num-env-runners", type=int, default=2,
                        help="Ray actors that sample the env in parallel (0: sample in this process)")
    parser.add_argument("--num-envs-per-env-runner", type=int, default=1,
                        help="envs each runner steps as one batch (amortizes the policy's forward pass)")
    parser.add_argument("--iterations", type=int, default=10, help="PPO iterations (Algorithm.train calls)")
    parser.add_argument("--address", default=None,
                        help="Ray cluster to join: 'auto' (this node is in a cluster), 'host:6379' or "
                             "'ray://host:10001' (Ray Client); None starts a local Ray of its own")
    parser.add_argument("--num-cpus", type=int, default=None,
                        help="CPUs of the local Ray (only without --address; default: every core)")
    parser.add_argument("--scenario", default="paper_regulation", help="the env scenario")
    parser.add_argument("--max-cycles", type=int, default=None,
                        help="episode length in control steps (default: the scenario's time limit)")
    parser.add_argument("--output", type=Path, default=Path("runs/rllib"), help="checkpoint and results.json go here")
    parser.add_argument("--train-batch-size", type=int, default=4000, help="env steps per iteration")
    parser.add_argument("--minibatch-size", type=int, default=500)
    parser.add_argument("--num-epochs", type=int, default=5, help="SGD passes over each train batch")
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 64], help="hidden layer sizes")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch threads in each process")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    positive = {"--iterations": args.iterations, "--num-envs-per-env-runner": args.num_envs_per_env_runner,
                "--train-batch-size": args.train_batch_size,
                "--minibatch-size": args.minibatch_size, "--num-epochs": args.num_epochs,
                "--torch-threads": args.torch_threads}
    for name, value in positive.items():
        if value < 1:
            parser.error(f"{name} must be at least 1, got {value}")
    if args.num_env_runners < 0:
        parser.error(f"--num-env-runners must be at least 0, got {args.num_env_runners}")
    if args.max_cycles is not None and args.max_cycles < 1:
        parser.error(f"--max-cycles must be at least 1, got {args.max_cycles}")
    if min(args.hidden) < 1:
        parser.error(f"--hidden sizes must be at least 1, got {args.hidden}")
    if not math.isfinite(args.lr) or args.lr <= 0:
        parser.error(f"--lr must be a positive number, got {args.lr}")
    if args.num_cpus is not None and args.address is not None:
        parser.error("--num-cpus is for the local Ray only; a cluster has the CPUs its nodes declared")
    return args


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    import ray  # optional dependency (the rllib extra)
    import torch
    from ray.tune.registry import register_env

    import cable_comanip_env

    # Fail fast, before any Ray process starts, on a bad scenario or episode length.
    try:
        cable_comanip_env.parallel_env(args.scenario, max_cycles=args.max_cycles).close()
    except ValueError as error:
        print(f"train_rllib.py: error: {error}", file=sys.stderr)
        return 2
    torch.set_num_threads(args.torch_threads)  # the learner runs in this process (num_learners=0)
    # Workers inherit these at start: NumPy/BLAS and torch's OpenMP pool stay at --torch-threads per process.
    threads = str(args.torch_threads)
    runtime_env = {"env_vars": {"OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads,
                                "OPENBLAS_NUM_THREADS": threads, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}}
    if args.address is None:
        # "local": a new Ray of this process's own, even where RAY_ADDRESS is set or `ray start` runs here
        # (address=None would join those). No dashboard, and the workers' log lines stay in Ray's log files.
        ray.init(address="local", num_cpus=args.num_cpus, runtime_env=runtime_env, include_dashboard=False,
                 log_to_driver=False)
    else:
        ray.init(address=args.address, runtime_env=runtime_env)
    try:
        register_env(ENV_NAME, make_env)
        algo = build_config(args).build_algo()
        rows: List[Dict[str, Any]] = []
        for iteration in range(1, args.iterations + 1):
            start = time.perf_counter()
            result = algo.train()
            row = summarize(iteration, result, time.perf_counter() - start)
            rows.append(row)
            ret = row["episode_return_mean"]
            print(f"iteration {iteration}: return {'n/a' if ret is None else f'{ret:.3f}'}, "
                  f"{row['env_steps']} env steps, {row['env_steps_per_s'] or 0:.0f} env steps/s", flush=True)
        args.output.mkdir(parents=True, exist_ok=True)
        checkpoint = algo.save_to_path(str((args.output / "checkpoint").resolve()))
        algo.stop()
        settings = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}
        summary = {"settings": settings, "checkpoint": str(checkpoint), "cluster_cpus": ray.cluster_resources().get(
            "CPU"), "ray": ray.__version__, "iterations": rows}
        (args.output / "results.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
        print(f"wrote {args.output / 'results.json'} and {checkpoint}")
    finally:
        ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
