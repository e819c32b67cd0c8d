"""Train a team strategy with stable-baselines3 against the baseline (or a curriculum, a league).

    python -m ubot_cli.train_strategy --config residual_ppo --out out/train/run
    python -m ubot_cli.train_strategy --total-steps 20000 --n-envs 2 --out out/train/smoke
    python -m ubot_cli.train_strategy --resume out/train/run                 # where it stopped
    python -m ubot_cli.train_strategy --resume out/train/run --total-steps 4000000
    python -m ubot_cli.train_strategy --set league_every=500000 --set opponent=baseline

Everything a run does is in ``agents.training.TrainConfig``: a TOML file
(``--config``), then the flags, then ``--set key=value`` (TOML values) on top;
every value is checked before anything is written or trained.
Outputs go to ``--out``: ``config.json`` (the config in use), ``run.json`` (the
run's id and its resumes), TensorBoard logs (``tb/``; run ``tensorboard --logdir
OUT/tb``), ``checkpoints/``, ``evaluations.json`` (the periodic matches against
the baseline), ``best.zip``, ``final.zip`` and ``summary.json``. A new run needs
a new or empty ``--out`` (``--overwrite`` replaces another run's outputs).

``--resume RUN`` (a run folder, or one of its checkpoints) goes on with that
run's own config.json, in its folder: only the flags given now change it, and
config.json and run.json record them. Ctrl-C or SIGTERM saves a checkpoint and
says how to go on. A policy file plays anywhere a team is named:
``python -m ubot_cli.evaluate --policy OUT/final.zip``.
"""

from __future__ import annotations

import argparse
import re
import tomllib
from pathlib import Path

# agents.training loads SB3 and torch only when a run starts: the command line is checked first
from agents.training import (
    ALGORITHMS,
    TrainConfig,
    new_run_problem,
    resume_point,
    resumed_config,
    train,
)
from controllers.param_checks import ParameterError
from ubot_cli import cli
from ubot_env.shipped import shipped_file

DEFAULT_OUT = Path("out/train/run")


def _setting(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"takes key=value (got {text!r})")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value  # a bare word: a string
    return key.strip(), parsed


# The configs that ship in agents/configs/, by name: ``--config residual_ppo``.
SHIPPED_CONFIGS = {name: shipped_file("agents", f"configs/{name}.toml")
                   for name in ("residual_ppo", "pure_ppo", "pure_ppo_more")}


def build_parser() -> cli.ArgumentParser:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0],
                                argument_default=argparse.SUPPRESS)  # given: in args
    parser.add_argument("--config", type=Path,
                        help=f"a TOML file of TrainConfig settings, or the name of one shipped "
                             f"({', '.join(sorted(SHIPPED_CONFIGS))}: the shipped policy's)")
    parser.add_argument("--out", type=Path,
                        help=f"the run folder (default {DEFAULT_OUT}; resumed: the run's own)")
    parser.add_argument("--resume", type=Path,
                        help="a run folder (its newest checkpoint) or a checkpoint to go on from")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the outputs of another run in --out")
    parser.add_argument("--algorithm", choices=ALGORITHMS)
    parser.add_argument("--total-steps", type=cli.positive_int,
                        help="robot-decisions to train for (in all, resumed ones included)")
    parser.add_argument("--n-envs", type=cli.positive_int,
                        help="matches at once, one process each")
    parser.add_argument("--seed", type=cli.non_negative_int)
    parser.add_argument("--opponent",
                        help="baseline, still, random, a policy file, or self (self-play)")
    parser.add_argument("--prior", choices=("baseline", "none"),
                        help="learn a residual on the baseline (or none: from scratch)")
    parser.add_argument("--eval-every", type=cli.non_negative_int,
                        help="steps between evaluations (0: never)")
    parser.add_argument("--set", type=_setting, action="append", metavar="KEY=VALUE",
                        help="any TrainConfig setting, TOML value (repeatable)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _changes(args: argparse.Namespace, parser: cli.ArgumentParser) -> dict:
    """The settings given on this command line: --config's, the flags, --set on top."""
    changes: dict = {}
    if "config" in args:
        if not args.config.is_file() and str(args.config) in SHIPPED_CONFIGS:
            args.config = SHIPPED_CONFIGS[str(args.config)]
        if not args.config.is_file():
            parser.error(f"--config: no file {args.config}")
        try:
            data = tomllib.loads(args.config.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
            raise ParameterError(f"--config: {args.config} is not valid TOML: {error}") from None
        data = data.get("train", data)
        start_from = data.get("start_from")
        if (isinstance(start_from, str) and not Path(start_from).is_file()
                and args.config in SHIPPED_CONFIGS.values()):
            # a shipped config names a shipped policy file as it lies in the repository
            found = shipped_file("agents", start_from.removeprefix("agents/"))
            if found.is_file():
                data = {**data, "start_from": str(found)}
        changes.update(data)
    flags = {"algorithm": "algorithm", "total_steps": "total_steps", "n_envs": "n_envs",
             "seed": "seed", "opponent": "opponent", "eval_every": "eval_every"}
    changes.update({key: getattr(args, name) for name, key in flags.items() if name in args})
    if "prior" in args:
        changes["prior"] = None if args.prior == "none" else args.prior
    changes.update(dict(getattr(args, "set", [])))
    return changes


def _named(message: str, args: argparse.Namespace) -> str:
    """``message`` (a TrainConfig check, naming the field) led by where the value came from."""
    found = re.match(r"TrainConfig\.(\w+)", message)
    if not found:
        return message
    key = found.group(1)
    if key in dict(getattr(args, "set", [])):
        return f"--set {key}: {message}"
    flag = f"--{key.replace('_', '-')}"
    if key.replace("_", "-") in {"algorithm", "total-steps", "n-envs", "seed", "opponent",
                                 "prior", "eval-every"} and key in args:
        return f"{flag}: {message}"
    if "config" in args:
        return f"--config {args.config}: {message}"
    if "resume" in args:
        return f"--resume {args.resume} (its config.json): {message}"
    return message


def main(argv: list[str] | None = None) -> dict:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.require_extra("train", "training")
    overwrite = getattr(args, "overwrite", False)
    changes = _changes(args, parser)
    try:
        if "resume" in args:
            try:
                point = resume_point(args.resume)
            except ParameterError as error:
                parser.error(f"--resume: {error}")
            config = resumed_config(point, changes)
            changes = {k: v for k, v in changes.items() if point.config.get(k) != v}
            if "out" not in args and point.folder is None:
                parser.error(f"--out: {args.resume} belongs to no run folder; say where the "
                             f"resumed run goes")
            out = getattr(args, "out", point.folder)
            own = point.folder is not None and out.resolve() == point.folder.resolve()
        else:
            point, own = None, False
            config = TrainConfig.from_dict(changes)
            out = getattr(args, "out", DEFAULT_OUT)
    except ParameterError as error:
        raise cli.UsageError(_named(str(error), args)) from None
    if not own:
        problem = cli.output_problem(out, folder=True) or new_run_problem(out, overwrite)
        if problem:
            parser.error(f"--out: {problem}")

    from rich.console import Console

    console = Console()
    what = (f"resuming {point.checkpoint} at step {point.step:,}"
            + (f" with {', '.join(f'{k}={v!r}' for k, v in changes.items())}" if changes
               else "") + ": ") if point else ""
    console.print(f"{what}training {config.algorithm} for {config.total_steps:,} "
                  f"robot-decisions on {config.n_envs} matches against {config.opponent}"
                  f"{' (residual on the baseline)' if config.prior else ''} → {out}",
                  markup=False, highlight=False)
    summary = train(config, out, resume=point, overwrite=overwrite,
                    progress_bar=not getattr(args, "no_progress", False),
                    changes=changes if point else None)
    console.print(f"done: {summary['steps']:,} steps in {summary['wall_s']:.0f} s "
                  f"({summary['steps_per_s'] or 0:.0f} steps/s); policy {summary['final']}",
                  markup=False, highlight=False)
    return summary


if __name__ == "__main__":
    cli.run(main)
