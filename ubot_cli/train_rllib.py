"""Train a team strategy with Ray RLlib's PPO, on this machine or spread over a Ray cluster.

    python -m ubot_cli.train_rllib --iterations 50 --num-env-runners 2 --out out/rllib/run
    python -m ubot_cli.train_rllib --mode selfplay --iterations 200 --out out/rllib/selfplay
    python -m ubot_cli.train_rllib --address HEAD:6379 --num-env-runners 30 --total-steps 20000000
    python -m ubot_cli.train_rllib --num-env-runners 2 --measure-sampling 2000   # rate only

Without ``--address`` a local Ray instance is started (``--num-cpus`` logical
CPUs, default this machine's); with it the run joins a running cluster
(``ray start --head --port=6379`` on one machine, ``ray start
--address=HEAD:6379`` on each other, all with this project installed in the
same Python and Ray versions) and Ray places the env runners on its nodes.
Mode ``baseline`` trains the learning team's two robots (one shared policy,
colour drawn each match) against a frozen team (``--opponent``: the baseline,
or any team ``make_team`` names, e.g. a league member's file or checkpoint);
mode ``selfplay`` has all four robots learn one shared policy.

Written to ``--out``: ``config.json``, ``progress.jsonl`` (one line per
iteration), ``checkpoints/iter_NNNNN/`` every ``--checkpoint-every``
iterations, ``final/`` and ``summary.json``; then the same evaluation as
``ubot_cli/evaluate.py`` against the baseline (``eval/``: the markdown table,
the JSON). A checkpoint folder plays anywhere a team is named:
``python -m ubot_cli.evaluate --policy OUT/final``, ``python -m ubot_cli.play
--blue OUT/final``.
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from agents.rllib_envs import MODES
from agents.rllib_training import (
    ClusterTooSmall,
    IterationReport,
    RllibTrainConfig,
    measure_sampling,
    train,
)
from ubot_cli import cli
from ubot_cli import evaluate as evaluate_script
from ubot_env.vision import VISION_PROFILES


def _describe(report: IterationReport) -> str:
    parts = [f"iter {report.iteration}", f"{report.env_steps:,} env steps",
             f"{report.robot_steps:,} robot-decisions", f"{report.env_steps_per_s:,.0f} steps/s"]
    if report.episode_return is not None:
        parts.append(f"return {report.episode_return:+.2f}")
    if report.goals_for is not None:
        parts.append(f"goals {report.goals_for:.2f}:{report.goals_against:.2f}")
    if report.score_rate is not None:
        parts.append(f"score rate {report.score_rate:.2f}")
    return " | ".join(parts)


def _limits(config: RllibTrainConfig) -> str:
    limits = ([f"{config.iterations} iterations"] if config.iterations else []) + (
        [f"{config.total_steps:,} robot-decisions"] if config.total_steps else [])
    return "up to " + " or ".join(limits)


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--address", help="a Ray cluster to join (HEAD:6379, or auto); "
                        "default: start a local Ray instance")
    parser.add_argument("--num-cpus", type=cli.positive_int,
                        help="logical CPUs of the local Ray instance")
    parser.add_argument("--num-env-runners", type=cli.non_negative_int, default=1,
                        help="env-runner actors (0: sample in this process)")
    parser.add_argument("--envs-per-runner", type=cli.positive_int, default=1,
                        help="matches per runner")
    parser.add_argument("--cpus-per-runner", type=cli.positive_int, default=1,
                        help="CPUs each runner holds")
    parser.add_argument("--iterations", type=cli.positive_int,
                        help="PPO iterations at most (default 100 without --total-steps)")
    parser.add_argument("--total-steps", type=cli.positive_int,
                        help="stop after this many robot-decisions (SB3's steps)")
    parser.add_argument("--mode", choices=MODES, default="baseline",
                        help="baseline: learn against a frozen team; selfplay: all four learn")
    parser.add_argument("--opponent", default="baseline",
                        help="the frozen team in mode baseline (any make_team name)")
    parser.add_argument("--team", choices=("random", "blue", "yellow"), default="random",
                        help="the learner's colour (random: drawn each match)")
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES))
    parser.add_argument("--match-s", type=cli.positive_float, default=120.0,
                        help="training match length, s")
    parser.add_argument("--train-batch", type=cli.positive_int, default=2048,
                        help="env steps per iteration")
    parser.add_argument("--minibatch", type=cli.positive_int, default=512)
    parser.add_argument("--epochs", type=cli.positive_int, default=5)
    parser.add_argument("--lr", type=cli.positive_float, default=3e-4)
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--checkpoint-every", type=cli.non_negative_int, default=10,
                        help="iterations between checkpoints (0: only the final one)")
    parser.add_argument("--out", type=Path, default=Path("out/rllib/run"))
    parser.add_argument("--eval-matches", type=cli.non_negative_int, default=20,
                        help="matches against the baseline at the end (0: none)")
    parser.add_argument("--eval-duration", type=cli.positive_float, default=120.0,
                        help="their length, s")
    parser.add_argument("--eval-workers", type=cli.positive_int, default=2)
    parser.add_argument("--measure-sampling", type=cli.positive_int, metavar="ENV_STEPS",
                        help="measure sampling only: 3 rounds of ENV_STEPS, no training")
    parser.add_argument("--no-progress", action="store_true", help="a line per iteration")
    args = parser.parse_args(argv)
    try:
        config = RllibTrainConfig(
            mode=args.mode, opponent=args.opponent, team=args.team,
            iterations=(100 if args.iterations is None and args.total_steps is None
                        else args.iterations),
            total_steps=args.total_steps, seed=args.seed, vision=args.vision,
            match_s=args.match_s, num_env_runners=args.num_env_runners,
            envs_per_runner=args.envs_per_runner, cpus_per_runner=args.cpus_per_runner,
            train_batch=args.train_batch, minibatch=args.minibatch, num_epochs=args.epochs,
            learning_rate=args.lr, checkpoint_every=args.checkpoint_every)
    except ValueError as error:
        parser.error(str(error))
    if args.address and args.num_cpus is not None:
        parser.error("--num-cpus is for a local Ray instance; a cluster has the CPUs its "
                     "machines were started with (ray start --num-cpus)")
    console = Console()
    where = f"the Ray cluster at {args.address}" if args.address else "a local Ray instance"
    runners = (f"{config.num_env_runners} env runners × {config.envs_per_runner} matches"
               if config.num_env_runners else f"{config.envs_per_runner} matches in-process")

    if args.measure_sampling:
        console.print(f"measuring sampling on {where}: {runners}")
        try:
            rate = measure_sampling(config, args.measure_sampling, address=args.address,
                                    num_cpus=args.num_cpus)
        except ClusterTooSmall as error:
            raise cli.UsageError(str(error)) from None
        console.print(f"{rate['median_env_steps_per_s']:,.0f} env steps/s, "
                      f"{rate['median_robot_decisions_per_s']:,.0f} robot-decisions/s "
                      f"(median of {len(rate['env_steps_per_s'])} rounds of "
                      f"{args.measure_sampling} env steps)")
        return rate

    console.print(f"training PPO ({config.mode}"
                  f"{' vs ' + config.opponent if config.mode == 'baseline' else ''}) on {where}: "
                  f"{runners}, {_limits(config)} → {args.out}")
    progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), console=console, disable=args.no_progress)
    by_steps = config.total_steps is not None  # the bar counts robot-decisions, or iterations
    task = progress.add_task("starting Ray",
                             total=config.total_steps if by_steps else config.iterations)

    def on_iteration(report: IterationReport) -> None:
        progress.update(task, completed=report.robot_steps if by_steps else report.iteration,
                        description=_describe(report))
        if args.no_progress:
            console.print(_describe(report), highlight=False)

    try:
        with progress:
            summary = train(config, args.out, address=args.address, num_cpus=args.num_cpus,
                            on_iteration=on_iteration)
    except ClusterTooSmall as error:
        raise cli.UsageError(f"{error} (--num-cpus, or more machines)") from None
    console.print(f"[bold]done[/]: {summary['env_steps']:,} env steps "
                  f"({summary['robot_steps']:,} robot-decisions) in {summary['wall_s']:.0f} s "
                  f"({summary['env_steps_per_s']:.0f} env steps/s); policy {summary['final']}")
    if args.eval_matches > 0:
        summary["evaluation"] = evaluate_script.main([
            "--policy", summary["final"], "--opponent", "baseline",
            "--matches", str(args.eval_matches), "--duration", str(args.eval_duration),
            "--workers", str(args.eval_workers), "--seed", str(args.seed),
            "--vision", args.vision, "--out", str(args.out / "eval"), "--no-gif",
            "--overwrite"])["summary"]  # this run's own evaluation, played again
    return summary


if __name__ == "__main__":
    cli.run(main)
