"""Train a team strategy with stable-baselines3 against the baseline (or a curriculum, a league).

    python -m scripts.train_strategy --config configs/residual_ppo.toml --out out/train/run
    python -m scripts.train_strategy --total-steps 20000 --n-envs 2 --out out/train/smoke
    python -m scripts.train_strategy --resume out/train/run/checkpoints/model_500000_steps.zip \\
        --config configs/residual_ppo.toml --out out/train/run
    python -m scripts.train_strategy --set league_every=500000 --set opponent=baseline

Everything a run does is in ``agents.training.TrainConfig``: a TOML file
(``--config``), then the flags, then ``--set key=value`` (TOML values) on top.
Outputs go to ``--out``: ``config.json``, TensorBoard logs (``tb/``; run
``tensorboard --logdir OUT/tb``), ``checkpoints/``, ``evaluations.json`` (the
periodic matches against the baseline), ``best.zip``, ``final.zip`` and
``summary.json``. A policy file plays anywhere a team is named:
``python -m scripts.evaluate --policy OUT/final.zip``.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from rich.console import Console

from agents.training import ALGORITHMS, TrainConfig, train


def _setting(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--set takes key=value (got {text!r})")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value  # a bare word: a string
    return key.strip(), parsed


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, help="a TOML file of TrainConfig settings")
    parser.add_argument("--out", type=Path, default=Path("out/train/run"))
    parser.add_argument("--resume", type=Path, help="a checkpoint or policy file to go on from")
    parser.add_argument("--algorithm", choices=ALGORITHMS)
    parser.add_argument("--total-steps", type=int, help="robot-decisions to train for")
    parser.add_argument("--n-envs", type=int, help="matches at once, one process each")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--opponent",
                        help="baseline, still, random, a policy file, or self (self-play)")
    parser.add_argument("--prior", choices=("baseline", "none"),
                        help="learn a residual on the baseline (or none: from scratch)")
    parser.add_argument("--eval-every", type=int, help="steps between evaluations (0: never)")
    parser.add_argument("--set", type=_setting, action="append", default=[], metavar="KEY=VALUE",
                        help="any TrainConfig setting, TOML value (repeatable)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)

    overrides = {k: v for k, v in (("algorithm", args.algorithm),
                                   ("total_steps", args.total_steps), ("n_envs", args.n_envs),
                                   ("seed", args.seed), ("opponent", args.opponent),
                                   ("eval_every", args.eval_every)) if v is not None}
    if args.prior is not None:
        overrides["prior"] = None if args.prior == "none" else args.prior
    overrides.update(dict(args.set))
    config = (TrainConfig.from_file(args.config, **overrides) if args.config
              else TrainConfig.from_dict(overrides))
    console = Console()
    console.print(f"training {config.algorithm} for {config.total_steps:,} robot-decisions on "
                  f"{config.n_envs} matches against {config.opponent}"
                  f"{' (residual on the baseline)' if config.prior else ''} → {args.out}")
    summary = train(config, args.out, resume=args.resume, progress_bar=not args.no_progress)
    console.print(f"[bold]done[/]: {summary['steps']:,} steps in {summary['wall_s']:.0f} s "
                  f"({summary['steps_per_s']:.0f} steps/s); policy {summary['final']}")
    return summary


if __name__ == "__main__":
    main()
