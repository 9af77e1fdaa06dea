"""Scenarios: YAML serialisation of :class:`~cable_comanip_env.core.params.EnvConfig`, strictly checked.

A scenario YAML holds any subset of the config tree; what it leaves out keeps the defaults
(Table I). Unknown or misspelt keys are errors that name the full key path. Per-agent sections
(``cables``, ``robots``, ``gains``, ``controller.cables``, ``controller.robots``) are keyed by
agent name (:attr:`EnvConfig.agents`) or given as a list in agent order. ``num_robots`` sets the
team; changing it (or ``load.shape``) from the base scenario starts the per-agent sections, the
anchors and an unset inertia from their defaults for the new team or shape.

Files are read with PyYAML's safe loader only, and bounded while they are composed, before any
Python object is built: at most :data:`MAX_YAML_BYTES` bytes, :data:`MAX_YAML_DEPTH` levels of
nesting, :data:`MAX_YAML_NODES` nodes (counting what aliases expand to) and
:data:`MAX_YAML_SCALAR_CHARS` characters per scalar. A key written twice in one mapping is an
error naming the key and its line (PyYAML alone keeps the last silently); a merge key
(``<<: *default``) may still be overridden. Scenario files may not use anchors or
aliases (``&``, ``*``) at all: they need none, and refusing them stops "billion laughs" bombs at
the first anchor. :func:`read_yaml` is the one reader of every YAML file the package reads
(scenarios, hyperparameter files, a run's ``train.yaml`` and ``config.yaml``, ``team.yaml``;
:func:`parse_yaml` the ``--set`` values), and :func:`read_json` of every JSON file (a run's
``metadata.json`` and ``normalization.json``): at most :data:`MAX_JSON_BYTES` bytes,
:data:`MAX_JSON_DEPTH` levels, no duplicate keys. Numbers written like ``1e-3`` (a string to
PyYAML) are accepted as numbers (see :mod:`cable_comanip_env.core.validation`).

Overrides (keyword arguments of :func:`cable_comanip_env.parallel_env`) use one of three forms:

* a field name that is unique in the tree: ``internal_force=0.5``, ``time_limit=10.0``;
* a double-underscore path: ``cables__slave__stiffness=25.0``, ``task__initial_state__yaw_range=0``;
* a section with a mapping: ``load={"mass": 1.2}``, ``gains={"master": {"stiffness": 10.0}}``.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import difflib
import json
import os
import re
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple, Union

import numpy as np
import yaml

from cable_comanip_env.core.scenario_sections import (
    ControllerCable,
    ControllerLoad,
    ControllerModel,
    ControllerRobot,
    DisturbanceParams,
    RandomizationParams,
    check_num_robots,
)
from cable_comanip_env.core.params import (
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
    agent_names,
    default_load_inertia,
    default_per_agent,
)
from cable_comanip_env.core.validation import quote, shorten

DEFAULT_SCENARIO = "paper_regulation"
_PER_AGENT_SECTIONS = {"cables": CableParams, "robots": RobotParams, "gains": AdmittanceGains}

#: Largest YAML file read [bytes] (the shipped scenarios are about 2 kB).
MAX_YAML_BYTES = 1 << 20
#: Deepest nesting of YAML collections, the top-level mapping included (a scenario needs 4).
MAX_YAML_DEPTH = 32
#: Most YAML nodes (scalars and collections), counting each alias as what it expands to.
MAX_YAML_NODES = 10_000
#: Longest YAML scalar [characters].
MAX_YAML_SCALAR_CHARS = 1_000
#: Largest JSON file read [bytes] (a run's metadata.json is about 6 kB).
MAX_JSON_BYTES = 16 << 20
#: Deepest nesting of JSON arrays and objects, the top level included (the package's files need 4).
MAX_JSON_DEPTH = 64
#: A scenario name: letters, digits, ``_`` and ``-``, at most 64 characters.
SCENARIO_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")
#: Longest path to a scenario file [characters].
MAX_PATH_CHARS = 4096
#: Longest key quoted with a close-match hint (difflib is quadratic in the length).
_MAX_HINT_KEY = 100


def _plain(value: Any) -> Any:
    """Dataclass values as YAML-friendly builtins."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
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
            tree[f.name] = {agent: _plain(item) for agent, item in zip(config.agents, value)}
        elif f.name == "controller":
            tree[f.name] = {"load": _plain(value.load),
                            **{name: {agent: _plain(item) for agent, item in zip(config.agents, getattr(value, name))}
                               for name in ("cables", "robots")}}
        else:
            tree[f.name] = _plain(value)
    return tree


def config_to_yaml(config: EnvConfig) -> str:
    """The config as YAML text that :func:`load_config` reads back to an equal config."""
    return yaml.safe_dump(config_to_dict(config), sort_keys=False)


def _hint(key: Any, known: Iterable[str]) -> Optional[str]:
    """The closest known name to `key`, if any (not computed for absurdly long keys)."""
    text = str(key) if isinstance(key, (str, int, float)) else ""
    if not text or len(text) > _MAX_HINT_KEY:
        return None
    matches = difflib.get_close_matches(text, list(known), n=1)
    return matches[0] if matches else None


def _merge(base: Dict[str, Any], update: Mapping[str, Any], path: str) -> Dict[str, Any]:
    """Deep-merge `update` into a copy of `base`, refusing keys that `base` does not have."""
    if not isinstance(update, Mapping):
        raise ConfigError(f"{path or 'the config'} must be a mapping, got {type(update).__name__}: {quote(update)}")
    merged = dict(base)
    for key, value in update.items():
        if not isinstance(key, str) or key not in base:
            full = f"{path}.{key}" if path else f"{key}"
            hint = _hint(key, base)
            raise ConfigError(f"unknown config key {quote(full)}" + (f"; did you mean {hint!r}?" if hint else
                              f"; expected one of {sorted(base)}"))
        full = f"{path}.{key}" if path else key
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
    except (TypeError, OverflowError) as error:  # a field given the wrong kind of value
        raise ConfigError(f"{path}: {shorten(str(error), 200)}") from None


def _team_of(tree: Mapping[str, Any], base: EnvConfig) -> Tuple[int, str]:
    """The team size and the load shape the tree asks for (the base's where it says nothing)."""
    count = check_num_robots(tree.get("num_robots", base.num_robots) if isinstance(tree, Mapping) else base.num_robots)
    load = tree.get("load") if isinstance(tree, Mapping) else None
    shape = load.get("shape", base.load.shape) if isinstance(load, Mapping) else base.load.shape
    return count, shape


def _base_tree(base: EnvConfig, count: int, shape: Any) -> Dict[str, Any]:
    """`base` as a tree to merge into, with what depends on the team and the shape started afresh
    when the tree changes them (the per-agent sections, the anchors, an inertia left at its
    shape's default)."""
    tree = config_to_dict(base)
    load = base.load
    if load.inertia == default_load_inertia(load.shape, load.mass, load.anchor_offset, load.radius):
        tree["load"]["inertia"] = None  # unset: the merged shape's default
    if shape != load.shape:
        tree["load"]["anchors"] = None
    if count != base.num_robots:
        agents = agent_names(count)
        for name in _PER_AGENT_SECTIONS:
            tree[name] = {agent: _plain(item) for agent, item in zip(agents, default_per_agent(name, count))}
        for name, kind in (("cables", ControllerCable), ("robots", ControllerRobot)):
            tree["controller"][name] = {agent: _plain(kind()) for agent in agents}
        tree["load"]["anchors"] = None
        tree["controller"]["load"]["anchors"] = None
    return tree


def _lists_by_agent(tree: Mapping[str, Any], agents: Tuple[str, ...]) -> Mapping[str, Any]:
    """The tree with each per-agent section given as a list (agent order) turned into a mapping."""
    if not isinstance(tree, Mapping):
        return tree

    def by_agent(path: str, value: Any) -> Any:
        if not isinstance(value, list):
            return value
        if len(value) != len(agents):
            raise ConfigError(f"{path} lists {len(value)} entries; the team {list(agents)} needs one per agent "
                              f"({len(agents)}), or a mapping by agent name")
        return dict(zip(agents, value))

    out = dict(tree)
    for name in _PER_AGENT_SECTIONS:
        if name in out:
            out[name] = by_agent(name, out[name])
    controller = out.get("controller")
    if isinstance(controller, Mapping):
        out["controller"] = {key: by_agent(f"controller.{key}", value) if key in ("cables", "robots") else value
                             for key, value in controller.items()}
    return out


def config_from_dict(tree: Mapping[str, Any], base: EnvConfig | None = None) -> EnvConfig:
    """Build a validated config from a (partial) tree; missing keys keep `base` (default: Table I)."""
    base = base or EnvConfig()
    count, shape = _team_of(tree, base)
    agents = agent_names(count)
    full = _merge(_base_tree(base, count, shape), _lists_by_agent(tree, agents), "")
    per_agent = {
        name: tuple(_build(f"{name}.{agent}", cls, full[name][agent]) for agent in agents)
        for name, cls in _PER_AGENT_SECTIONS.items()
    }
    task_values = dict(full["task"])
    initial_state = _build("task.initial_state", InitialStateParams, task_values.pop("initial_state"))
    noise = _build("task.observation_noise", ObservationNoise, task_values.pop("observation_noise"))
    task = _build("task", TaskParams, task_values, initial_state=initial_state, observation_noise=noise)
    load = _build("load", LoadParams, full["load"])
    reward = _build("reward", RewardWeights, full["reward"])
    belief = full["controller"]
    controller = _build("controller", ControllerModel, {}, load=_build("controller.load", ControllerLoad,
                                                                          belief["load"]),
                        cables=tuple(_build(f"controller.cables.{a}", ControllerCable, belief["cables"][a])
                                     for a in agents),
                        robots=tuple(_build(f"controller.robots.{a}", ControllerRobot, belief["robots"][a])
                                     for a in agents))
    disturbances = _build("disturbances", DisturbanceParams, full["disturbances"])
    randomization = _build("randomization", RandomizationParams, full["randomization"])
    try:  # the checks across sections (master stiffness, the cables' stable step)
        return EnvConfig(num_robots=count, load=load, task=task, reward=reward, robot_model=full["robot_model"],
                         controller=controller,
                         disturbances=disturbances, randomization=randomization, **per_agent)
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
                raise ConfigError(f"override {quote('__'.join(path))} conflicts with another override")
        if isinstance(value, Mapping) and isinstance(node.get(path[-1]), dict):
            node[path[-1]] = _merge_overrides(node[path[-1]], value, "__".join(path))
        else:
            node[path[-1]] = value

    if not isinstance(overrides, Mapping):
        raise ConfigError(f"overrides must be a mapping of names to values, got {type(overrides).__name__}")
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise ConfigError(f"override names must be strings, got {quote(key)}")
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
            hint = _hint(key, list(by_leaf) + list(defaults))
            raise ConfigError(f"unknown override {quote(key)}" + (f"; did you mean {hint!r}?" if hint else ""))
    return tree


def _merge_overrides(a: Dict[str, Any], b: Mapping[str, Any], path: str, depth: int = 1) -> Dict[str, Any]:
    """Deep-merge two overrides of the same section (keys are checked later, by :func:`_merge`)."""
    if depth > MAX_YAML_DEPTH:
        raise ConfigError(f"override {quote(path)} is nested more than {MAX_YAML_DEPTH} levels deep")
    out = dict(a)
    for key, value in b.items():
        nested = isinstance(out.get(key), dict) and isinstance(value, Mapping)
        out[key] = _merge_overrides(out[key], value, f"{path}__{key}", depth + 1) if nested else value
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


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError) as error:  # a name too long, a NUL byte, ...
        raise ConfigError(f"scenario file {quote(str(path))} cannot be used: {_reason(error)}") from None


def _reason(error: Exception) -> str:
    return shorten(error.strerror if isinstance(error, OSError) and error.strerror else str(error), 120)


def scenario_path(scenario: Union[str, os.PathLike]) -> Path:
    """Resolve a scenario name (shipped YAML) or a path to a YAML file.

    A name is letters, digits, ``_`` and ``-`` (at most 64); anything with a ``.yaml``/``.yml``
    suffix or a directory part is a path (at most :data:`MAX_PATH_CHARS` characters).

    Raises:
        ConfigError: not a str or path, a bad name, an unknown scenario, a missing file, a directory.
    """
    if not isinstance(scenario, (str, os.PathLike)):
        raise ConfigError(f"scenario must be a name, a path, an EnvConfig or None, got {type(scenario).__name__}: "
                          f"{quote(scenario)}")
    text = os.fspath(scenario)
    if not isinstance(text, str):
        raise ConfigError(f"scenario path {quote(text)} must be text, not bytes")
    if len(text) > MAX_PATH_CHARS:
        raise ConfigError(f"scenario {quote(text)} is too long ({len(text)} characters, at most {MAX_PATH_CHARS})")
    candidate = Path(text)
    if candidate.suffix in (".yaml", ".yml") or candidate.parent != Path(".") or text.endswith(("/", os.sep)):
        if _is_file(candidate):
            return candidate
        if candidate.is_dir():
            raise ConfigError(f"scenario file {quote(text)} is a directory, not a YAML file")
        raise ConfigError(f"scenario file {quote(text)} does not exist")
    if not SCENARIO_NAME.fullmatch(text):
        raise ConfigError(f"scenario name {quote(text)} must be 1 to 64 letters, digits, '_' or '-' "
                          "(or give a path to a .yaml file)")
    for directory in scenario_directories():
        path = directory / f"{text}.yaml"
        if _is_file(path):
            return path
    raise ConfigError(f"unknown scenario {text!r}; available: {available_scenarios()} "
                      "(or give a path to a .yaml file)")


class _Refused(ConfigError):
    """A YAML document refused while it is composed (before any Python object is built)."""


class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader with bounds checked node by node during composition.

    Every composed node records how many nodes it expands to and how deep it is, counting an
    alias as the node it refers to, so an alias bomb is refused after composing a few nodes and
    the constructor never sees more than :data:`MAX_YAML_NODES` nodes or
    :data:`MAX_YAML_DEPTH` levels.
    """

    def __init__(self, stream: str, allow_aliases: bool):
        super().__init__(stream)
        self.allow_aliases = allow_aliases
        self.open_depth = 0  # collections open around the current node (the root counts)
        self.composed = 0  # nodes composed (aliases not included)
        self.extent: Dict[yaml.Node, Tuple[int, int]] = {}  # node -> (expanded nodes, expanded depth)

    def refuse(self, event: yaml.Event, message: str) -> None:
        mark = event.start_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "somewhere"
        raise _Refused(f"{message} ({where})")

    def compose_node(self, parent: Optional[yaml.Node], index: Any) -> yaml.Node:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            if not self.allow_aliases:
                self.refuse(event, "YAML anchors and aliases (& and *) are not allowed in scenario files")
            if isinstance(event, yaml.AliasEvent):
                node = super().compose_node(parent, index)
                if node not in self.extent:
                    self.refuse(event, f"alias *{quote(event.anchor)} refers to a node that contains it")
                return node
        self.composed += 1
        if self.composed > MAX_YAML_NODES:
            self.refuse(event, f"more than {MAX_YAML_NODES} YAML nodes")
        if isinstance(event, yaml.ScalarEvent) and len(event.value) > MAX_YAML_SCALAR_CHARS:
            self.refuse(event, f"a scalar of {len(event.value)} characters (at most {MAX_YAML_SCALAR_CHARS}): "
                               f"{quote(event.value)}")
        collection = not isinstance(event, yaml.ScalarEvent)
        if collection and self.open_depth >= MAX_YAML_DEPTH:
            self.refuse(event, f"YAML nested more than {MAX_YAML_DEPTH} levels deep")
        self.open_depth += collection
        try:
            node = super().compose_node(parent, index)
        finally:
            self.open_depth -= collection
        self.extent[node] = self._extent(node, event)
        return node

    def compose_mapping_node(self, anchor: Any) -> yaml.MappingNode:
        """A mapping node; a key written twice in it is refused (a merge key ``<<`` may be
        overridden: only the keys written in this mapping itself are compared)."""
        node = super().compose_mapping_node(anchor)
        seen = set()
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node)  # a scalar: what the mapping's dict would be keyed by
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # unhashable: the constructor refuses it with its own error
                continue
            if duplicate:
                mark = key_node.start_mark
                raise _Refused(f"duplicate key {quote(key)} (line {mark.line + 1}, column {mark.column + 1})")
        return node

    def _extent(self, node: yaml.Node, event: yaml.Event) -> Tuple[int, int]:
        if isinstance(node, yaml.ScalarNode):
            return 1, 0
        if isinstance(node, yaml.MappingNode):
            children = [child for pair in node.value for child in pair]
        else:
            children = list(node.value)
        size, depth = 1, 1  # a collection is one level more than its deepest child (a scalar is 0)
        for child in children:
            child_size, child_depth = self.extent[child]
            size += child_size
            depth = max(depth, child_depth + 1)
        if size > MAX_YAML_NODES:
            self.refuse(event, f"this YAML expands to more than {MAX_YAML_NODES} nodes")
        if depth > MAX_YAML_DEPTH:
            self.refuse(event, f"this YAML expands to more than {MAX_YAML_DEPTH} levels of nesting")
        return size, depth


def _read_text(path: Union[str, os.PathLike], max_bytes: int, encoding: str) -> Tuple[str, str]:
    """``(label, text)`` of a file read as text, at most `max_bytes`: the one bounded reader of the
    package's data files (``label``: the path, quoted short, for messages).

    Raises:
        ConfigError: the file cannot be read, is larger than `max_bytes` or is not UTF-8.
    """
    label = quote(os.fspath(path), 200)
    try:
        with open(path, "rb") as file:
            data = file.read(max_bytes + 1)
    except (OSError, ValueError) as error:
        raise ConfigError(f"cannot read {label}: {_reason(error)}") from None
    if len(data) > max_bytes:
        raise ConfigError(f"{label} is larger than {max_bytes} bytes")
    try:
        return label, data.decode(encoding)
    except UnicodeDecodeError as error:
        raise ConfigError(f"{label} is not UTF-8 text (byte {error.start})") from None


def read_yaml(path: Union[str, os.PathLike], *, allow_aliases: bool = True) -> Dict[str, Any]:
    """Read a YAML mapping with PyYAML's safe loader, bounded; an empty file is an empty mapping.

    Args:
        path: the file (UTF-8).
        allow_aliases: whether anchors and aliases may be used (the hyperparameter files use
            them for their ``default`` entry; scenario files, read by :func:`load_config`, may
            not). Their expansion is bounded either way.

    Raises:
        ConfigError: the file cannot be read, is larger than :data:`MAX_YAML_BYTES`, is not
            UTF-8 or valid YAML, breaks a bound (see the module docstring), or does not hold a
            mapping.
    """
    label, text = _read_text(path, MAX_YAML_BYTES, "utf-8-sig")
    tree = parse_yaml(text, label, allow_aliases=allow_aliases)
    if tree is None:
        return {}
    if not isinstance(tree, dict):
        raise ConfigError(f"{label} must hold a YAML mapping at the top level, got {type(tree).__name__}")
    return tree


def parse_yaml(text: str, label: str, *, allow_aliases: bool = True) -> Any:
    """The YAML document `text` (any node, not only a mapping) read as :func:`read_yaml` reads a
    file: safe loader, bounded, duplicate keys refused.

    Args:
        text: the YAML text.
        label: what to name it by in errors (a file, ``--set KEY``).
        allow_aliases: as for :func:`read_yaml`.

    Raises:
        ConfigError: invalid YAML, a bound broken, a duplicate key; the message starts with `label`.
    """
    try:
        tree = _parse(text, allow_aliases) if len(text) <= _CACHED_TEXT else _parse.__wrapped__(text, allow_aliases)
    except _Refused as error:
        raise ConfigError(f"{label}: {error}") from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{label} is not valid YAML: {shorten(' '.join(str(error).split()))}") from None
    except RecursionError:  # not reached within the depth bound; kept so no RecursionError escapes
        raise ConfigError(f"{label}: YAML nested too deeply") from None
    return copy.deepcopy(tree)  # the cache's copy stays as parsed


def _json_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in the JSON text `text` (brackets inside strings
    not counted), found without parsing: linear, no recursion."""
    outside = _JSON_STRING.sub("", text)
    steps = np.zeros(len(outside), dtype=np.int8)
    codes = np.frombuffer(outside.encode("utf-32-le"), dtype=np.uint32) if outside else np.zeros(0, np.uint32)
    steps[(codes == ord("[")) | (codes == ord("{"))] = 1
    steps[(codes == ord("]")) | (codes == ord("}"))] = -1
    return int(np.cumsum(steps, dtype=np.int64).max(initial=0))


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _unique_keys(pairs: List[Tuple[str, Any]]) -> Dict[str, Any]:
    keys = [key for key, _ in pairs]
    if len(set(keys)) != len(keys):
        duplicate = next(key for i, key in enumerate(keys) if key in keys[:i])
        raise _Refused(f"duplicate key {quote(duplicate)}")
    return dict(pairs)


def read_json(path: Union[str, os.PathLike], *, max_bytes: int = MAX_JSON_BYTES,
              max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Read a JSON file strictly and bounded: the one reader of the package's JSON files.

    The size and the nesting depth are checked on the text before it is parsed, so a file nested
    100,000 deep is refused without recursing (Python's parser would raise RecursionError).

    ``NaN`` and ``Infinity`` are read as floats, for the field checks to refuse by name.

    Raises:
        ConfigError: the file cannot be read, is larger than `max_bytes`, is not UTF-8, is nested
            more than `max_depth` levels, is not valid JSON or holds a duplicate key; the message
            names the file.
    """
    label, text = _read_text(path, max_bytes, "utf-8")
    if _json_depth(text) > max_depth:
        raise ConfigError(f"{label}: JSON nested more than {max_depth} levels deep")
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except _Refused as error:
        raise ConfigError(f"{label}: {error}") from None
    except json.JSONDecodeError as error:
        raise ConfigError(f"{label} is not valid JSON: {error.msg} (line {error.lineno}, column {error.colno})") \
            from None
    except (RecursionError, ValueError) as error:  # a 5000-digit integer; RecursionError: not within the bound
        raise ConfigError(f"{label} is not valid JSON: {shorten(str(error), 120)}") from None


#: Texts up to this many characters are parsed once (every env built from a scenario re-reads
#: its file; parsing is most of the cost of building a config).
_CACHED_TEXT = 64 * 1024


@functools.lru_cache(maxsize=32)
def _parse(text: str, allow_aliases: bool) -> Any:
    """The YAML document of `text`, bounded (exceptions propagate and are not cached)."""
    loader = _BoundedLoader(text, allow_aliases)  # its reader refuses unprintable characters already
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def load_config(scenario: Union[str, os.PathLike, EnvConfig, None] = DEFAULT_SCENARIO, **overrides: Any) -> EnvConfig:
    """The config of a scenario with keyword overrides applied.

    Args:
        scenario: a shipped scenario name (see :func:`available_scenarios`), a path to a YAML
            file, an :class:`EnvConfig`, or None for the defaults (Table I).
        **overrides: see the module docstring.

    Raises:
        ConfigError: unknown scenario, unknown or ambiguous key, invalid value, a refused file.
    """
    if isinstance(scenario, EnvConfig):
        base = scenario
    elif scenario is None:
        base = EnvConfig()
    else:
        path = scenario_path(scenario)
        tree = read_yaml(path, allow_aliases=False)  # its errors name the file already
        try:
            base = config_from_dict(tree)
        except ConfigError as error:
            raise ConfigError(f"{quote(str(path), 200)}: {error}") from None
    if not overrides:
        return base
    return config_from_dict(overrides_to_tree(overrides), base=base)
