"""Train a communication-less (or the centralized oracle) policy with Stable-Baselines3.

:func:`train` builds the learner's vector env from the scenario, the hyperparameter entry's
``env_kwargs`` and reward wrappers, trains, evaluates periodically on held-out validation
seeds, and writes a *run directory*:

======================  ==============================================================
``policy.pt``           the final policy's weights (tensors only, no pickled objects)
``normalization.json``  the observation/return normalisation statistics (if ``normalize``)
``best/``               the same files for the policy with the best validation result so far
``config.yaml``         the exact :class:`~cable_comanip_env.core.params.EnvConfig` trained on
``train.yaml``          learner, algorithm, seed, budget, scenario, overrides and the
                        hyperparameter entry as used (reloadable; it defines the architecture)
``metadata.json``       package versions, git commit, wall time, env-steps per second,
                        the periodic evaluations, ``run_format``
``tb/``                 TensorBoard logs (when tensorboard is installed)
======================  ==============================================================

Nothing in it is a pickle (:mod:`~cable_comanip_env.learning.run_format`), so
:func:`~cable_comanip_env.learning.policies.load_run` can load a run someone shared safely.

Seeds: training env copy ``i`` is reset first with ``seed + i`` (then its own generator
continues), the periodic evaluation uses :data:`VALIDATION_SEEDS`, and the comparison's
held-out seeds (:data:`cable_comanip_env.analysis.seeds.HELD_OUT_SEEDS`) lie above both, so the
three never overlap.
"""

from __future__ import annotations

import importlib.util
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np
import torch
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from cable_comanip_env._version import __version__
from cable_comanip_env.analysis.jsonable import jsonable
from cable_comanip_env.analysis.metrics import summarize
from cable_comanip_env.analysis.rollout import rollout
from cable_comanip_env.core.config import DEFAULT_SCENARIO, config_to_yaml, load_config
from cable_comanip_env.core.validation import quote
from cable_comanip_env.core.params import ConfigError, EnvConfig
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.learning.algorithms import algorithm_class
from cable_comanip_env.learning.curriculum_callback import CurriculumCallback
from cable_comanip_env.learning.hyperparams import MAX_ENVS, Hyperparams, agent_slots, load_hyperparams, whole_number
from cable_comanip_env.learning.learner_envs import (
    learner_policy,
    make_learner_env,
    make_parallel_env,
    make_vec_env,
    resolve_learner_vec_env,
)
from cable_comanip_env.learning.policies import LearnedPolicy, check_partner, load_run
from cable_comanip_env.learning.provenance import git_commit, machine_record, package_versions
from cable_comanip_env.learning.run_format import (PARTNER_DIR, PICKLE_FILES, POLICY_FILE, RUN_FORMAT,
                                                   check_policy_size, checkpoint_name, copy_run, save_policy,
                                                   selection_key)

__all__ = ["MAX_TRAINING_SEED", "VALIDATION_SEEDS", "TrainResult", "git_commit", "make_learner_env",
           "make_parallel_env", "make_vec_env", "package_versions", "save_model", "train"]

#: Seeds of the periodic evaluation during training (training seeds stay below them).
VALIDATION_SEEDS = tuple(range(5_000, 5_100))
#: The quality a run's time to quality waits for: this success rate of the validation-best policy
#: on the validation starts (19 of 20).
QUALITY_SUCCESS_RATE = 0.95
#: The fewest validation episodes a time to quality is measured on (fewer: recorded, flagged).
QUALITY_EPISODES = 20
#: Training seeds must leave room for every env copy below :data:`VALIDATION_SEEDS`.
MAX_TRAINING_SEED = VALIDATION_SEEDS[0] - 1_000

# ---------------------------------------------------------------------------- periodic evaluation
class PeriodicEvaluation(BaseCallback):
    """Every `freq` timesteps: run the deterministic policy on the validation seeds, log
    success rate and median final errors, keep the best policy in ``best/`` (highest success
    rate, then the smallest sum of the median errors divided by their tolerances).

    Args:
        run_dir: the run directory (``best/`` goes in it).
        hyperparams: the learner's entry.
        config: the env config trained on (the scenario with ``env_kwargs`` and the overrides).
        freq: evaluate every this many SB3 timesteps.
        episodes: validation episodes per evaluation (the first of :data:`VALIDATION_SEEDS`).
        log: where the one-line evaluation reports go.
    """

    def __init__(self, run_dir: Path, hyperparams: Hyperparams, config: EnvConfig, freq: int, episodes: int,
                 log: Callable[[str], None], partner: Optional[LearnedPolicy] = None):
        super().__init__()
        self.run_dir, self.hyperparams, self.freq, self.episodes, self.log = run_dir, hyperparams, freq, episodes, log
        self.partner = partner
        self.env = CableComanipEnv(config)
        self.history: List[Dict[str, Any]] = []
        self.best_key: Optional[Tuple[float, float]] = None
        self.next_at = freq
        #: ``time.perf_counter()`` when ``learn`` started (each record's ``wall_seconds`` counts from it).
        self.started: Optional[float] = None

    def _on_training_start(self) -> None:
        self.started = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_at:
            self.next_at += self.freq
            self.evaluate()
        return True

    def evaluate(self) -> Dict[str, Any]:
        """Run the validation episodes now, record and log them, keep ``best/``; returns the record."""
        model = self.model
        learned = LearnedPolicy(model, self.hyperparams.env_kind, model.get_vec_normalize_env(),
                                self.hyperparams.residual_scale, self.hyperparams.frame_stack,
                                self.hyperparams.communication_delay, self.partner)
        results = [rollout(self.env, learned.for_env(self.env), seed) for seed in VALIDATION_SEEDS[:self.episodes]]
        summary = summarize(results)
        record: Dict[str, Any] = {"timesteps": int(self.num_timesteps), "success_rate": summary.success_rate,
                  "median_final_position_error": summary.median_final_position_error,
                  "median_final_attitude_error": summary.median_final_attitude_error,
                  "mean_return": float(np.mean([r.episode_return for r in results])),
                  "terminated": sum(r.termination_reason is not None for r in results),
                  # wall time since learn() started, this evaluation included [s]
                  "wall_seconds": (round(time.perf_counter() - self.started, 2) if self.started is not None
                                   else None)}
        self.history.append(record)
        for name in ("success_rate", "median_final_position_error", "median_final_attitude_error", "mean_return"):
            self.logger.record(f"eval/{name}", record[name])
        # Best: the highest success rate, then the smallest median errors in units of the tolerances.
        task = self.env.config.task
        key = selection_key(record, task.success_position_tolerance, task.success_attitude_tolerance)
        improved = self.best_key is None or key > self.best_key
        if improved:
            self.best_key = key
            save_model(self.run_dir / "best", model)
        self.log(f"eval @ {record['timesteps']:>9,d}: success {record['success_rate']:.0%}, median final error "
                 f"{record['median_final_position_error']:.4f} m / "
                 f"{math.degrees(record['median_final_attitude_error']):.2f} deg, "
                 f"{record['terminated']} terminated{' (best so far)' if improved else ''}")
        return record


def time_to_quality(evaluations: List[Dict[str, Any]], episodes: int) -> Dict[str, Any]:
    """When the run first reached quality: the first periodic evaluation whose validation success
    rate is at least :data:`QUALITY_SUCCESS_RATE` (that policy is then the validation-best so far,
    since ``best/`` ranks by success first).

    Args:
        evaluations: the periodic evaluation records, in order (``timesteps``, ``success_rate``,
            ``wall_seconds``).
        episodes: validation episodes per evaluation.

    Returns:
        ``{"reached", "seconds", "timesteps", "success_rate_threshold", "validation_episodes",
        "measured_on_enough_episodes"}``: ``seconds`` the wall time since ``learn`` started,
        evaluations included [s], and ``timesteps`` SB3's count then (both None if never
        reached); ``measured_on_enough_episodes`` False below :data:`QUALITY_EPISODES` episodes
        (a rate on 5 episodes is not 19 of 20).
    """
    first = next((record for record in evaluations if record["success_rate"] >= QUALITY_SUCCESS_RATE), None)
    return {"reached": first is not None,
            "seconds": None if first is None else first.get("wall_seconds"),
            "timesteps": None if first is None else first["timesteps"],
            "success_rate_threshold": QUALITY_SUCCESS_RATE, "validation_episodes": episodes,
            "measured_on_enough_episodes": episodes >= QUALITY_EPISODES}


# ---------------------------------------------------------------------------- saving
def save_model(directory: Path, model: BaseAlgorithm) -> None:
    """The data-only files of `model` in `directory`: ``policy.pt`` and, if the model trains on a
    ``VecNormalize``, ``normalization.json`` (see :mod:`~cable_comanip_env.learning.run_format`)."""
    save_policy(directory, model.policy, model.get_vec_normalize_env())


# ---------------------------------------------------------------------------- training
@dataclass
class TrainResult:
    """What :func:`train` did.

    Attributes:
        run_dir: the run directory.
        timesteps: SB3 timesteps trained (agent-steps for ``shared`` and ``mappo``).
        env_steps: env steps (= timesteps, or timesteps / 2 for ``shared`` and ``mappo``).
        wall_time: seconds inside ``learn``.
        evaluations: the periodic evaluation records.
        model: the trained SB3 model, in memory (its vector env closed); what the run directory's
            ``policy.pt`` and ``normalization.json`` hold.
    """

    run_dir: Path
    timesteps: int
    env_steps: int
    wall_time: float
    evaluations: List[Dict[str, Any]] = field(default_factory=list)
    model: Optional[BaseAlgorithm] = field(default=None, repr=False)

    @property
    def env_steps_per_second(self) -> float:
        """Env steps per second of wall time inside ``learn`` (NaN if no time passed)."""
        return self.env_steps / self.wall_time if self.wall_time > 0 else math.nan


def train(env_kind: str, algo: str = "ppo", out: Union[str, Path] = "runs/run", timesteps: Optional[int] = None,
          seed: int = 0, scenario: Any = DEFAULT_SCENARIO, overrides: Optional[Mapping[str, Any]] = None,
          hyperparams: Union[Hyperparams, str, Path, None] = None, progress: bool = True,
          eval_freq: Optional[int] = None, eval_episodes: Optional[int] = None, n_envs: Optional[int] = None,
          threads: int = 1, log: Callable[[str], None] = print, vec_env: str = "auto",
          partner: Union[str, Path, None] = None) -> TrainResult:
    """Train `algo` on the `env_kind` learner and write the run directory `out`.

    Args:
        env_kind: ``slave-only``, ``master-only``, ``centralized``, ``shared``, ``mappo`` or a residual
            learner (``residual-shared``, ``residual-mappo``, ``residual-slave-only``, ``residual-master-only``).
        algo: ``ppo`` or ``sac``.
        out: run directory (created; one that already holds a policy is an error).
        timesteps: SB3 timesteps (default: the entry's ``n_timesteps``); agent-steps for ``shared``, ``mappo``.
        seed: training seed (SB3's and the env copies' first resets), 0..:data:`MAX_TRAINING_SEED`.
        scenario: scenario name or YAML path.
        overrides: config overrides on top of the entry's ``env_kwargs``.
        hyperparams: a :class:`Hyperparams`, a hyperparameter file, or None for the shipped one.
        progress: SB3's progress bar (needs tqdm and rich).
        eval_freq, eval_episodes: override the entry's periodic evaluation (0: none).
        n_envs: override the entry's number of env copies.
        threads: torch threads (one is as fast as two on a 2-core machine).
        vec_env: ``"auto"`` (batched from
            :data:`~cable_comanip_env.learning.learner_envs.AUTO_BATCHED_MIN_COPIES` copies on),
            ``"batched"`` (the copies as one batched env) or ``"dummy"`` (the original loop over
            single envs); the same episodes and rewards
            (:func:`~cable_comanip_env.learning.learner_envs.make_vec_env`). The metadata records
            the one used.
        log: where progress lines go.
        partner: for a per-robot learner, a run directory (or its ``best/``) of the other robot's
            per-robot learner, which flies that robot in training instead of the admittance baseline
            (from its own observation). It is copied into the run (``partner/``), so the run stays
            self-contained; evaluation and ``compare`` fly the two together, no baseline inside.

    Raises:
        ConfigError: bad learner, algo, hyperparameters, scenario, overrides, vec_env or partner
            (before training).
        FileExistsError: `out` already holds a policy (``policy.pt``, or an old ``model.zip``).
    """
    if not isinstance(seed, int) or not 0 <= seed <= MAX_TRAINING_SEED:
        raise ConfigError(f"seed={quote(seed)} must be an integer in 0..{MAX_TRAINING_SEED} (validation seeds start "
                          f"at {VALIDATION_SEEDS[0]})")
    if not isinstance(hyperparams, Hyperparams):
        hyperparams = load_hyperparams(algo, env_kind, hyperparams)
    elif (hyperparams.algo, hyperparams.env_kind) != (algo, env_kind):
        raise ConfigError(f"hyperparams are for {hyperparams.algo}/{hyperparams.env_kind}, not {algo}/{env_kind}")
    overrides = dict(overrides or {})
    env_overrides = {**hyperparams.env_kwargs, **overrides}
    config = load_config(scenario, **env_overrides)  # fails here, before anything is written
    if hyperparams.curriculum is not None:
        hyperparams.curriculum.check_scenario(config)  # its last stage must be this config itself
    timesteps = whole_number("timesteps", timesteps if timesteps is not None else hyperparams.n_timesteps, 1)
    copies = whole_number("n_envs", n_envs if n_envs is not None else hyperparams.n_envs, 1, MAX_ENVS)
    resolved_vec_env = resolve_learner_vec_env(hyperparams, vec_env, copies)
    # the shared learners (shared, mappo) seed slot N i's copy with seed + N i (N robots)
    slots = copies * agent_slots(env_kind, config.num_robots)
    if seed + slots > VALIDATION_SEEDS[0]:
        raise ConfigError(f"seed={seed} with {copies} env copies would reset copies with the validation seeds "
                          f"(from {VALIDATION_SEEDS[0]}); use a smaller seed or fewer copies")
    freq = whole_number("eval_freq", hyperparams.eval_freq if eval_freq is None else eval_freq)
    episodes = whole_number("eval_episodes", hyperparams.eval_episodes if eval_episodes is None else eval_episodes,
                            1, len(VALIDATION_SEEDS))
    run_dir = Path(out)
    for name in (POLICY_FILE, *PICKLE_FILES, PARTNER_DIR):
        if (run_dir / name).exists():
            raise FileExistsError(f"{run_dir / name} exists; choose another --out")
    partner_run = None
    if partner is not None:
        partner_run = load_run(partner)
        try:
            check_partner(env_kind, partner_run.policy)
        except ValueError as error:
            raise ConfigError(f"partner {partner}: {error}") from None
    if progress:
        progress = _progress_bar_available(log)

    # The source the run trains from: read before training, since the checkout may move during a long run.
    source_commit = git_commit()
    torch.set_num_threads(threads)
    # Every env copy is built from the config resolved once (re-applying env_kwargs to it changes nothing).
    partner_policy = partner_run.policy if partner_run is not None else None
    vector_env, _ = make_vec_env(hyperparams, config, None, seed, copies, vec_env=vec_env, partner=partner_policy)
    curriculum = None
    if hyperparams.curriculum is not None:
        curriculum = CurriculumCallback(hyperparams.curriculum, config, timesteps)
        curriculum.start(vector_env)  # the first episodes (SB3's first reset, in learn) start at stage 0
    tensorboard = str(run_dir / "tb") if _tensorboard_available() else None
    policy, policy_kwargs = learner_policy(hyperparams, config)  # mappo: the centralized-critic policy class
    check_policy_size(hyperparams, vector_env.observation_space, vector_env.action_space)  # before SB3 allocates
    model = algorithm_class(algo)(policy, vector_env, seed=seed, verbose=0, device="cpu",
                                  tensorboard_log=tensorboard, policy_kwargs=policy_kwargs,
                                  **hyperparams.sb3_algo_kwargs())
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(config_to_yaml(config))
    settings = {"env": env_kind, "algo": algo, "seed": seed, "timesteps": timesteps, "scenario": str(scenario),
                "overrides": overrides, "n_envs": copies, "hyperparams_file": hyperparams.source,
                "hyperparams": hyperparams.to_dict()}
    if partner_run is not None and partner is not None:
        copy_run(partner, run_dir / PARTNER_DIR)
        settings["partner"] = {"run": str(Path(partner).resolve()), "checkpoint": checkpoint_name(partner),
                               "learner": partner_run.env_kind, "seed": partner_run.settings.get("seed")}
    (run_dir / "train.yaml").write_text(yaml.safe_dump(settings, sort_keys=False))
    # The periodic evaluation runs on its own env of `config`: always the final task, never a curriculum stage.
    callback = (PeriodicEvaluation(run_dir, hyperparams, config, freq, episodes, log, partner_policy)
                if freq else None)
    callbacks: List[BaseCallback] = [c for c in (curriculum, callback) if c is not None]

    log(f"training {algo} on {env_kind} for {timesteps:,d} timesteps (seed {seed}) -> {run_dir}")
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=timesteps, callback=CallbackList(callbacks) if callbacks else None,
                    progress_bar=progress,
                    tb_log_name=f"{algo}_{env_kind}")
    finally:
        wall_time = time.perf_counter() - start
        vector_env.close()
    if callback is not None and (not callback.history or callback.history[-1]["timesteps"] != model.num_timesteps):
        callback.evaluate()
    save_model(run_dir, model)
    trained = int(model.num_timesteps)
    env_steps = trained // agent_slots(env_kind, config.num_robots)
    result = TrainResult(run_dir, trained, env_steps, wall_time, list(callback.history) if callback else [], model)
    quality: Optional[Dict[str, Any]] = time_to_quality(result.evaluations, episodes) if freq else None
    meta: Dict[str, Any] = {"cable_comanip_env": __version__, "run_format": RUN_FORMAT, "git_commit": source_commit,
            "versions": package_versions(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "torch_threads": threads,
            "vec_env": resolved_vec_env,
            "machine": machine_record(),
            "timesteps": trained, "env_steps": env_steps, "wall_time_seconds": round(wall_time, 2),
            "env_steps_per_second": round(result.env_steps_per_second, 1),
            "timesteps_per_second": round(trained / wall_time, 1) if wall_time > 0 else None,
            "validation_seeds": list(VALIDATION_SEEDS[:episodes]) if freq else [],
            "evaluations": result.evaluations,
            "time_to_quality": quality,
            **({"curriculum": curriculum.record()} if curriculum is not None else {})}
    (run_dir / "metadata.json").write_text(json.dumps(jsonable(meta), indent=2, allow_nan=False) + "\n")
    if quality is not None:
        log(f"time to quality (validation success >= {QUALITY_SUCCESS_RATE:.0%} on {episodes} starts): "
            + (f"{quality['seconds']:.0f} s at {quality['timesteps']:,d} timesteps" if quality["reached"]
               else "not reached") + ("" if quality["measured_on_enough_episodes"]
                                      else f" (fewer than {QUALITY_EPISODES} starts: indicative only)"))
    log(f"done: {trained:,d} timesteps in {wall_time:.0f} s ({result.env_steps_per_second:,.0f} env-steps/s); "
        f"saved {run_dir}")
    return result


def _tensorboard_available() -> bool:
    return importlib.util.find_spec("tensorboard") is not None


def _progress_bar_available(log: Callable[[str], None]) -> bool:
    missing = [name for name in ("tqdm", "rich") if importlib.util.find_spec(name) is None]
    if missing:
        log(f"no progress bar: {' and '.join(missing)} not installed (pip install tqdm rich)")
    return not missing
