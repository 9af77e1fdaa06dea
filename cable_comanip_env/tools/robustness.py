"""The robustness table: every contender on a named set of scenario variants.

``cable-comanip compare --robustness`` (:func:`run_robustness`) evaluates the contenders of a
comparison (the admittance baseline, learned runs) on each :class:`Variant` of
:data:`VARIANTS`: the comparison's scenario with one perturbation the contenders were not
trained or tuned for. Each variant is one :func:`~cable_comanip_env.tools.compare.compare` on
the same seeds, so within a variant every contender starts from the same states.
:func:`format_robustness` prints one table (rows variants, columns contenders; each cell the
successes, the median final position and attitude errors; runs of one learner with several
training seeds make one column of means, see :mod:`~cable_comanip_env.tools.compare`),
:func:`format_robustness_markdown`
the same as Markdown and :func:`robustness_to_dict` as JSON.

A variant's overrides are a function of the scenario's config (with the user's overrides), so
"20 % heavier" means 20 % of *this* scenario's load. Where a variant changes the plant, the
controller keeps believing the configured plant (the ``controller`` section, see
``docs/disturbances.md``): the change is a model error for the baseline, as a plant the
learned policies never saw is for them.

Units: SI; angles in radians in the JSON, degrees in the tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from cable_comanip_env.analysis.jsonable import json_float, jsonable
from cable_comanip_env.analysis.seeds import HELD_OUT_SEEDS, START_SETS, all_held_out
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.envs.client_options import check_choice
from cable_comanip_env.tools.compare import (Comparison, ContenderGroup, Contender, _check_contenders, _check_seeds,
                                             compare, group_contenders)
from cable_comanip_env.tools.experiments.base import NOMINAL_ANCHORS, PAPER_NOISE
from cable_comanip_env.tools.experiments.sensitivity import ANCHOR_DIRECTIONS
from cable_comanip_env.tools.experiments.transport import UNCERTAIN_PLANT_ANCHORS
from cable_comanip_env.tools.formatting import fmt, fmt_deg, seeds_text, short, starts_text

__all__ = ["ANCHOR_ERROR", "MASS_ERROR", "VARIANTS", "RobustnessResult", "Variant", "VariantResult",
           "format_robustness", "format_robustness_markdown", "robustness_to_dict", "run_robustness",
           "select_variants"]

#: Relative error of the load mass in the mass variants (the plant's, then the controller's belief).
MASS_ERROR = 0.2
#: The controller's anchor error in ``controller_anchors``: Db of the tech report's VI-D.
ANCHOR_ERROR = 0.2
#: VI-B's plant anchors as offsets from the nominal ones [m] (so they apply to any anchor offset d).
_UNCERTAIN_ANCHOR_SHIFT = {agent: tuple(np.subtract(UNCERTAIN_PLANT_ANCHORS[agent], NOMINAL_ANCHORS[agent]).tolist())
                           for agent in NOMINAL_ANCHORS}
#: VI-B's belief of the rest lengths (+5 %) and of the load mass (+20 %).
_UNCERTAIN_REST_LENGTH, _UNCERTAIN_MASS = 1.05, 1.2


@dataclass(frozen=True)
class Variant:
    """One perturbation of the scenario.

    Attributes:
        name: its row name and ``--variants`` name.
        description: what it changes, with units.
        overrides: ``config -> overrides`` (the env's keyword form) applied on top of the
            scenario's config (which includes the user's overrides).
    """

    name: str
    description: str
    overrides: Callable[[EnvConfig], Dict[str, Any]]


def _anchors(config: EnvConfig, believed: bool) -> Dict[str, List[float]]:
    """The anchors ``{agent: [x, y, z]}`` [m] of the plant, or of the controller's model."""
    model = config.controller_model() if believed else config.plant_model()
    return {agent: [float(x) for x in anchor] for agent, anchor in zip(model.agents, model.anchors)}


def _believed_plant(config: EnvConfig) -> Dict[str, Any]:
    """The ``controller`` load section that pins the controller's beliefs to the configured plant."""
    belief = config.controller_model()
    return {"load": {"mass": belief.load_mass, "anchors": _anchors(config, believed=True)}}


def _load_mass(factor: float) -> Callable[[EnvConfig], Dict[str, Any]]:
    def overrides(config: EnvConfig) -> Dict[str, Any]:
        load = config.load
        return {"load": {"mass": load.mass * factor, "inertia": [j * factor for j in load.inertia]},
                "controller": _believed_plant(config)}
    return overrides


def _controller_mass(config: EnvConfig) -> Dict[str, Any]:
    return {"controller": {"load": {"mass": (1.0 + MASS_ERROR) * config.controller_model().load_mass}}}


def _controller_anchors(config: EnvConfig) -> Dict[str, Any]:
    believed = _anchors(config, believed=True)
    scale = ANCHOR_ERROR * float(np.linalg.norm(believed[config.agents[0]]))
    moved = {agent: (np.array(anchor) + scale * ANCHOR_DIRECTIONS[agent]).tolist()
             for agent, anchor in believed.items()}
    return {"controller": {"load": {"anchors": moved}}}


def _uncertainty(config: EnvConfig) -> Dict[str, Any]:
    belief = config.controller_model()
    plant = _anchors(config, believed=False)
    moved = {agent: (np.add(anchor, _UNCERTAIN_ANCHOR_SHIFT[agent])).tolist() for agent, anchor in plant.items()}
    return {
        "task__observation_noise": dict(PAPER_NOISE),
        "load": {"anchors": moved},
        "controller": {"load": {"mass": _UNCERTAIN_MASS * belief.load_mass, "anchors": _anchors(config, believed=True)},
                       "cables": {agent: {"rest_length": _UNCERTAIN_REST_LENGTH * length}
                                  for agent, length in zip(belief.agents, belief.rest_length)}},
    }


def _constant(overrides: Dict[str, Any]) -> Callable[[EnvConfig], Dict[str, Any]]:
    return lambda config: {key: value for key, value in overrides.items()}


#: The robustness set, in table order.
VARIANTS: Tuple[Variant, ...] = (
    Variant("nominal", "the scenario as configured", _constant({})),
    Variant("observation_noise", "the tech report's VI-A measurement noise (configs/paper_noise.yaml): Gaussian, std "
            "0.005 m, 0.01 m/s, 0.01 N on each robot's measured position, velocity and cable force",
            _constant({"task__observation_noise": dict(PAPER_NOISE)})),
    Variant("load_mass_+20", "the load 20 % heavier (mass and inertia x 1.2); the controller believes the configured "
            "load", _load_mass(1.0 + MASS_ERROR)),
    Variant("load_mass_-20", "the load 20 % lighter (mass and inertia x 0.8); the controller believes the configured "
            "load", _load_mass(1.0 - MASS_ERROR)),
    Variant("controller_mass_+20", "the controller believes the load 20 % heavier than it is (VI-C at Dm = 1.2)",
            _controller_mass),
    Variant("controller_anchors", "the controller believes anchors moved by 0.2 |Lb_1| along d_1 = [1, 1, 1]/sqrt(3), "
            "d_2 = [-1, 1, 1]/sqrt(3) (VI-D at Db = 0.2, our reading of its directions)", _controller_anchors),
    Variant("internal_force_0.5", "internal force t_L = 0.5 N", _constant({"internal_force": 0.5})),
    Variant("internal_force_1.5", "internal force t_L = 1.5 N (the paper's)", _constant({"internal_force": 1.5})),
    Variant("internal_force_3", "internal force t_L = 3 N", _constant({"internal_force": 3.0})),
    Variant("uncertainty", "the tech report's VI-B on this scenario: the VI-A noise, the controller believes rest "
            "lengths +5 % and the load 20 % heavier, and the plant's anchors are moved by [0.067, 0.01, 0.02] m "
            "(master) and [-0.037, 0.02, 0.03] m (slave, load frame) while the controller believes the configured ones",
            _uncertainty),
    Variant("wrench", "a constant external force of 0.5 N downwards on the load (docs/disturbances.md)",
            _constant({"disturbances": {"load_force": [0.0, 0.0, -0.5]}})),
    Variant("gusts", "gusts on the load (docs/disturbances.md): Poisson arrivals at 0.2 per second, each 0.5 s of a "
            "force of std 0.3 N per world axis", _constant({"disturbances": {"gust_rate": 0.2, "gust_force": 0.3,
                                                                             "gust_duration": 0.5}})),
    Variant("quadrotor", "quadrotor robots under the geometric flight controller instead of double integrators "
            "(docs/quadrotor.md)", _constant({"robot_model": "quadrotor"})),
)


def select_variants(names: Optional[Iterable[str]] = None) -> List[Variant]:
    """The variants named (all of :data:`VARIANTS` for None), in the order given.

    Raises:
        ValueError: an unknown or repeated name, or an empty selection.
    """
    if names is None:
        return list(VARIANTS)
    by_name = {v.name: v for v in VARIANTS}
    chosen: List[Variant] = []
    for name in names:
        if name not in by_name:
            raise ValueError(f"unknown robustness variant {short(name)}; expected some of {list(by_name)}")
        if by_name[name] in chosen:
            raise ValueError(f"robustness variant {short(name)} is given more than once")
        chosen.append(by_name[name])
    if not chosen:
        raise ValueError("no robustness variant selected")
    return chosen


# ---------------------------------------------------------------------------- running
@dataclass
class VariantResult:
    """One variant's comparison.

    Attributes:
        variant: the :class:`Variant`.
        overrides: its overrides, resolved on the scenario's config.
        comparison: every contender on it (same seeds for all).
    """

    variant: Variant
    overrides: Dict[str, Any]
    comparison: Comparison


@dataclass
class RobustnessResult:
    """Every contender on every variant.

    Attributes:
        scenario: scenario name or YAML path.
        overrides: the user's overrides, applied before each variant's.
        seeds: the reset seeds of every episode (the same for every variant and contender).
        variants: one :class:`VariantResult` per variant, in order.
        starts: the start set (``"held-out"`` or ``"ood"``, as :func:`~cable_comanip_env.tools.compare.compare`).
    """

    scenario: str
    overrides: Dict[str, Any]
    seeds: List[int]
    variants: List[VariantResult] = field(default_factory=list)
    starts: str = "held-out"

    @property
    def labels(self) -> List[str]:
        """The contenders' labels, every run's (the JSON's results)."""
        return self.variants[0].comparison.labels if self.variants else []

    @property
    def columns(self) -> List[str]:
        """The table's columns: the contenders in no group, then the groups of runs of one learner."""
        if not self.variants:
            return []
        first = self.variants[0].comparison
        return [c.label for c in first.ungrouped] + [g.label for g in first.groups]


def run_robustness(contenders: Sequence[Contender], scenario: Union[str, Path] = "paper_regulation",
                   seeds: Iterable[int] = HELD_OUT_SEEDS, variants: Optional[Iterable[str]] = None,
                   progress: bool = True, torch_threads: Optional[int] = 1, group: bool = True,
                   starts: str = "held-out", **overrides: Any) -> RobustnessResult:
    """Evaluate every contender on every variant (see the module docstring).

    Every variant's config is built before the first episode runs, so a bad variant or
    override fails at once.

    Args:
        contenders: as for :func:`~cable_comanip_env.tools.compare.compare`.
        scenario: shipped scenario name or YAML path.
        seeds: reset seeds (default: the 20 held-out seeds); fewer cut the cost.
        variants: names of :data:`VARIANTS` to run (default: all, in table order).
        progress: a progress bar per variant on stderr.
        torch_threads: torch's threads during the runs (see :func:`~cable_comanip_env.tools.compare.torch_threads`).
        group: runs of one learner with different training seeds make one column (mean over the
            runs and Student-t interval, see :func:`~cable_comanip_env.tools.compare.group_contenders`).
        starts: ``"held-out"`` or ``"ood"`` (out-of-distribution starts of each variant's config).
        **overrides: config overrides (env keyword form) applied before each variant's.

    Raises:
        ValueError: an unknown variant, bad contenders or seeds; ConfigError (a ValueError) for a
            bad scenario or override, or a variant the scenario cannot take.
    """
    contenders = list(contenders)
    seed_list = [int(s) for s in seeds]
    _check_contenders(contenders)
    _check_seeds(seed_list)
    chosen = select_variants(variants)
    if group:
        group_contenders(contenders)  # two runs with one seed fail now, not after the first variant
    base = load_config(scenario, **overrides)
    planned: List[Tuple[Variant, Dict[str, Any], EnvConfig]] = []
    for variant in chosen:
        resolved = variant.overrides(base)
        try:
            planned.append((variant, resolved, load_config(base, **resolved)))
        except ValueError as error:
            raise type(error)(f"robustness variant {variant.name}: {error}") from None
    check_choice("starts", starts, START_SETS)
    result = RobustnessResult(str(scenario), dict(overrides), seed_list, starts=starts)
    for variant, resolved, config in planned:
        comparison = compare(contenders, config, seed_list, progress=progress, group=group,
                             torch_threads=torch_threads, starts=starts)
        comparison.scenario, comparison.overrides = str(scenario), {**overrides, **resolved}
        result.variants.append(VariantResult(variant, resolved, comparison))
    return result


# ---------------------------------------------------------------------------- presentation
_CELL = "successes/episodes, median final position error [m], median final attitude error [deg]"
_GROUP_CELL = ("for runs of one learner: the mean over the runs of each of the three [the 95 % Student-t interval of "
               "the successes over the runs]")


def _cells(comparison: Comparison) -> List[str]:
    """One cell per column (:attr:`RobustnessResult.columns`) of one variant's row."""
    return [*(_cell(c.summary()) for c in comparison.ungrouped), *(_group_cell(g) for g in comparison.groups)]


def _cell(s: Any) -> str:
    text = (f"{s.successes}/{s.episodes}  {fmt(s.median_final_position_error, '{:.4f}')}  "
            f"{fmt_deg(s.median_final_attitude_error)}")
    return text + (f"  ({s.terminated} ended early)" if s.terminated else "")


def _group_cell(group: ContenderGroup) -> str:
    statistics = group.statistics()
    episodes = group.members[0].summary().episodes
    rate = statistics["success_rate"]
    successes = f"{fmt(rate.mean * episodes, '{:.1f}')}/{episodes}"
    if rate.n > 1:
        successes += f" [{fmt(rate.low * episodes, '{:.1f}')}, {fmt(rate.high * episodes, '{:.1f}')}]"
    terminated = sum(m.summary().terminated for m in group.members)
    return (f"{successes}  {fmt(statistics['median_final_position_error'].mean, '{:.4f}')}  "
            f"{fmt_deg(statistics['median_final_attitude_error'].mean)}"
            + (f"  ({terminated} ended early)" if terminated else ""))


def _header(result: RobustnessResult, markdown: bool) -> str:
    seeds = result.seeds
    held = starts_text(seeds, result.starts)
    overrides = ", ".join(f"`{k}={v!r}`" if markdown else f"{k}={v!r}" for k, v in result.overrides.items())
    first = result.variants[0].comparison if result.variants else None
    tolerance = (f", success: position error < {first.position_tolerance:g} m and attitude error < "
                 f"{math.degrees(first.attitude_tolerance):g} deg, {first.time_limit:g} s episodes" if first else "")
    return ((("" if markdown else "== ") + f"robustness on {result.scenario} -- {len(seeds)} seeds "
             f"{seeds_text(seeds)} ({held}){tolerance}") + (f" -- overrides: {overrides}" if overrides else ""))


def format_robustness(result: RobustnessResult) -> str:
    """The header, one table (rows variants, columns contenders) and the variants' descriptions."""
    rows = [["variant", *result.columns]] + [[v.variant.name, *_cells(v.comparison)] for v in result.variants]
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "-" * len(lines[0]))
    described = [f"  {v.variant.name}: {v.variant.description}" for v in result.variants]
    legend = [f"cell: {_CELL}"] + ([f"      {_GROUP_CELL}"] if _grouped(result) else [])
    return "\n".join([_header(result, markdown=False), *legend, *lines, "variants:", *described])


def _grouped(result: RobustnessResult) -> bool:
    return bool(result.variants and result.variants[0].comparison.groups)


def format_robustness_markdown(result: RobustnessResult) -> str:
    """The same as Markdown: a caption, the table and a list of the variants."""
    def cells(row: Sequence[str]) -> str:
        return "| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |"

    columns = result.columns
    table = [cells(["variant", *columns]), "|" + "|".join([":---"] + ["---:"] * len(columns)) + "|"]
    table += [cells([f"`{v.variant.name}`", *_cells(v.comparison)]) for v in result.variants]
    described = [f"- `{v.variant.name}`: {v.variant.description}" for v in result.variants]
    legend = f"Each cell: {_CELL}" + (f"; {_GROUP_CELL}" if _grouped(result) else "") + "."
    return "\n".join([_header(result, markdown=True), "", legend, "", *table, "", *described])


def robustness_to_dict(result: RobustnessResult) -> Dict[str, Any]:
    """JSON-able: the settings, the contenders (with their flags), and per variant its resolved
    overrides, each contender's summary and the groups of runs across training seeds (angles in
    rad, non-finite numbers as null)."""
    first = result.variants[0].comparison if result.variants else None
    contenders = ([{k: v for k, v in c.to_dict(include_episodes=False).items() if k != "summary"}
                   for c in first.contenders] if first else [])
    return {
        "scenario": result.scenario,
        "overrides": jsonable(result.overrides),
        "seeds": list(result.seeds),
        "held_out": all_held_out(result.seeds),
        "starts": result.starts,
        "contenders": contenders,
        "variants": [{
            "name": v.variant.name, "description": v.variant.description, "overrides": jsonable(v.overrides),
            "internal_force": json_float(v.comparison.internal_force),
            "time_limit": json_float(v.comparison.time_limit),
            "results": {c.label: c.summary().to_dict() for c in v.comparison.contenders},
            "groups": [g.to_dict() for g in v.comparison.groups],
        } for v in result.variants],
    }
