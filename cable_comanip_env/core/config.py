"""Scenarios: YAML serialisation of :class:`~cable_comanip_env.core.params.EnvConfig`, strictly checked.

A scenario YAML holds any subset of the config tree; what it leaves out keeps the defaults
(Table I). Unknown or misspelt keys are errors that name the full key path. Files are read with
``yaml.safe_load`` only.

Overrides (keyword arguments of :func:`cable_comanip_env.parallel_env`) use one of three forms:

* a field name that is unique in the tree: ``internal_force=0.5``, ``time_limit=10.0``;
* a double-underscore path: ``cables__slave__stiffness=25.0``, ``task__initial_state__yaw_range=0``;
* a section with a mapping: ``load={"mass": 1.2}``, ``gains={"master": {"stiffness": 10.0}}``.
"""

from __future__ import annotations

import dataclasses
import difflib
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Tuple, Union

import yaml

from cable_comanip_env.core.params import (
    AGENTS,
    AdmittanceGains,
    CableParams,
    ConfigError,
    EnvConfig,
    InitialStateParams,
    LoadParams,
    ObservationNoise,
    RewardWeights,
    RobotParams,
    TaskParams,
)

DEFAULT_SCENARIO = "paper_regulation"
_PER_AGENT_SECTIONS = {"cables": CableParams, "robots": RobotParams, "gains": AdmittanceGains}


def _plain(value: Any) -> Any:
    """Dataclass values as YAML-friendly builtins."""
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def config_to_dict(config: EnvConfig) -> Dict[str, Any]:
    """The config as a nested dict of builtins (per-agent sections keyed by agent name)."""
    tree: Dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if f.name in _PER_AGENT_SECTIONS:
            tree[f.name] = {agent: _plain(item) for agent, item in zip(AGENTS, value)}
        else:
            tree[f.name] = _plain(value)
    return tree


def config_to_yaml(config: EnvConfig) -> str:
    """The config as YAML text that :func:`load_config` reads back to an equal config."""
    return yaml.safe_dump(config_to_dict(config), sort_keys=False)


def _merge(base: Dict[str, Any], update: Mapping[str, Any], path: str) -> Dict[str, Any]:
    """Deep-merge `update` into a copy of `base`, refusing keys that `base` does not have."""
    if not isinstance(update, Mapping):
        raise ConfigError(f"{path or 'the config'} must be a mapping, got {type(update).__name__}: {update!r}")
    merged = dict(base)
    for key, value in update.items():
        full = f"{path}.{key}" if path else str(key)
        if key not in base:
            hint = difflib.get_close_matches(str(key), [str(k) for k in base], n=1)
            raise ConfigError(f"unknown config key {full!r}" + (f"; did you mean {hint[0]!r}?" if hint else
                              f"; expected one of {sorted(base)}"))
        if isinstance(base[key], dict):
            merged[key] = _merge(base[key], value, full)
        else:
            merged[key] = value
    return merged


def _build(path: str, cls, values: Dict[str, Any], **nested):
    try:
        return cls(**{**values, **nested})
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
    except TypeError as error:  # a field given the wrong kind of value
        raise ConfigError(f"{path}: {error}") from None


def config_from_dict(tree: Mapping[str, Any], base: EnvConfig | None = None) -> EnvConfig:
    """Build a validated config from a (partial) tree; missing keys keep `base` (default: Table I)."""
    full = _merge(config_to_dict(base or EnvConfig()), tree, "")
    per_agent = {
        name: tuple(_build(f"{name}.{agent}", cls, full[name][agent]) for agent in AGENTS)
        for name, cls in _PER_AGENT_SECTIONS.items()
    }
    task_values = dict(full["task"])
    initial_state = _build("task.initial_state", InitialStateParams, task_values.pop("initial_state"))
    noise = _build("task.observation_noise", ObservationNoise, task_values.pop("observation_noise"))
    task = _build("task", TaskParams, task_values, initial_state=initial_state, observation_noise=noise)
    try:
        return EnvConfig(
            load=_build("load", LoadParams, full["load"]),
            task=task,
            reward=_build("reward", RewardWeights, full["reward"]),
            **per_agent,
        )
    except ConfigError as error:
        raise ConfigError(f"config: {error}") from None


def _leaf_paths(tree: Mapping[str, Any], prefix: Tuple[str, ...] = ()) -> Iterable[Tuple[str, ...]]:
    for key, value in tree.items():
        if isinstance(value, dict):
            yield from _leaf_paths(value, prefix + (key,))
        else:
            yield prefix + (key,)


def overrides_to_tree(overrides: Mapping[str, Any]) -> Dict[str, Any]:
    """Turn keyword overrides (see the module docstring) into a partial config tree."""
    defaults = config_to_dict(EnvConfig())
    by_leaf: Dict[str, List[Tuple[str, ...]]] = {}
    for path in _leaf_paths(defaults):
        by_leaf.setdefault(path[-1], []).append(path)
    tree: Dict[str, Any] = {}

    def put(path: Tuple[str, ...], value: Any) -> None:
        node = tree
        for key in path[:-1]:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {'.'.join(path)} conflicts with another override")
        if isinstance(value, Mapping) and isinstance(node.get(path[-1]), dict):
            node[path[-1]] = _merge_overrides(node[path[-1]], value)
        else:
            node[path[-1]] = value

    for key, value in overrides.items():
        if "__" in key:
            put(tuple(key.split("__")), value)
        elif key in defaults:
            put((key,), value)
        elif key in by_leaf:
            paths = by_leaf[key]
            if len(paths) > 1:
                options = ", ".join("__".join(p) for p in paths)
                raise ConfigError(f"override {key!r} is ambiguous; use one of: {options}")
            put(paths[0], value)
        else:
            hint = difflib.get_close_matches(key, list(by_leaf) + list(defaults), n=1)
            raise ConfigError(f"unknown override {key!r}" + (f"; did you mean {hint[0]!r}?" if hint else ""))
    return tree


def _merge_overrides(a: Dict[str, Any], b: Mapping[str, Any]) -> Dict[str, Any]:
    out = dict(a)
    for key, value in b.items():
        nested = isinstance(out.get(key), dict) and isinstance(value, Mapping)
        out[key] = _merge_overrides(out[key], value) if nested else value
    return out


def scenario_directories() -> List[Path]:
    """Where scenario YAMLs are looked up: the installed package's copy, then the source tree's."""
    directories = []
    packaged = resources.files("cable_comanip_env") / "configs"
    if packaged.is_dir():
        directories.append(Path(str(packaged)))
    source_tree = Path(__file__).resolve().parents[2] / "configs"
    if source_tree.is_dir():
        directories.append(source_tree)
    return directories


def available_scenarios() -> List[str]:
    """Names of the scenarios shipped with the package."""
    names = {p.stem for d in scenario_directories() for p in d.glob("*.yaml")}
    return sorted(names)


def scenario_path(scenario: Union[str, Path]) -> Path:
    """Resolve a scenario name (shipped YAML) or a path to a YAML file."""
    candidate = Path(scenario)
    if candidate.suffix in (".yaml", ".yml") or candidate.parent != Path("."):
        if candidate.is_file():
            return candidate
        raise ConfigError(f"scenario file {str(candidate)!r} does not exist")
    for directory in scenario_directories():
        path = directory / f"{scenario}.yaml"
        if path.is_file():
            return path
    raise ConfigError(f"unknown scenario {str(scenario)!r}; available: {available_scenarios()} "
                      "(or give a path to a .yaml file)")


def read_yaml(path: Union[str, Path]) -> Dict[str, Any]:
    """Read a YAML mapping with ``yaml.safe_load``; an empty file is an empty mapping."""
    text = Path(path).read_text()
    try:
        tree = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"{path} is not valid YAML: {error}") from None
    if tree is None:
        return {}
    if not isinstance(tree, dict):
        raise ConfigError(f"{path} must hold a YAML mapping at the top level, got {type(tree).__name__}")
    return tree


def load_config(scenario: Union[str, Path, EnvConfig, None] = DEFAULT_SCENARIO, **overrides: Any) -> EnvConfig:
    """The config of a scenario with keyword overrides applied.

    Args:
        scenario: a shipped scenario name (see :func:`available_scenarios`), a path to a YAML
            file, an :class:`EnvConfig`, or None for the defaults (Table I).
        **overrides: see the module docstring.

    Raises:
        ConfigError: unknown scenario, unknown or ambiguous key, invalid value.
    """
    if isinstance(scenario, EnvConfig):
        base = scenario
    elif scenario is None:
        base = EnvConfig()
    else:
        path = scenario_path(scenario)
        try:
            base = config_from_dict(read_yaml(path))
        except ConfigError as error:
            raise ConfigError(f"{path}: {error}") from None
    if not overrides:
        return base
    return config_from_dict(overrides_to_tree(overrides), base=base)
