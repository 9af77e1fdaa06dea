"""Learning benchmark: wall time and env-steps per second inside SB3's ``learn``.

A script, not a test (timings on shared machines are noise for pass/fail)::

    python -m cable_comanip_env.learning.benchmark                       # PPO on slave-only and shared
    python -m cable_comanip_env.learning.benchmark --env slave-only --algo sac --timesteps 10000
    python -m cable_comanip_env.learning.benchmark --env shared --vec-env dummy batched --timesteps 200000
    python -m cable_comanip_env.learning.benchmark --env shared --n-envs 32 --n-steps 32   # same samples per update

For each learner it times, in one process: stepping the learner's vector env with random
actions (no learning), and ``model.learn`` with the shipped hyperparameters for the same number
of timesteps (no periodic evaluation, no progress bar). The ratio shows what SB3 and torch add
on top of the env. ``--vec-env`` chooses the vector env (``batched``: the copies as one batched env;
``dummy``: the original loop over single envs; ``auto``: what ``cable-comanip train`` picks, batched
from ``learner_envs.AUTO_BATCHED_MIN_COPIES`` copies on), ``--n-envs``, ``--n-steps``, ``--batch-size``
and ``--n-epochs`` override the entry's copies, rollout length, minibatch size and epochs, and
``--hyperparams`` reads the entry from another file.

``--against-shipped`` also times the shipped entry as ``cable-comanip train`` runs it (the shipped
file, ``--vec-env auto``), in the same process and alternating with the candidate ``--repeats`` times,
and reports each candidate's throughput as a multiple of the shipped entry's (the medians of the
repeats): the side-by-side measurement a throughput claim needs on a shared machine::

    python -m cable_comanip_env.learning.benchmark --env shared --against-shipped --vec-env batched \
        --n-envs 64 --n-steps 64 --batch-size 2048 --n-epochs 5 --timesteps 200000 --repeats 2
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np
import torch

from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.core.validation import quote
from cable_comanip_env.learning.algorithms import algorithm_class
from cable_comanip_env.learning.hyperparams import ENV_KINDS, Hyperparams, agent_slots, load_hyperparams, whole_number
from cable_comanip_env.learning.learner_envs import VEC_ENV_KINDS, learner_policy, make_vec_env, resolve_vec_env
from cable_comanip_env.sim.batched_physics import default_threads

#: The PPO keywords the benchmark can override, as ``(argument, SB3 keyword, smallest value)``
#: (SB3's PPO refuses a minibatch of one: its advantages are normalised over the minibatch).
PPO_OVERRIDES = (("n_steps", "n_steps", 1), ("batch_size", "batch_size", 2), ("n_epochs", "n_epochs", 1))


def bench_hyperparams(env_kind: str, algo: str, path: Union[str, Path, None] = None,
                      n_steps: Optional[int] = None, batch_size: Optional[int] = None,
                      n_epochs: Optional[int] = None) -> Hyperparams:
    """The entry a benchmark times: `env_kind`'s entry of `path` (default: the shipped file) with
    the given PPO keywords replaced.

    Raises:
        ConfigError: an unknown learner or algo, a bad file, an override that is not a whole number
            in range, or a PPO override of a SAC entry; nothing is changed.
    """
    hyperparams = load_hyperparams(algo, env_kind, path)
    overrides = {"n_steps": n_steps, "batch_size": batch_size, "n_epochs": n_epochs}
    checked = {}
    for name, keyword, minimum in PPO_OVERRIDES:
        value = overrides[name]
        if value is None:
            continue
        if algo != "ppo":
            raise ConfigError(f"{name}={quote(value)} is a PPO keyword; algo {quote(algo)} has none")
        checked[keyword] = whole_number(name, value, minimum)
    hyperparams.algo_kwargs.update(checked)
    return hyperparams


def bench_learner(env_kind: str, algo: str, timesteps: int, seed: int = 0, threads: int = 1,
                  vec_env_kind: str = "auto", n_envs: Optional[int] = None,
                  n_steps: Optional[int] = None, batch_size: Optional[int] = None,
                  n_epochs: Optional[int] = None, hyperparams_file: Union[str, Path, None] = None,
                  mujoco_threads: Optional[int] = None) -> Dict[str, Any]:
    """Time the vector env alone and ``learn`` for `timesteps` (SB3 timesteps).

    Args:
        env_kind, algo: the learner and the algorithm.
        timesteps: SB3 timesteps of each part (agent-steps for ``shared``).
        seed: the training seed. threads: torch threads.
        vec_env_kind: ``"auto"``, ``"batched"`` or ``"dummy"`` (``make_vec_env``'s ``vec_env``).
        n_envs: override the entry's copies.
        n_steps, batch_size, n_epochs: override the entry's (PPO) rollout length, minibatch size
            (SB3 timesteps) and epochs per update.
        hyperparams_file: the hyperparameter file (default: the shipped one).
        mujoco_threads: MuJoCo's threads of a batched env (default: the batched env's, one per 4
            copies, at most the CPUs: what ``cable-comanip train`` uses).

    Returns:
        The timings, ``timesteps`` trained and the layout timed: ``vec_env`` (the one used, ``auto``
        resolved), ``copies``, ``mujoco_threads``, ``n_steps``, ``batch_size``, ``n_epochs`` (``None`` for SAC).
    """
    hyperparams = bench_hyperparams(env_kind, algo, hyperparams_file, n_steps, batch_size, n_epochs)
    copies = n_envs or hyperparams.n_envs
    kind = resolve_vec_env(vec_env_kind, copies)
    torch.set_num_threads(threads)
    vec_env, _ = make_vec_env(hyperparams, seed=seed, n_envs=copies, vec_env=vec_env_kind, num_threads=mujoco_threads)
    rng = np.random.default_rng(seed)
    vec_env.reset()
    steps = max(1, timesteps // vec_env.num_envs)
    start = time.perf_counter()
    for _ in range(steps):
        vec_env.step(rng.uniform(-0.05, 0.05, (vec_env.num_envs, 3 * (2 if env_kind == "centralized" else 1))))
    env_only = time.perf_counter() - start
    policy, policy_kwargs = learner_policy(hyperparams)  # mappo: the centralized-critic policy class
    model = algorithm_class(algo)(policy, vec_env, seed=seed, device="cpu", verbose=0,
                                  policy_kwargs=policy_kwargs, **hyperparams.sb3_algo_kwargs())
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    learn = time.perf_counter() - start
    vec_env.close()
    per_env_step = agent_slots(env_kind)  # SB3 counts agent-steps on the shared learners
    trained = model.num_timesteps
    return {"env_only_timesteps_per_second": steps * vec_env.num_envs / env_only,
            "learn_wall_time_seconds": learn,
            "learn_timesteps_per_second": trained / learn,
            "learn_env_steps_per_second": trained / per_env_step / learn,
            "timesteps": trained,
            "vec_env": kind, "copies": copies,
            "mujoco_threads": (mujoco_threads or default_threads(copies)) if kind == "batched" else 1,
            **{keyword: hyperparams.algo_kwargs.get(keyword) for keyword in ("n_steps", "batch_size", "n_epochs")}}


def layout(row: Dict[str, Any]) -> str:
    """``copies x n_steps, batch B, E epochs`` of a result row (``copies`` alone for SAC)."""
    if row.get("n_steps") is None:
        return f"{row['copies']}"
    return f"{row['copies']} x {row['n_steps']}, batch {row['batch_size']}, {row['n_epochs']} epochs"


def format_results(rows: List[Dict[str, Any]]) -> str:
    """The rows as a Markdown table; a ``x shipped`` column when a row has ``ratio_to_shipped``."""
    ratios = any("ratio_to_shipped" in r for r in rows)
    lines = ["| learner | algo | vec env | copies x n_steps, minibatch, epochs | timesteps | learn wall time [s] "
             "| timesteps/s in learn | env-steps/s in learn | vec env alone [timesteps/s] |"
             + (" x shipped |" if ratios else ""),
             "|---|---|---|---|---|---|---|---|---|" + ("---|" if ratios else "")]
    for r in rows:
        ratio = r.get("ratio_to_shipped")
        kind = r["vec_env"] + (f" ({r['mujoco_threads']} MuJoCo threads)" if r["vec_env"] == "batched" else "")
        lines.append(f"| {r['env']} | {r['algo']} | {kind} | {r['shape']} | {r['timesteps']:,} "
                     f"| {r['learn_wall_time_seconds']:.1f} "
                     f"| {r['learn_timesteps_per_second']:,.0f} | {r['learn_env_steps_per_second']:,.0f} "
                     f"| {r['env_only_timesteps_per_second']:,.0f} |"
                     + ((f" {ratio:.2f} |" if ratio is not None else " 1 (shipped) |" if r.get("shipped") else " |")
                        if ratios else ""))
    return "\n".join(lines)


def add_ratios(rows: List[Dict[str, Any]]) -> None:
    """Give each candidate row ``ratio_to_shipped``: its env-steps/s in ``learn`` over the median of
    the shipped rows of the same learner and algo (rows with ``shipped`` true)."""
    for row in rows:
        if row.get("shipped"):
            continue
        shipped = [r["learn_env_steps_per_second"] for r in rows
                   if r.get("shipped") and r["env"] == row["env"] and r["algo"] == row["algo"]]
        if shipped:
            row["ratio_to_shipped"] = row["learn_env_steps_per_second"] / statistics.median(shipped)


def summary(rows: List[Dict[str, Any]]) -> str:
    """One line per layout: the median env-steps/s in ``learn`` over its repeats, and its ratio to the
    shipped entry's median."""
    groups: Dict[tuple, List[Dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["env"], row["algo"], row["vec_env"], row["shape"], bool(row.get("shipped"))),
                          []).append(row)
    shipped = {(key[0], key[1]): statistics.median(r["learn_env_steps_per_second"] for r in group)
               for key, group in groups.items() if key[4]}
    lines = []
    for (env, algo, kind, shape, is_shipped), group in groups.items():
        median = statistics.median(r["learn_env_steps_per_second"] for r in group)
        reference = shipped.get((env, algo))
        ratio = "the shipped entry" if is_shipped else (f"{median / reference:.2f}x the shipped entry"
                                                         if reference else "")
        lines.append(f"{env} {algo} {kind} {shape}: median {median:,.0f} env-steps/s in learn over "
                     f"{len(group)} repeat(s); {ratio}".rstrip("; "))
    return "\n".join(lines)


def _whole(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{quote(text)} is not a whole number") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"{value} must be at least {minimum}")
    return value


def _positive(text: str) -> int:
    return _whole(text, 1)


def _non_negative(text: str) -> int:
    return _whole(text, 0)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cable_comanip_env.learning.benchmark", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", nargs="+", choices=ENV_KINDS, default=["slave-only", "shared"])
    parser.add_argument("--algo", nargs="+", choices=["ppo", "sac"], default=["ppo"])
    parser.add_argument("--timesteps", type=_positive, default=50_000)
    parser.add_argument("--threads", type=_positive, default=1, help="torch threads")
    parser.add_argument("--seed", type=_non_negative, default=0, help="training seed (default: 0)")
    parser.add_argument("--vec-env", nargs="+", choices=VEC_ENV_KINDS, default=["batched"])
    parser.add_argument("--hyperparams", metavar="FILE.yaml", default=None,
                        help="hyperparameter file of the candidate (default: the shipped one)")
    parser.add_argument("--n-envs", type=_positive, default=None, help="env copies (default: the entry's)")
    parser.add_argument("--n-steps", type=_positive, default=None, help="PPO rollout length (default: the entry's)")
    parser.add_argument("--batch-size", type=_positive, default=None,
                        help="PPO minibatch size in SB3 timesteps (default: the entry's)")
    parser.add_argument("--n-epochs", type=_positive, default=None, help="PPO epochs per update (default: the entry's)")
    parser.add_argument("--mujoco-threads", type=_positive, default=None,
                        help="MuJoCo threads of the candidate's batched env (default: one per 4 copies, at most the "
                             "CPUs, as `cable-comanip train`)")
    parser.add_argument("--against-shipped", action="store_true",
                        help="also time the shipped entry as `cable-comanip train` runs it, alternating with the "
                             "candidate, and report the ratio")
    parser.add_argument("--repeats", type=_positive, default=1,
                        help="time every layout this many times, alternating (default: 1)")
    args = parser.parse_args(argv)
    overrides = {"n_steps": args.n_steps, "batch_size": args.batch_size, "n_epochs": args.n_epochs}
    try:  # every entry is read and checked before the first timing
        for algo in args.algo:
            for env_kind in args.env:
                bench_hyperparams(env_kind, algo, args.hyperparams, **overrides)
    except ConfigError as error:
        parser.error(str(error))
    rows: List[Dict[str, Any]] = []

    def run(env_kind: str, algo: str, shipped: bool, kind: str) -> None:
        result = (bench_learner(env_kind, algo, args.timesteps, seed=args.seed, threads=args.threads,
                                vec_env_kind="auto") if shipped else
                  bench_learner(env_kind, algo, args.timesteps, seed=args.seed, threads=args.threads,
                                vec_env_kind=kind, n_envs=args.n_envs, hyperparams_file=args.hyperparams,
                                mujoco_threads=args.mujoco_threads, **overrides))
        row = {"env": env_kind, "algo": algo, "shipped": shipped, **result}
        row["shape"] = layout(row) + (" (shipped)" if shipped else "")
        rows.append(row)
        print(format_results(rows[-1:]).splitlines()[-1], flush=True)

    for _ in range(args.repeats):
        for algo in args.algo:
            for env_kind in args.env:
                if args.against_shipped:
                    run(env_kind, algo, True, "auto")
                for kind in args.vec_env:
                    run(env_kind, algo, False, kind)
    if args.against_shipped:
        add_ratios(rows)
    print(format_results(rows))
    print(summary(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
