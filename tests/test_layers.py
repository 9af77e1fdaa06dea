"""The package's layers: every import (lazy ones included) points down, and no module imports itself back.

Layers, lowest first (a module may import its own layer and the layers below):

=====  ===============================  =====================================================
rank   packages                         job
=====  ===============================  =====================================================
0      ``_version``                     the version string (a leaf)
1      ``core``                         parameters, config, frames, statics, energy (NumPy only)
2      ``sim``                          the MuJoCo scene, robot models, named physics read-outs
3      ``task``                         observations, rewards, termination, references, sensors
4      ``baselines``                    the admittance controller, eq. (3), on observations
5      ``envs``                         the parallel env, the Gymnasium views, reward wrappers
6      ``analysis``                     rollouts and metrics (one implementation)
7      ``learning``                     SB3 training and trained policies
8      ``tools``                        evaluate, compare, bench, the CLI
9      the facade                       ``cable_comanip_env/__init__.py`` and public aliases
=====  ===============================  =====================================================

The parallel env itself (``envs.parallel``) never imports ``baselines``: only the single-learner
views do, for their scripted partner.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path
from typing import Dict, Set

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "cable_comanip_env"
RANKS = {"_version": 0, "core": 1, "sim": 2, "task": 3, "baselines": 4, "envs": 5, "analysis": 6, "learning": 7,
         "tools": 8}
FACADE_RANK = 9
FACADE_MODULES = {PACKAGE, f"{PACKAGE}.reward_wrappers", f"{PACKAGE}.benchmarl"}


def _modules() -> Dict[str, Path]:
    """Every module by name: the Python files, and the C extensions (``name.c``, compiled into the
    module ``name``; they import no project module, so they are leaves of their package's layer)."""
    found = {}
    for base in (ROOT / PACKAGE, ROOT / "baselines"):
        for path in sorted(base.rglob("*.py")) + sorted(base.rglob("*.c")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


MODULES = _modules()


def rank(module: str) -> int:
    if module in FACADE_MODULES:
        return FACADE_RANK
    parts = module.split(".")
    if parts[0] == "baselines":
        return RANKS["baselines"]
    assert parts[0] == PACKAGE, module
    if len(parts) == 1 or parts[1] not in RANKS:
        raise AssertionError(f"module {module} belongs to no layer; add it to a layer package or the facade")
    return RANKS[parts[1]]


def _resolve(module: str, path: Path, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    base = package[:len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str) -> Set[str]:
    """Every project module that `module` imports, at any depth of its code (lazy imports included)."""
    path = MODULES[module]
    found: Set[str] = set()
    if path.suffix == ".c":
        return found
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, path, node)
            targets = [target] + [f"{target}.{alias.name}" for alias in node.names]
        for target in targets:
            # the longest project module the name refers to
            parts = target.split(".")
            for end in range(len(parts), 0, -1):
                candidate = ".".join(parts[:end])
                if candidate in MODULES:
                    if candidate != module:
                        found.add(candidate)
                    break
    return found


@functools.cache
def graph() -> Dict[str, Set[str]]:
    """Every module's project imports (parsed on first use, not at collection: each xdist worker collects)."""
    return {module: imports_of(module) for module in MODULES}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    upward = sorted(target for target in graph()[module] if rank(target) > rank(module))
    assert not upward, f"{module} (layer {rank(module)}) imports upward: {upward}"


def test_every_module_has_a_layer():
    for module in MODULES:
        rank(module)


def test_no_import_cycles():
    """Module-level: no module reaches itself through imports (a package's __init__ counts as a module)."""
    state: Dict[str, int] = {}
    stack: list = []

    def visit(module: str) -> None:
        state[module] = 1
        stack.append(module)
        for target in sorted(graph()[module]):
            if state.get(target) == 1:
                cycle = stack[stack.index(target):] + [target]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[module] = 2

    for module in sorted(MODULES):
        if module not in state:
            visit(module)


def test_the_parallel_env_never_imports_baselines():
    seen: Set[str] = set()
    frontier = [f"{PACKAGE}.envs.parallel"]
    while frontier:
        module = frontier.pop()
        if module in seen:
            continue
        seen.add(module)
        frontier.extend(graph()[module])
    assert not [m for m in seen if m.startswith("baselines")], sorted(m for m in seen if m.startswith("baselines"))


def test_the_layer_check_catches_an_upward_import(tmp_path):
    """The checker itself: an import from core into envs is reported."""
    module = f"{PACKAGE}.core.params"
    source = "from cable_comanip_env.envs.parallel import CableComanipEnv\n"
    path = tmp_path / "params.py"
    path.write_text(source)
    original = MODULES[module]
    MODULES[module] = path
    try:
        targets = imports_of(module)
    finally:
        MODULES[module] = original
    assert f"{PACKAGE}.envs.parallel" in targets
    assert rank(f"{PACKAGE}.envs.parallel") > rank(module)
