"""The ``cable-comanip`` command line.

Subcommands:

* ``cable-comanip evaluate``: run the admittance baseline over internal forces and seeds,
  print one table per case with what Theorem 3 predicts for it, then a Theorem 3 check line
  per case; optionally ``--plot FILE.png`` and ``--json FILE`` (``-`` for stdout).
* ``cable-comanip bench``: steps per second of raw MuJoCo, the parallel env and the AEC env,
  and the env/raw ratios (see :mod:`cable_comanip_env.tools.bench`).
* ``cable-comanip train``: train a learner with Stable-Baselines3 and write a run directory
  (see :mod:`cable_comanip_env.learning.train`; needs the ``train`` extra).
* ``cable-comanip compare``: evaluate the admittance baseline and trained runs on the same
  held-out starts and print one table (see :mod:`cable_comanip_env.tools.compare`).
* ``cable-comanip reproduce``: run one of the paper's eight experiments with the baseline on the
  ideal robots or the quadrotors, print the table behind its figure with verdicts against the
  paper's claims; ``--list`` names them, ``--reading NAME`` picks a reading of an ambiguous
  figure (see :mod:`cable_comanip_env.tools.reproduce`).
* ``cable-comanip --version``.

Exit codes: 0 on success (also when a Theorem 3 check does not match: that is a result, not
an error), 1 if an optional dependency is missing, 2 for bad arguments, config errors or
output paths that cannot be written (one line on stderr, ``cable-comanip: error: ...``, checked
before any episode runs), 130 on Ctrl-C. Options must be spelled out (no abbreviations:
``--seed`` is not ``--seeds``).

Examples::

    cable-comanip evaluate
    cable-comanip evaluate --internal-forces 1.5 0.7 0.1 --seeds 10 --plot errors.png
    cable-comanip evaluate --seeds 0 3 7 --set task.time_limit=10.0 --json - > results.json
    cable-comanip bench --steps 5000 --repeats 3
    cable-comanip train --env slave-only --algo ppo --timesteps 3000000 --seed 0 --out runs/slave
    cable-comanip compare runs/slave runs/shared --plot compare.png
    cable-comanip compare --pretrained
    cable-comanip compare runs/seed0 runs/seed1 runs/seed2 --json compare.json
    cable-comanip compare --robustness --pretrained --episodes 5 --markdown robustness.md
    cable-comanip team --master runs/master/best --slave runs/slave --out runs/team
    cable-comanip reproduce --list
    cable-comanip reproduce mass_sensitivity --robot-model quadrotor --plot fig8.png --json fig8.json
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import re
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, NoReturn, Optional, Sequence

from cable_comanip_env._version import __version__
from cable_comanip_env.analysis.seeds import FIRST_HELD_OUT_SEED, HELD_OUT_SEEDS, START_SETS
from cable_comanip_env.core.config import DEFAULT_SCENARIO, load_config, parse_yaml
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.envs.rendering import CAMERAS, DEFAULT_HEIGHT, DEFAULT_WIDTH
from cable_comanip_env.learning import TRAIN_HINT
from cable_comanip_env.learning.algorithms import ALGORITHMS
from cable_comanip_env.learning.hyperparams import ENV_KINDS
from cable_comanip_env.sim.scene import MAX_FRAME_HEIGHT, MAX_FRAME_WIDTH
from cable_comanip_env.tools.bench import format_bench, run_bench
from cable_comanip_env.tools.bench_batched import DEFAULT_CONFIGURATIONS as DEFAULT_BATCHED
from cable_comanip_env.tools.bench_batched import DEFAULT_QUADROTOR_CONFIGURATIONS as DEFAULT_BATCHED_QUADROTOR
from cable_comanip_env.tools.bench_batched import format_batched, run_batched_bench
from cable_comanip_env.tools.compare import (baseline_contender, compare, comparison_to_dict, format_comparison,
                                             format_comparison_markdown, learned_contender, plot_comparison,
                                             team_contender, torch_threads)
from cable_comanip_env.tools.evaluate import evaluate_cases, format_report, plot_cases, results_to_dict
from cable_comanip_env.tools.formatting import short
from cable_comanip_env.tools.outputs import check_output_dir, check_output_file, prepare_video_dir, write_json
from cable_comanip_env.tools.plots import MATPLOTLIB_HINT, check_plot_path
from cable_comanip_env.tools.robustness import (VARIANTS, format_robustness, format_robustness_markdown,
                                                robustness_to_dict, run_robustness, select_variants)
from cable_comanip_env.tools.reproduce import EXPERIMENTS, ROBOT_MODELS, format_list, run_experiment
from cable_comanip_env.tools.video import (DEFAULT_VIDEO_FPS, MIN_VIDEO_SIDE, check_video_settings, describe_rate,
                                           require_video)

PROG = "cable-comanip"
DEFAULT_INTERNAL_FORCES = (1.5, 0.0, -1.0)  # N, the paper's three regulation cases
DEFAULT_SEEDS = 5
#: Most seeds one command takes (an episode takes ~0.2 s: 100 000 are hours already).
MAX_SEEDS = 100_000
#: Longest error message printed; the rest is cut (a message should already be short).
MAX_MESSAGE = 400
#: Errors from bad input: printed as one line, exit code 2 (ConfigError is a ValueError).
INPUT_ERRORS = (ValueError, OSError, OverflowError)

_LONG_QUOTE = re.compile(r"'[^'\n]{80,}'|\"[^\"\n]{80,}\"")


def one_line(message: str) -> str:
    """`message` as one short line: its first line, long quoted values cut, at most :data:`MAX_MESSAGE` chars."""
    lines = str(message).strip().splitlines()
    line = _LONG_QUOTE.sub(lambda match: short(match.group(0)[1:-1]), lines[0] if lines else "")
    return line if len(line) <= MAX_MESSAGE else line[:MAX_MESSAGE - 3] + "..."


class _Parser(argparse.ArgumentParser):
    """argparse without abbreviations and with a one-line error message (exit code 2, as argparse's own)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["allow_abbrev"] = False  # `--seed 3` must not silently mean `--seeds 3`
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


# ---------------------------------------------------------------------------- argument values
def parse_seeds(tokens: Sequence[str]) -> List[int]:
    """The ``--seeds`` tokens as a list of seeds.

    A single integer ``N`` means ``range(N)`` (``--seeds 5`` is 0..4); several tokens are an
    explicit list, where ``A:B`` stands for ``range(A, B)`` (``--seeds 0 3 10:13`` is
    0, 3, 10, 11, 12; to run seed 7 alone write ``--seeds 7:8``).

    Raises:
        ValueError: a token is not an integer or range, a seed is negative, or no seed remains.
    """
    if len(tokens) == 1 and ":" not in tokens[0]:
        seeds = list(_seed_range(0, _integer(tokens[0]), 0))
    else:
        seeds = []
        for token in tokens:
            if ":" in token:
                start, _, stop = token.partition(":")
                seeds.extend(_seed_range(_integer(start), _integer(stop), len(seeds)))
            else:
                seeds.append(_integer(token))
            if len(seeds) > MAX_SEEDS:
                raise ValueError(f"--seeds: more than {MAX_SEEDS:,} seeds")
    if not seeds:
        raise ValueError(f"--seeds {short(' '.join(tokens))} selects no seed")
    negative = [s for s in seeds if s < 0]
    if negative:
        raise ValueError(f"--seeds: seeds must be >= 0, got {negative[0]}")
    return seeds


def _seed_range(start: int, stop: int, already: int) -> range:
    """range(start, stop), refused if `already` seeds plus these are more than :data:`MAX_SEEDS`."""
    # stop - start, not len(range): len overflows for ranges longer than sys.maxsize.
    if already + max(0, stop - start) > MAX_SEEDS:
        raise ValueError(f"--seeds: more than {MAX_SEEDS:,} seeds")
    return range(start, stop)


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:  # also a number of more than 4300 digits
        raise ValueError(f"--seeds: {short(text)} is not an integer (use N, a list of seeds, or A:B)") from None


def parse_set(items: Sequence[str]) -> Dict[str, Any]:
    """``--set KEY=VALUE`` items as env overrides.

    KEY is a dotted config path (``task.time_limit``, ``cables.slave.stiffness``) or a field
    name unique in the config tree (``time_limit``); dots become the env's ``__`` separator.
    VALUE is parsed as YAML by :func:`~cable_comanip_env.core.config.parse_yaml`, the reader of
    every YAML file (``2.0``, ``[0.1, 0.1, 0.1]``, ``true``, ``{mass: 1.2}``; bounded, a key twice
    in one mapping refused). A later item for the same key wins.

    Raises:
        ConfigError: an item without ``=`` or an empty key, or VALUE is not valid YAML (or
            repeats a key, or breaks a bound).
    """
    overrides: Dict[str, Any] = {}
    for item in items:
        key, separator, text = item.partition("=")
        key = key.strip()
        if not separator or not key:
            raise ConfigError(f"--set {short(item)}: expected KEY=VALUE, e.g. task.time_limit=10.0")
        value = parse_yaml(text, f"--set {short(key)}")
        overrides[key.replace(".", "__")] = value
    return overrides


# ---------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The ``cable-comanip`` argument parser with its subcommands."""
    parser = _Parser(prog=PROG, allow_abbrev=False,
                     description="Cooperative aerial manipulation with cables: evaluation and benchmarks.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_evaluate(commands)
    _add_bench(commands)
    _add_train(commands)
    _add_compare(commands)
    _add_reproduce(commands)
    _add_team(commands)
    return parser


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default=DEFAULT_SCENARIO,
                        help=f"shipped scenario name or path to a YAML file (default: {DEFAULT_SCENARIO})")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="config override, repeatable; KEY a dotted path (task.time_limit), VALUE YAML")


def _add_evaluate(commands) -> None:
    parser = commands.add_parser(
        "evaluate", allow_abbrev=False, help="run the admittance baseline and check Theorem 3",
        description="Run the paper's master-slave admittance baseline for each internal force and seed, "
                    "print one table per case and check the outcome against Theorem 3.")
    _add_common(parser)
    parser.add_argument("--internal-forces", nargs="+", type=_finite_float, default=list(DEFAULT_INTERNAL_FORCES),
                        metavar="T_L", help="internal forces t_L [N], one case each (default: 1.5 0 -1)")
    parser.add_argument("--seeds", nargs="+", default=[str(DEFAULT_SEEDS)], metavar="SEED",
                        help="N alone = seeds 0..N-1; several values = that list, A:B = range(A, B) "
                             f"(default: {DEFAULT_SEEDS}, i.e. 0..{DEFAULT_SEEDS - 1})")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="plot position and attitude error over time (needs matplotlib)")
    parser.add_argument("--json", metavar="FILE", help="write every metric as JSON; '-' for stdout "
                                                       "(the tables then go to stderr)")
    parser.add_argument("--traces", action="store_true", help="include per-step traces in the JSON")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-near-start", dest="near_start", action="store_false",
                        help="skip the extra episode per case that starts 1 cm / 0.02 rad from the target")
    _add_video(parser, "write one mp4 per episode into DIR")
    parser.set_defaults(run=_evaluate)


def _add_bench(commands) -> None:
    parser = commands.add_parser(
        "bench", allow_abbrev=False, help="steps/s of raw MuJoCo, the parallel, AEC, view and batched envs",
        description="Time raw mj_step(nstep=frame_skip), the parallel env and the AEC env in one process "
                    "(best of several repeats; resets not timed) and print the env/raw ratios.")
    _add_common(parser)
    parser.add_argument("--steps", type=_positive_int, default=20000, help="control steps per repeat (default: 20000)")
    parser.add_argument("--repeats", type=_positive_int, default=5, help="timed repeats, best reported (default: 5)")
    parser.add_argument("--warmup", type=_non_negative_int, default=None,
                        help="untimed warm-up steps per loop (default: min(steps, 2000))")
    parser.add_argument("--seed", type=_non_negative_int, default=0, help="seed of the random actions (default: 0)")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON; '-' for stdout")
    parser.add_argument("--batched", nargs="+", type=_copies_and_threads, metavar="COPIES:THREADS",
                        default=list(DEFAULT_BATCHED),
                        help="batched env against bare mujoco.batch for these copies and threads (default: "
                             + " ".join(f"{n}:{t}" for n, t in DEFAULT_BATCHED) + ")")
    parser.add_argument("--batched-steps", type=_positive_int, default=200,
                        help="batch steps per repeat of the batched loops (default: 200)")
    parser.add_argument("--no-batched", dest="batched", action="store_const", const=[],
                        help="skip the batched env (the quadrotors' too, unless --batched-quadrotor is given)")
    parser.add_argument("--batched-quadrotor", nargs="+", type=_copies_and_threads, metavar="COPIES:THREADS",
                        default=None,
                        help="batched env with quadrotors against bare mujoco.batch substeps plus their compiled "
                             "inner loop, for these copies and threads (default: "
                             + " ".join(f"{n}:{t}" for n, t in DEFAULT_BATCHED_QUADROTOR) + ")")
    parser.add_argument("--no-batched-quadrotor", dest="batched_quadrotor", action="store_const", const=[],
                        help="skip the batched env with quadrotors")
    parser.set_defaults(run=_bench)


def _add_train(commands) -> None:
    parser = commands.add_parser(
        "train", allow_abbrev=False, help="train a learner with Stable-Baselines3 (needs the train extra)",
        description="Train a policy on one learner view with Stable-Baselines3. Hyperparameters come from "
                    "configs/hyperparams/<algo>.yaml (RL-Zoo style) unless --hyperparams is given. Writes "
                    "policy.pt, normalization.json, best/, config.yaml, train.yaml, metadata.json and tb/ "
                    "to --out (data only).")
    parser.add_argument("--env", required=True, choices=ENV_KINDS,
                        help="the learner: slave-only / master-only (the other robot runs the baseline), "
                             "centralized (the oracle with communication), shared (one policy, both robots), "
                             "mappo (the shared policy trained with a critic that sees state()), "
                             "residual-* (those learners as bounded corrections to the robots' admittance "
                             "commands)")
    parser.add_argument("--algo", default="ppo", choices=sorted(ALGORITHMS), help="SB3 algorithm (default: ppo)")
    parser.add_argument("--timesteps", type=_positive_float_int, default=None,
                        help="SB3 timesteps (agent-steps for shared and mappo; default: the hyperparameter entry's)")
    parser.add_argument("--seed", type=_non_negative_int, default=0, help="training seed (default: 0)")
    _add_common(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="run directory to create")
    parser.add_argument("--hyperparams", metavar="FILE.yaml", help="hyperparameter file (default: the shipped one)")
    parser.add_argument("--n-envs", type=_positive_int, default=None, help="override the entry's env copies")
    parser.add_argument("--vec-env", choices=("auto", "batched", "dummy"), default="auto",
                        help="the env copies: batched (one mujoco.batch call for all), dummy (SB3's DummyVecEnv "
                             "of single envs) or auto (the default: batched from 4 copies on, where it is faster)")
    parser.add_argument("--eval-freq", type=_non_negative_int, default=None,
                        help="evaluate on validation seeds every N timesteps (0: never; default: the entry's)")
    parser.add_argument("--eval-episodes", type=_positive_int, default=None, help="episodes per evaluation")
    parser.add_argument("--threads", type=_positive_int, default=1, help="torch threads (default: 1)")
    parser.add_argument("--partner", metavar="RUN_DIR", default=None,
                        help="slave-only/master-only: a trained run of the other robot's learner flies that robot "
                             "instead of the admittance baseline (copied into the run)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(run=_train)


def _add_compare(commands) -> None:
    parser = commands.add_parser(
        "compare", allow_abbrev=False, help="evaluate the baseline and trained runs on the same held-out starts",
        description="Evaluate the admittance baseline and each trained run on the same scenario and the same "
                    "held-out initial states (seeds no training run uses) and print one table. Runs of one "
                    "learner (train.yaml equal but for the seed) are grouped: one row with the mean over the runs "
                    "and a 95 %% Student-t interval. --robustness runs the contenders on a named set of scenario "
                    "variants instead and prints one table (rows variants, columns contenders).")
    parser.add_argument("runs", nargs="*", metavar="RUN_DIR", help="run directories written by cable-comanip train")
    parser.add_argument("--pretrained", action="store_true", help="also compare the policies shipped with the package")
    parser.add_argument("--trust", action="store_true",
                        help="load old-format run directories by unpickling; only for files you trust")
    _add_common(parser)
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument("--seeds", nargs="+", default=None, metavar="SEED",
                       help="as for evaluate (default: the 20 held-out seeds 10000:10020)")
    seeds.add_argument("--episodes", type=_positive_int, default=None, metavar="N",
                       help=f"the first N held-out seeds ({FIRST_HELD_OUT_SEED}:{FIRST_HELD_OUT_SEED}+N; default 20); "
                            "fewer cut the cost")
    parser.add_argument("--starts", choices=START_SETS, default="held-out",
                        help="held-out: each seed's draw from the training distribution (default); ood: each "
                             "seed's start outside it, farther from the target and more turned than any training "
                             "start (analysis.seeds.ood_start)")
    parser.add_argument("--no-baseline", dest="baseline", action="store_false", help="leave the baseline out")
    parser.add_argument("--no-group", dest="group", action="store_false",
                        help="one row per run, also for runs of one learner with different training seeds")
    parser.add_argument("--robustness", action="store_true",
                        help="run every contender on the robustness variants (tools/robustness.py) instead")
    parser.add_argument("--variants", nargs="+", default=None, metavar="NAME",
                        help=f"with --robustness: only these variants ({', '.join(v.name for v in VARIANTS)})")
    parser.add_argument("--threads", "--torch-threads", dest="threads", type=_positive_int, default=1,
                        help="torch threads, set before any model is loaded (default: 1, as for train)")
    parser.add_argument("--plot", metavar="FILE.png", help="plot the error curves (needs matplotlib)")
    parser.add_argument("--json", metavar="FILE", help="write every metric as JSON; '-' for stdout")
    parser.add_argument("--markdown", nargs="?", const="-", default=None, metavar="FILE",
                        help="the table as Markdown: printed instead of the text table, or written to FILE "
                             "(give FILE after the run directories, or as --markdown=FILE)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(run=_compare)


def _add_team(commands) -> None:
    parser = commands.add_parser(
        "team", allow_abbrev=False, help="put a master-only and a slave-only run together as one team",
        description="Write a team directory: the master flown by a master-only run's policy and the slave by a "
                    "slave-only run's, each from its own observation (no baseline, no communication). Either "
                    "run may be a validation-best best/ directory. compare takes the team like a run directory.")
    parser.add_argument("--master", required=True, metavar="RUN_DIR",
                        help="a master-only (or residual-master-only) run")
    parser.add_argument("--slave", required=True, metavar="RUN_DIR", help="a slave-only (or residual-slave-only) run")
    parser.add_argument("--out", required=True, metavar="DIR", help="team directory to create")
    parser.set_defaults(run=_team)


def _train_extra_missing(command: str, why: str = "") -> bool:
    """True (after saying so on stderr, with how to install it) when Stable-Baselines3 is missing."""
    if importlib.util.find_spec("stable_baselines3") is not None:
        return False
    print(f"{PROG} {command}: {why}{TRAIN_HINT}", file=sys.stderr)
    return True


def _team(args: argparse.Namespace) -> int:
    if _train_extra_missing("team", "loading trained runs needs Stable-Baselines3: "):
        return 1
    check_output_dir(args.out, "--out")
    from cable_comanip_env.learning import team as teams  # needs stable_baselines3 and torch (the train extra)

    team = teams.make_team(args.master, args.slave, args.out)
    for agent, run in team.members.items():
        print(f"{agent}: {run.algo} {run.env_kind} (seed {run.settings.get('seed')}) from "
              f"{team.settings['sources'][agent]['run']}")
    print(f"team: {team.path} (compare it: {PROG} compare {team.path})")
    return 0


def _add_reproduce(commands) -> None:
    parser = commands.add_parser(
        "reproduce", allow_abbrev=False, help="run one of the paper's eight experiments",
        description="Run one of the paper's experiments (Tognon et al., RA-L 2018 and its technical report) with "
                    "the admittance baseline, print the table behind its figure and verdicts against the paper's "
                    "claims. --list names them.")
    parser.add_argument("name", nargs="?", choices=list(EXPERIMENTS), metavar="NAME",
                        help=f"the experiment: {', '.join(EXPERIMENTS)}")
    parser.add_argument("--list", action="store_true", help="list the experiments, one line each, and exit")
    parser.add_argument("--robot-model", default="double_integrator", choices=ROBOT_MODELS,
                        help="the robots: ideal double integrators or quadrotors (default: double_integrator)")
    parser.add_argument("--quick", action="store_true", help="a reduced sweep (smoke test), not the paper's")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="scenario override for every case, repeatable; KEY a dotted path "
                             "(robots.slave.thrust_to_weight), VALUE YAML; a case's swept settings win")
    readings = "; ".join(f"{e.name}: {', '.join(e.readings)}" for e in EXPERIMENTS.values() if e.readings)
    parser.add_argument("--reading", metavar="NAME",
                        help=f"which reading of the paper's ambiguous text to run ({readings}; default the "
                             "first); refused for an experiment without it")
    parser.add_argument("--plot", metavar="FILE.png", help="save the experiment's figure (needs matplotlib)")
    parser.add_argument("--json", metavar="FILE", help="write the table and verdicts as JSON; '-' for stdout")
    _add_video(parser, "write one mp4 per episode into DIR, named after the case and seed")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(run=_reproduce)


def _add_video(parser: argparse.ArgumentParser, what: str) -> None:
    """The options of a command that records videos (one set, for every such command)."""
    parser.add_argument("--video", metavar="DIR",
                        help=f"{what} (DIR is created if its parent exists; needs the video extra; headless: "
                             "MUJOCO_GL=egl)")
    parser.add_argument("--video-camera", choices=list(CAMERAS), default=None,
                        help="the videos' camera (default: track, which follows the system)")
    parser.add_argument("--video-fps", type=_finite_float, default=None, metavar="FPS",
                        help=f"frames per second of simulated time: every k-th step is drawn, k = control rate / FPS "
                             f"rounded (default: {DEFAULT_VIDEO_FPS:g}, every 2nd step at 50 Hz)")
    parser.add_argument("--video-width", type=_non_negative_int, default=None, metavar="PIXELS",
                        help=f"frame width, even, {MIN_VIDEO_SIDE}..{MAX_FRAME_WIDTH} (default: {DEFAULT_WIDTH})")
    parser.add_argument("--video-height", type=_non_negative_int, default=None, metavar="PIXELS",
                        help=f"frame height, even, {MIN_VIDEO_SIDE}..{MAX_FRAME_HEIGHT} (default: {DEFAULT_HEIGHT})")


#: The video options besides --video, with their defaults.
_VIDEO_OPTIONS = {"video_camera": None, "video_fps": DEFAULT_VIDEO_FPS, "video_width": DEFAULT_WIDTH,
                  "video_height": DEFAULT_HEIGHT}


def _video_settings(args: argparse.Namespace) -> Dict[str, Any]:
    """The video keywords of evaluate_cases / run_experiment from `args`, defaults filled in."""
    return {key: default if getattr(args, key, None) is None else getattr(args, key)
            for key, default in _VIDEO_OPTIONS.items()}


def _finite_float(text: str) -> float:
    """A finite number (not nan or inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{short(text)} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{short(text)} is not a finite number")
    return value


def _positive_float_int(text: str) -> int:
    """A positive whole number, also written as 3e6."""
    value = _finite_float(text)
    if value != int(value) or value < 1:
        raise argparse.ArgumentTypeError(f"{short(text)} must be a whole number >= 1")
    return int(value)


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{short(text)} must be >= 1")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{short(text)} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{short(text)} must be >= 0")
    return value


# ---------------------------------------------------------------------------- commands
def _check_outputs(args: argparse.Namespace) -> Optional[int]:
    """Check every output path of `args` before the run (--json, --plot, --video); 1 if plotting
    is asked without matplotlib or videos without the video extra.

    Raises:
        ValueError: an output path that cannot be written.
    """
    json_target = getattr(args, "json", None)
    if json_target is not None and json_target != "-":
        check_output_file(json_target, "--json")
    plot = getattr(args, "plot", None)
    if plot is not None:
        check_output_file(plot, "--plot")
        # Checked before the runs: finding out after them that the plot cannot be drawn wastes them.
        if importlib.util.find_spec("matplotlib") is None:
            print(f"{PROG} {args.command}: {MATPLOTLIB_HINT}", file=sys.stderr)
            return 1
        check_plot_path(plot)
    return _check_video(args)


def _evaluate(args: argparse.Namespace) -> int:
    seeds = parse_seeds(args.seeds)
    overrides = parse_set(args.overrides)
    missing = _check_outputs(args)
    if missing is not None:
        return missing
    text_out = sys.stderr if args.json == "-" else sys.stdout  # keep stdout pure JSON
    start = time.perf_counter()
    cases = evaluate_cases(args.scenario, args.internal_forces, seeds, progress=not args.no_progress,
                           near_start=args.near_start, video_dir=args.video, **_video_settings(args), **overrides)
    elapsed = time.perf_counter() - start
    episodes = sum(len(c.episodes) for c in cases)
    print(format_report(cases), file=text_out)
    print(f"\n{episodes} episodes in {elapsed:.1f} s", file=text_out)
    if args.plot:
        print(f"plot: {plot_cases(cases, args.plot, title=f'{args.scenario}, admittance baseline')}", file=text_out)
    if args.video:
        settings = _video_settings(args)
        rate = 1.0 / load_config(args.scenario, **overrides).task.control_period
        print(f"videos: {episodes} mp4 files in {args.video}, "
              f"{describe_rate(rate, settings['video_fps'], settings['video_width'], settings['video_height'])}",
              file=text_out)
    if args.json:
        payload = {"version": __version__, "scenario": str(args.scenario), "seeds": seeds,
                   "internal_forces": [float(f) for f in args.internal_forces], "overrides": overrides,
                   "elapsed_seconds": elapsed,
                   **results_to_dict(cases, include_traces=args.traces, theorem3=True)}
        write_json(payload, args.json)
    return 0


def _bench(args: argparse.Namespace) -> int:
    overrides = parse_set(args.overrides)
    _check_outputs(args)
    text_out = sys.stderr if args.json == "-" else sys.stdout
    progress = (lambda message: print(message, file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
    report = run_bench(args.scenario, steps=args.steps, repeats=args.repeats, warmup=args.warmup,
                       seed=args.seed, progress=progress, **overrides)
    print(format_bench(report), file=text_out)
    out = report.to_dict()
    if args.batched:
        batched = run_batched_bench(args.batched, steps=args.batched_steps, repeats=args.repeats, seed=args.seed,
                                    progress=progress, scenario=args.scenario, **overrides)
        print("\nbatched env against bare mujoco.batch (same model, copies and threads; env-steps/s):",
              file=text_out)
        print(format_batched(batched), file=text_out)
        out["batched"] = [timing.to_dict() for timing in batched]
    quadrotor = args.batched_quadrotor
    if quadrotor is None:
        quadrotor = list(DEFAULT_BATCHED_QUADROTOR) if args.batched else []
    if quadrotor:
        timings = run_batched_bench(quadrotor, steps=args.batched_steps, repeats=args.repeats, seed=args.seed,
                                    progress=progress, scenario=args.scenario,
                                    **{**overrides, "robot_model": "quadrotor"})
        print("\nbatched env with quadrotors against bare mujoco.batch substeps plus their compiled inner loop "
              "(same model, copies and threads; env-steps/s):", file=text_out)
        print(format_batched(timings), file=text_out)
        out["batched_quadrotor"] = [timing.to_dict() for timing in timings]
    if args.json:
        write_json(out, args.json)
    return 0


def _copies_and_threads(text: str) -> tuple:
    """``COPIES:THREADS`` (e.g. ``64:1``) of ``bench --batched``."""
    copies, _, threads = text.partition(":")
    try:
        pair = (int(copies), int(threads or 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not COPIES:THREADS (e.g. 64:1)") from None
    if not (1 <= pair[0] <= 65_536 and 1 <= pair[1] <= 1_024):
        raise argparse.ArgumentTypeError(f"{text[:40]!r}: copies must lie in 1..65536 and threads in 1..1024")
    return pair


def _train(args: argparse.Namespace) -> int:
    if _train_extra_missing("train"):
        return 1
    overrides = parse_set(args.overrides)
    check_output_dir(args.out, "--out")
    from cable_comanip_env.learning.train import train  # needs stable_baselines3

    train(args.env, args.algo, out=args.out, timesteps=args.timesteps, seed=args.seed, scenario=args.scenario,
          overrides=overrides, hyperparams=args.hyperparams, progress=not args.no_progress,
          eval_freq=args.eval_freq, eval_episodes=args.eval_episodes, n_envs=args.n_envs, threads=args.threads,
          log=lambda line: print(line, file=sys.stderr, flush=True), vec_env=args.vec_env, partner=args.partner)
    return 0


def _compare(args: argparse.Namespace) -> int:
    seeds = _compare_seeds(args)
    overrides = parse_set(args.overrides)
    missing = _check_outputs(args)
    if missing is not None:
        return missing
    _check_compare_options(args)
    run_dirs = list(args.runs)
    text_out = sys.stderr if args.json == "-" else sys.stdout  # keep stdout pure JSON
    with torch_threads(args.threads):  # before any model is loaded, as train does
        contenders = [baseline_contender()] if args.baseline else []
        if args.runs or args.pretrained:
            if _train_extra_missing("compare", "loading trained runs needs Stable-Baselines3: "):
                return 1
            # These need stable_baselines3 and torch, an optional extra.
            from cable_comanip_env.learning.policies import load_run
            from cable_comanip_env.learning.pretrained import pretrained_runs, pretrained_teams
            from cable_comanip_env.learning.team import is_team, load_team

            if args.pretrained:
                run_dirs += [str(path) for path in pretrained_runs() + pretrained_teams()]
        if not run_dirs and not args.baseline:
            raise ValueError("nothing to compare: give run directories or --pretrained, or keep the baseline")
        for directory in run_dirs:
            if is_team(directory):  # one run per robot, each flying its own
                team = load_team(directory)
                contenders.append(team_contender(team))
                for agent, run in team.members.items():
                    _note_training_scenario(run, args.scenario, overrides, text_out,
                                            label=f"the {agent} of {team.label}, a {run.env_kind} run,")
                continue
            run = load_run(directory, trust=args.trust)
            contenders.append(learned_contender(run))
            _note_training_scenario(run, args.scenario, overrides, text_out)
        if len(seeds) < len(HELD_OUT_SEEDS):
            print(f"note: {len(seeds)} episodes per contender; the validation default is {len(HELD_OUT_SEEDS)}",
                  file=text_out)
        start = time.perf_counter()
        comparison = None
        if args.robustness:
            result = run_robustness(contenders, args.scenario, seeds, variants=args.variants,
                                    progress=not args.no_progress, torch_threads=args.threads, group=args.group,
                                    starts=args.starts, **overrides)
            text, markdown = format_robustness(result), format_robustness_markdown(result)
            payload = robustness_to_dict(result)
            episodes = sum(len(c.episodes) for v in result.variants for c in v.comparison.contenders)
        else:
            comparison = compare(contenders, args.scenario, seeds, progress=not args.no_progress, group=args.group,
                                 torch_threads=args.threads, starts=args.starts, **overrides)
            text, markdown = format_comparison(comparison), format_comparison_markdown(comparison)
            payload = comparison_to_dict(comparison)
            episodes = sum(len(c.episodes) for c in comparison.contenders)
    elapsed = time.perf_counter() - start
    print(markdown if args.markdown == "-" else text, file=text_out)
    print(f"\n{episodes} episodes in {elapsed:.1f} s", file=text_out)
    if args.markdown not in (None, "-"):
        Path(args.markdown).write_text(markdown + "\n", encoding="utf-8")
        print(f"markdown: {args.markdown}", file=text_out)
    if args.plot and comparison is not None:
        print(f"plot: {plot_comparison(comparison, args.plot)}", file=text_out)
    if args.json:
        write_json({"version": __version__, "elapsed_seconds": elapsed, "torch_threads": args.threads, **payload},
                   args.json)
    return 0


def _compare_seeds(args: argparse.Namespace) -> List[int]:
    """``--seeds``, or the first ``--episodes`` held-out seeds, or the 20 held-out seeds."""
    if args.seeds is not None:
        return parse_seeds(args.seeds)
    if args.episodes is not None:
        if args.episodes > MAX_SEEDS:
            raise ValueError(f"--episodes {args.episodes}: at most {MAX_SEEDS:,}")
        return list(range(FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + args.episodes))
    return list(HELD_OUT_SEEDS)


def _check_compare_options(args: argparse.Namespace) -> None:
    """Options of compare that do not go together, and the --markdown file, before any run."""
    if args.variants is not None and not args.robustness:
        raise ValueError("--variants selects robustness variants: give --robustness too")
    if args.robustness:
        select_variants(args.variants)  # an unknown name fails now, not after the first variants ran
        if args.plot:
            raise ValueError("--plot draws one comparison's error curves; it does not go with --robustness")
    if args.markdown not in (None, "-"):
        check_output_file(args.markdown, "--markdown")


def _note_training_scenario(run: Any, scenario: str, overrides: Dict[str, Any], out: Any,
                            label: Optional[str] = None) -> None:
    """Say when a run (`label`: how to name it, default its own label) was trained on another
    scenario or overrides than it is compared on."""
    trained_on = (run.settings.get("scenario"), run.settings.get("overrides") or {},
                  run.settings.get("hyperparams", {}).get("env_kwargs") or {})
    if trained_on != (str(scenario), overrides, {}):
        print(f"note: {label or run.label} was trained on scenario {trained_on[0]} with overrides "
              f"{ {**trained_on[2], **trained_on[1]} }; compared on {scenario} with {overrides}", file=out)


def _check_video(args: argparse.Namespace) -> Optional[int]:
    """Check the video options before the runs, like --plot: the settings, the video extra (exit 1
    without it), then the folder (:func:`~cable_comanip_env.tools.outputs.prepare_video_dir`: created
    if its parent exists, refused otherwise).

    Raises:
        ValueError: a video option without --video, a bad setting, a refused folder.
    """
    if not hasattr(args, "video"):
        return None
    if args.video is None:
        given = [key for key in _VIDEO_OPTIONS if getattr(args, key, None) is not None]
        if given:
            raise ValueError(f"--{given[0].replace('_', '-')} needs --video DIR")
        return None
    settings = _video_settings(args)
    check_video_settings(settings["video_fps"], settings["video_width"], settings["video_height"], prefix="--video-")
    try:
        require_video()
    except ImportError as error:
        print(f"{PROG} {args.command}: {error}", file=sys.stderr)
        return 1
    prepare_video_dir(args.video, "--video")
    return None


def _reproduce(args: argparse.Namespace) -> int:
    if args.list:
        print(format_list())
        return 0
    if args.name is None:
        raise ValueError(f"reproduce: name an experiment ({', '.join(EXPERIMENTS)}) or give --list")
    overrides = parse_set(args.overrides)
    missing = _check_outputs(args)
    if missing is not None:
        return missing
    text_out = sys.stderr if args.json == "-" else sys.stdout
    start = time.perf_counter()
    result = run_experiment(args.name, robot_model=args.robot_model, quick=args.quick, progress=not args.no_progress,
                            video_dir=args.video, overrides=overrides, reading=args.reading,
                            **_video_settings(args))
    elapsed = time.perf_counter() - start
    print(result.table(), file=text_out)
    print(f"\n{args.name} in {elapsed:.1f} s", file=text_out)
    if args.plot:
        if result.skipped is None:
            print(f"plot: {result.plot(args.plot)}", file=text_out)
        else:
            print("plot: none (skipped)", file=text_out)
    if args.json:
        write_json({"version": __version__, "elapsed_seconds": elapsed, **result.to_dict()}, args.json)
    return 0


# ---------------------------------------------------------------------------- entry point
def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run ``cable-comanip`` with `argv` (default ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return args.run(args)
    except INPUT_ERRORS as error:  # bad scenario, key, value or path: one line, no traceback
        print(f"{PROG}: error: {one_line(str(error)) or type(error).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
