"""The README and the docs/ pages: generated tables, runnable examples, links, self-containment.

The env card is written once, as the class docstring of
:class:`~cable_comanip_env.envs.parallel.CableComanipEnv`; the README and docs/ carry no hand-kept
copy of its tables. A generated table sits between two marker lines::

    <!-- generated: observation_table -->
    | index | master | ...
    <!-- end generated -->

and must equal what the code generates today (:data:`GENERATORS`). After changing a layout, a
reward term or a default weight, rewrite every marked table with::

    python tests/test_docs.py --write
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Tuple

import pytest

import cable_comanip_env
from cable_comanip_env.task.observations import observation_table, state_table
from cable_comanip_env.task.rewards import reward_table

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"

#: The pages the README sends a newcomer to (docs/run_format.md is the learning engineer's page).
DOC_PAGES = ("model.md", "learning.md", "results.md", "benchmarks.md", "architecture.md", "testing.md",
             "run_format.md")

#: The two set-up commands; .ci/run greps the README for exactly these strings.
SETUP_COMMANDS = ('pip install ".[eval]" && cable-comanip evaluate', 'pip install -e ".[test]" && python -m pytest')

#: Generator name (as written in the marker) -> the Markdown table the code generates.
GENERATORS: Dict[str, Callable[[], str]] = {
    "observation_table": lambda: observation_table(cable_comanip_env.load_config()),
    "state_table": state_table,
    "reward_table": lambda: reward_table(cable_comanip_env.load_config().reward),
}

# The table may not contain another marker, so an unclosed block never swallows the next one.
_BLOCK = re.compile(r"<!-- generated: (\w+) -->\n((?:(?!<!--).)*?)<!-- end generated -->", flags=re.S)
# [text](target) and ![alt](target); the target ends at the first space or closing parenthesis.
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_FENCE = re.compile(r"^```.*?^```", flags=re.S | re.M)

# Built from pieces so that this file does not match its own check.
_FORBIDDEN = ("../" + "shared", "MODEL" + ".md")
_SKIPPED_SUFFIXES = {".png", ".jpg", ".gif", ".zip", ".pt", ".pkl", ".npz", ".npy", ".gz", ".whl"}


def markdown_files() -> List[Path]:
    """README.md and every docs/*.md page."""
    return [README] + sorted(DOCS.glob("*.md"))


def generated_blocks(text: str) -> Iterator[Tuple[str, str]]:
    """(generator name, table text) of every marked table in a Markdown text."""
    for match in _BLOCK.finditer(text):
        table = match.group(2)
        yield match.group(1), table[:-1] if table.endswith("\n") else table


def rewrite_generated_blocks(text: str) -> str:
    """The text with every marked table replaced by what its generator returns today."""
    def replace(match: re.Match) -> str:
        name = match.group(1)
        return f"<!-- generated: {name} -->\n{GENERATORS[name]()}\n<!-- end generated -->"
    return _BLOCK.sub(replace, text)


def python_blocks(text: str) -> List[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def relative_links(text: str) -> List[str]:
    """Link targets outside code blocks that are neither URLs nor e-mail addresses."""
    prose = _FENCE.sub("", text)
    targets = []
    for target in _LINK.findall(prose):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, flags=re.I):  # http:, https:, mailto:, ...
            continue
        targets.append(target)
    return targets


def heading_anchors(text: str) -> set:
    """GitHub's anchors of a Markdown text's headings (lower case, punctuation dropped, spaces -> '-')."""
    anchors = set()
    for line in _FENCE.sub("", text).splitlines():
        match = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if match:
            title = re.sub(r"[`*]", "", match.group(1)).strip().lower()
            anchors.add(re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", title)))
    return anchors


def repository_text_files() -> List[Path]:
    """Every text file of the project: tracked or new (not ignored) per git, else a walk of the tree."""
    paths: List[Path] = []
    try:
        listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                                cwd=ROOT, capture_output=True, check=True, timeout=60).stdout
        paths = [ROOT / name for name in listed.decode().split("\0") if name]
    except (OSError, subprocess.SubprocessError):
        for directory, subdirectories, files in os.walk(ROOT):
            subdirectories[:] = [d for d in subdirectories if not d.startswith(".") and d not in
                                 {"__pycache__", "venv", "build", "dist", "runs"} and not d.endswith(".egg-info")]
            paths.extend(Path(directory) / name for name in files)
    return [p for p in paths if p.is_file() and p.suffix.lower() not in _SKIPPED_SUFFIXES]


def _refers_to(line: str, needle: str) -> bool:
    """The line mentions `needle`, other than in a test that asserts its absence (``"<needle>" not in``)."""
    mentions = line.count(needle)
    checks = sum(line.count(f"{quote}{needle}{quote} not in") for quote in "\"'")
    return mentions > checks


# ----------------------------------------------------------------------------------------- tables
@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_readme_holds_each_generated_table(name):
    names = [n for n, _ in generated_blocks(README.read_text(encoding="utf-8"))]
    assert name in names, f"README.md has no '<!-- generated: {name} -->' table"


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: p.name)
def test_generated_tables_equal_what_the_code_generates(path):
    text = path.read_text(encoding="utf-8")
    for name, table in generated_blocks(text):
        assert name in GENERATORS, f"{path.name}: unknown generated table {name!r}; known: {sorted(GENERATORS)}"
        assert table == GENERATORS[name](), (f"{path.name}: the {name} table is stale; "
                                             "run `python tests/test_docs.py --write`")
    # A marker that is opened but not closed (or misspelt) would silently escape the check above.
    assert text.count("<!-- generated:") == len(list(generated_blocks(text))), f"{path.name}: unclosed marker"


def test_rewriting_repairs_a_stale_table():
    """The check above can fail: a changed table is detected, and --write puts the generated one back."""
    stale = f"intro\n<!-- generated: state_table -->\n{state_table().replace('m/s', 'km/h')}\n<!-- end generated -->\n"
    (name, table), = generated_blocks(stale)
    assert table != GENERATORS[name]()
    (name, table), = generated_blocks(rewrite_generated_blocks(stale))
    assert table == state_table()


# --------------------------------------------------------------------------------------- examples
def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every ```python block of the README runs as written, in one namespace, in order."""
    monkeypatch.chdir(tmp_path)  # whatever an example writes lands here, not in the repository
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) >= 3, "the quick start has a parallel env, a gym id and a reward wrapper example"
    namespace: dict = {}
    for number, block in enumerate(blocks):
        exec(compile(block, "README.md", "exec"), namespace)
        if number == 0:
            # The first runs a whole episode of the baseline at t_L = 1.5 N: Theorem 3 says it converges.
            assert namespace["infos"]["master"]["is_success"] is True
            assert namespace["infos"]["master"]["time"] == pytest.approx(namespace["env"].config.task.time_limit)


@pytest.mark.parametrize("path", sorted(DOCS.glob("*.md")), ids=lambda p: p.name)
def test_docs_python_examples_run(path, tmp_path, monkeypatch):
    """Every ```python block of a docs/ page runs as written (one namespace per page)."""
    monkeypatch.chdir(tmp_path)  # whatever an example writes lands here, not in the repository
    namespace: dict = {}
    for block in python_blocks(path.read_text(encoding="utf-8")):
        exec(compile(block, str(path.relative_to(ROOT)), "exec"), namespace)


# ------------------------------------------------------------------------------------------ links
@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: p.name)
def test_relative_links_point_to_existing_files(path):
    text = path.read_text(encoding="utf-8")
    broken = []
    for target in relative_links(text):
        file_part, _, anchor = target.partition("#")
        linked = (path.parent / file_part).resolve() if file_part else path
        if not linked.exists():
            broken.append(target)
        elif anchor and linked.suffix == ".md" and anchor not in heading_anchors(linked.read_text(encoding="utf-8")):
            broken.append(f"{target} (no such heading)")
    assert not broken, f"{path.name}: broken links {broken}"


def test_reference_check_can_fail():
    assert _refers_to("see ``../" + "shared/MODEL" + ".md``", "MODEL" + ".md")
    assert not _refers_to('assert "../' + 'shared" not in params.__doc__', "../" + "shared")
    assert _refers_to('assert "../' + 'shared" not in doc  # was ../' + 'shared/x', "../" + "shared")


def test_link_check_can_fail():
    text = "See [the model](docs/model.md), [nothing](docs/no_such_page.md), [web](https://example.org).\n"
    assert relative_links(text) == ["docs/model.md", "docs/no_such_page.md"]
    assert "the-model-in-brief" in heading_anchors("## The model, in brief\n")


def test_readme_links_every_docs_page():
    """A newcomer reaches every page from the README: the required ones and any page added since."""
    links = {target.partition("#")[0] for target in relative_links(README.read_text(encoding="utf-8"))}
    pages = sorted(set(DOC_PAGES) | {p.name for p in DOCS.glob("*.md")})
    missing = [page for page in pages if f"docs/{page}" not in links]
    assert not missing, f"README.md does not link {missing}"


# ---------------------------------------------------------------------------------- self-contained
def test_no_file_refers_to_material_outside_the_project():
    """Code, docs and configs stand alone: they cite the paper, never a private folder or its notes."""
    offenders = []
    files = repository_text_files()
    assert README in files and Path(__file__).resolve() in files
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary or unreadable: not prose
        for number, line in enumerate(text.splitlines(), start=1):
            if any(_refers_to(line, needle) for needle in _FORBIDDEN):
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:80]}")
    assert not offenders, "files refer to material that is not part of the project:\n" + "\n".join(offenders)


# ------------------------------------------------------------------------------- facts of the code
def test_setup_commands_are_in_the_readme_verbatim():
    readme = README.read_text(encoding="utf-8")
    for command in SETUP_COMMANDS:
        assert command in readme, command


def test_readme_is_a_five_minute_read():
    size = len(README.read_text(encoding="utf-8"))
    assert size < 16_000, f"README.md has {size} characters; depth belongs in docs/"


def test_every_shipped_run_is_documented():
    """Each trained run in the package is named in the README and in docs/results.md (no stale count)."""
    shipped = sorted(p.name for p in (ROOT / "cable_comanip_env" / "pretrained").iterdir() if p.is_dir())
    assert shipped, "no pretrained runs found"
    for path in (README, DOCS / "results.md"):
        text = path.read_text(encoding="utf-8")
        missing = [run for run in shipped if run not in text]
        assert not missing, f"{path.name} does not name the shipped runs {missing}"


def test_every_scenario_and_gym_id_is_in_the_readme():
    readme = README.read_text(encoding="utf-8")
    for scenario in cable_comanip_env.available_scenarios():
        assert f"`{scenario}`" in readme, scenario
    for gym_id in cable_comanip_env.GYM_IDS:
        assert gym_id.split("/")[-1] in readme, gym_id


def test_architecture_page_names_every_module():
    """docs/architecture.md has one line per module: a new module without its line fails here."""
    page = (DOCS / "architecture.md").read_text(encoding="utf-8")
    modules = sorted(p for base in ("cable_comanip_env", "baselines") for p in (ROOT / base).rglob("*.py")
                     if p.name != "__init__.py")
    assert modules
    missing = [str(p.relative_to(ROOT)) for p in modules if not re.search(rf"^\s+{re.escape(p.name)}\s", page, re.M)]
    assert not missing, f"docs/architecture.md has no line for {missing}"


_LAYERS = ("core", "sim", "task", "envs", "analysis", "learning", "tools")
_DOTTED = re.compile(r"`((?:cable_comanip_env|baselines|" + "|".join(_LAYERS) + r")(?:\.\w+)*)[`(]")
_PATH = re.compile(r"`([\w.-]+(?:/[\w.-]+)+\.(?:py|yaml|md|json|png|toml))`")


def resolve(dotted: str) -> object:
    """The module or attribute a dotted name in the docs stands for (layer names are the package's)."""
    if dotted.split(".")[0] in _LAYERS:
        dotted = f"cable_comanip_env.{dotted}"
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            found: object = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attribute in parts[cut:]:
            found = getattr(found, attribute)
        return found
    raise ModuleNotFoundError(dotted)


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: p.name)
def test_named_modules_objects_and_files_exist(path):
    """Every `cable_comanip_env.x.y` (or `core.x`, ...) and every `dir/file.ext` a page names is real."""
    text = path.read_text(encoding="utf-8")
    stale = []
    for dotted in sorted(set(_DOTTED.findall(text))):
        if "." not in dotted and dotted in _LAYERS:
            continue  # a bare layer word such as `core` is prose, not a name
        try:
            resolve(dotted)
        except (ImportError, AttributeError):
            stale.append(dotted)
    for name in sorted(set(_PATH.findall(text))):
        if not any((base / name).exists() for base in (ROOT, path.parent)):
            stale.append(name)
    assert not stale, f"{path.name} names what does not exist: {stale}"


def test_name_check_can_fail():
    assert resolve("core.statics.equilibrium") is importlib.import_module("cable_comanip_env.core.statics").equilibrium
    with pytest.raises(AttributeError):
        resolve("cable_comanip_env.core.statics.no_such_function")
    with pytest.raises((ImportError, AttributeError)):
        resolve("cable_comanip_env.maths")  # the pre-layer module, gone


def test_architecture_tree_lists_only_existing_modules():
    page = (DOCS / "architecture.md").read_text(encoding="utf-8")
    existing = {p.name for base in ("cable_comanip_env", "baselines") for p in (ROOT / base).rglob("*.py")}
    listed = set(re.findall(r"^\s+(\w+\.py)\s", page, flags=re.M))
    assert listed, "the module tree of docs/architecture.md is missing"
    assert not listed - existing, f"docs/architecture.md lists modules that do not exist: {sorted(listed - existing)}"


def _write() -> None:
    for path in markdown_files():
        text = path.read_text(encoding="utf-8")
        updated = rewrite_generated_blocks(text)
        if updated != text:
            path.write_text(updated, encoding="utf-8")
            print(f"rewrote the generated tables of {path.relative_to(ROOT)}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_docs.py --write   (rewrites the generated tables of README.md and docs/)")
    _write()
