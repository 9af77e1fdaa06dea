"""Compare the admittance baseline and learned policies on the same scenario and held-out starts.

The harness behind ``cable-comanip compare``: :func:`compare` evaluates every
:class:`Contender` (a label and a policy factory, see :func:`baseline_contender`) on one
scenario and one list of reset seeds and returns a :class:`Comparison`;
:func:`format_comparison` prints it as one aligned table (one row per contender, the runs of
one learner as one row of a second table, see below),
:func:`format_comparison_markdown` as a Markdown table, :func:`comparison_to_dict` as JSON-able
data and :func:`plot_comparison` draws the error curves.

This module runs the episodes (:func:`compare`, :func:`torch_threads`) and is the public import
path of the whole harness; the parts live in one module each and are re-exported here:
:mod:`~cable_comanip_env.tools.contenders` (what is compared: contenders, flags, run metadata),
:mod:`~cable_comanip_env.tools.seed_stats` (intervals across training seeds),
:mod:`~cable_comanip_env.tools.comparison_results` (the results and their JSON),
:mod:`~cable_comanip_env.tools.grouping` (which runs are one learner) and
:mod:`~cable_comanip_env.tools.comparison_tables` (the text and Markdown tables).

Seed contract (held-out initial states, :mod:`cable_comanip_env.analysis.seeds`): the env draws
its initial state from its own generator, seeded by ``reset(seed=...)``, so the same seed gives
every contender the same start. Training code uses only seeds below :data:`FIRST_HELD_OUT_SEED`
(10 000); the default evaluation seeds :data:`HELD_OUT_SEEDS` (10 000 ... 10 019) are therefore
starts no learned policy has been trained on. Evaluating on other seeds is allowed, but the
header then says that the seeds are not held out.

Flags: every contender carries :class:`ContenderFlags` (``communication_less``,
``uses_baseline``, ``partner_baseline``), the baseline's by construction, a learned run's from its
learner kind (:data:`LEARNER_FLAGS`, one row per kind).

Training seeds: learned runs whose training settings agree on everything but the seed
(:func:`run_info`) are one learner trained several times. :func:`compare` groups them
(:class:`ContenderGroup`): for each metric of :data:`SEED_METRICS`, the mean over the runs and a
95 % Student-t interval (:func:`seed_interval`); the per-run results stay in the comparison.

Torch: :func:`compare` runs with torch limited to one thread (:func:`torch_threads`), as
training does; two threads on a loaded 2-core machine made a comparison 4-5 times slower.

Units: SI (m, s, N); angles are radians in every field and JSON value, degrees only in
printed tables and plots (columns say so).

    >>> from cable_comanip_env.tools.compare import Contender, baseline_contender, compare, format_comparison
    >>> still = Contender("hold still", lambda env: (lambda obs: {a: [0.0, 0.0, 0.0] for a in obs}))
    >>> result = compare([baseline_contender(), still], seeds=range(10_000, 10_002), progress=False,
    ...                  task__time_limit=2.0)
    >>> print(format_comparison(result))  # doctest: +SKIP
"""

from __future__ import annotations

import importlib.util
import sys
from collections import Counter
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, Iterator, List, Optional, Sequence, Union

from cable_comanip_env.analysis.episode import EpisodeResult
from cable_comanip_env.analysis.rollout import rollouts
from cable_comanip_env.analysis.seeds import FIRST_HELD_OUT_SEED, HELD_OUT_SEEDS, START_SETS, ood_start
from cable_comanip_env.envs.client_options import check_choice
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.tools.comparison_results import (Comparison, ContenderGroup, ContenderResult, ContenderSummary,
                                                        comparison_to_dict, summarize_contender)
from cable_comanip_env.tools.comparison_tables import (format_comparison, format_comparison_header,
                                                       format_comparison_markdown, format_groups)
from cable_comanip_env.tools.contenders import (BASELINE_FLAGS, BASELINE_LABEL, BASELINE_ROLES, LEARNER_FLAGS,
                                                Contender, ContenderFlags, RunInfo, baseline_contender,
                                                learned_contender, learner_flags, run_info, team_contender)
from cable_comanip_env.tools.formatting import seeds_text, short
from cable_comanip_env.tools.grouping import group_contenders, make_groups
from cable_comanip_env.tools.plots import plot_comparison
from cable_comanip_env.tools.progress import EpisodeProgress
from cable_comanip_env.tools.seed_stats import (CONFIDENCE, SEED_METRICS, SeedInterval, check_confidence, seed_interval,
                                                t_quantile)

__all__ = ["BASELINE_FLAGS", "BASELINE_LABEL", "BASELINE_ROLES", "CONFIDENCE", "FIRST_HELD_OUT_SEED",
           "HELD_OUT_SEEDS", "LEARNER_FLAGS", "SEED_METRICS", "Comparison", "Contender", "ContenderFlags",
           "ContenderGroup", "ContenderResult", "ContenderSummary", "RunInfo", "SeedInterval", "baseline_contender",
           "compare", "comparison_to_dict", "format_comparison", "format_comparison_header",
           "format_comparison_markdown", "format_groups", "group_contenders", "learned_contender", "learner_flags",
           "plot_comparison", "run_info", "seed_interval", "seeds_text", "summarize_contender", "t_quantile",
           "team_contender", "torch_threads"]


# ---------------------------------------------------------------------------- running
def compare(contenders: Sequence[Contender], scenario: Union[str, Path, Any] = "paper_regulation",
            seeds: Iterable[int] = HELD_OUT_SEEDS, progress: bool = True, group: bool = True,
            torch_threads: Optional[int] = 1, confidence: float = CONFIDENCE, starts: str = "held-out",
            **overrides: Any) -> Comparison:
    """Evaluate every contender on `scenario` for every seed.

    One env is built per contender from (scenario, overrides), all of them before the first
    episode runs, so a bad scenario or override fails at once. Each episode is
    ``rollout(env, contender.policy_factory(env), seed)`` (:mod:`cable_comanip_env.analysis.rollout`);
    as the env reseeds its generator on ``reset(seed=...)``, a seed gives every contender the
    same initial state.

    Args:
        contenders: the policies, e.g. ``[baseline_contender(), learned_contender(load_run(path))]``.
        scenario: shipped scenario name, YAML path or an :class:`~cable_comanip_env.core.params.EnvConfig`.
        seeds: reset seeds (default :data:`HELD_OUT_SEEDS`); non-negative, no duplicates.
        progress: show a tqdm progress bar on stderr (silently none if tqdm is missing).
        group: group the runs of one learner across training seeds (:func:`group_contenders`).
        torch_threads: torch's intra-op threads during the comparison (restored afterwards; see
            :func:`torch_threads`); None leaves torch alone.
        confidence: confidence level of the intervals across training seeds.
        starts: ``"held-out"`` (each seed's draw from the training distribution) or ``"ood"``
            (each seed's :func:`~cable_comanip_env.analysis.seeds.ood_start`: farther and more
            turned than any training start), the same start for every contender.
        **overrides: config overrides in the env's keyword form (``task__time_limit=5.0``,
            ``internal_force=0.7``).

    Returns:
        The :class:`Comparison`.

    Raises:
        ValueError: no contender, duplicate or empty labels, no seed, a negative or repeated seed,
            two runs of one learner with the same training seed, a bad thread count or confidence,
            an unknown start set (or ``"ood"`` for a scenario with a fixed start).
        ConfigError: unknown scenario or bad override (a ValueError).
    """
    contenders = list(contenders)
    seed_list = [int(s) for s in seeds]
    _check_contenders(contenders)
    _check_seeds(seed_list)
    _check_threads(torch_threads)
    check_confidence(confidence)
    check_choice("starts", starts, START_SETS)
    group_indices = group_contenders(contenders) if group else []
    envs: List[CableComanipEnv] = []
    try:
        for _ in contenders:
            envs.append(CableComanipEnv(scenario, **overrides))
        config = envs[0].config
        options: Optional[Callable[[Optional[int]], dict]] = None
        if starts == "ood":
            ood: Dict[Optional[int], dict] = {seed: {"initial_state": ood_start(config, seed)}  # refuses a fixed start
                                              for seed in seed_list}
            options = ood.__getitem__
        comparison = Comparison(
            scenario=scenario if isinstance(scenario, str) else _scenario_name(scenario), overrides=dict(overrides),
            seeds=seed_list, internal_force=config.task.internal_force,
            position_tolerance=config.task.success_position_tolerance,
            attitude_tolerance=config.task.success_attitude_tolerance, time_limit=config.task.time_limit,
            starts=starts)
        bar = EpisodeProgress(len(contenders) * len(seed_list), progress, "compare")
        try:
            with _limited_torch(torch_threads):
                for contender, env in zip(contenders, envs):
                    def count(result: EpisodeResult, label: str = contender.label) -> None:
                        bar.done(f"{label} seed={result.label}")

                    episodes = rollouts(env, contender.policy_factory, seed_list, options, on_episode=count)
                    comparison.contenders.append(ContenderResult(contender.label, contender.source, episodes,
                                                                 contender.flags, contender.run))
        finally:
            bar.close()
    finally:
        for env in envs:
            env.close()
    comparison.groups = make_groups(comparison.contenders, group_indices, confidence)
    return comparison


def _scenario_name(scenario: Any) -> str:
    """A scenario given as a path or a config, for the header (a config is not printed whole)."""
    return str(scenario) if isinstance(scenario, Path) else "(config object)"


# ---------------------------------------------------------------------------- torch threads
def _check_threads(threads: Optional[int]) -> None:
    if threads is None:
        return
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"torch_threads {short(threads)} must be an integer >= 1 (or None to leave torch alone)")


@contextmanager
def torch_threads(threads: Optional[int]) -> Iterator[None]:
    """Limit torch's intra-op threads to `threads` inside the block, then restore them.

    The comparison's (and training's) networks are tiny, batch-of-one MLPs: extra threads only
    add synchronisation, and on a loaded machine they compete with the physics (a comparison
    took 5 min 23 s with two threads against 69 s with one). Set this before any model is loaded.
    Does nothing if torch is not installed, or for ``threads=None``.

    Raises:
        ValueError: `threads` is not an integer >= 1 (nor None).
    """
    _check_threads(threads)
    if threads is None or ("torch" not in sys.modules and importlib.util.find_spec("torch") is None):
        yield
        return
    import torch  # optional dependency (the train extra): only when installed

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


@contextmanager
def _limited_torch(threads: Optional[int]) -> Iterator[None]:
    """:func:`torch_threads` if torch is already imported (a loaded model imported it), else nothing:
    a comparison of torch-free policies does not pay for importing torch."""
    if threads is not None and "torch" in sys.modules:
        with torch_threads(threads):
            yield
    else:
        yield


def _check_contenders(contenders: Sequence[Contender]) -> None:
    if not contenders:
        raise ValueError("contenders is empty: compare needs at least one policy")
    seen = set()
    for contender in contenders:
        label = contender.label
        if not isinstance(label, str):
            raise ValueError(f"contender label of type {type(label).__name__}: expected a non-empty string")
        if not label.strip():
            raise ValueError(f"contender label {short(label)}: expected a non-empty string")
        if label in seen:
            raise ValueError(f"duplicate contender label {short(label)}: labels name the table rows and must be unique")
        seen.add(label)
        if not callable(contender.policy_factory):
            raise ValueError(f"contender {short(label)}: policy_factory is not callable")


def _check_seeds(seeds: Sequence[int]) -> None:
    if not seeds:
        raise ValueError("seeds is empty")
    negative = [s for s in seeds if s < 0]
    if negative:
        raise ValueError(f"seeds must be >= 0, got {negative[0]}")
    repeated = sorted(s for s, n in Counter(seeds).items() if n > 1)
    if repeated:
        raise ValueError(f"seed {repeated[0]} is given more than once (it would count twice)")

