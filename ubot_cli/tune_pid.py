"""Search the U-bot's PID gains with Optuna over the ``UbotPidTuning`` env, beside classical
baselines (SIMC and Ziegler–Nichols on step-response fits), and report all of them on the
paper's Section 4 protocol.

    python -m ubot_cli.tune_pid                      # 200 trials, 2 workers, all six loops
    python -m ubot_cli.tune_pid --trials 400         # resume the same study, up to 400
    python -m ubot_cli.tune_pid --sampler cmaes --study cma
    python -m ubot_cli.tune_pid --storage postgresql://u:pw@host/db --no-report   # a worker

Writes to --out (default out/tuning/): the study (study.db), the best gains as a file
``FirmwareConfig.from_file`` loads (--gains-out), report.md / report.json, and plots.

On a real robot (its serial port, SSL-Vision; docs/field.md), through the same tuning
session over the link:

    python -m ubot_cli.tune_pid --port /dev/rfcomm0 --apply tuned
    python -m ubot_cli.tune_pid --port /dev/rfcomm0 --identify simc --loops w1,w2,w3
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import multiprocessing
import time
from pathlib import Path

import optuna
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from controllers import FirmwareConfig
from controllers.config import LOOP_NAMES
from controllers.pid import PidGains
from ubot_cli import cli
from ubot_env.shipped import TUNED_GAINS
from ubot_env.tuning import classical as classical_tuning
from ubot_env.tuning import search as tuning_search
from ubot_env.tuning.search import SearchSetup
from ubot_env.vision import VISION_PROFILES


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("wheel", "position", "all"), default="all")
    parser.add_argument("--robot", type=cli.robot_file, help="a robot file (robot.json from "
                        "ubot_cli.calibrate): tune for that robot, exactly as identified "
                        "(default: the U-bot's design)")
    parser.add_argument("--vision", default="lab", choices=sorted(VISION_PROFILES),
                        help="vision profile")
    parser.add_argument("--trials", type=cli.positive_int, default=200,
                        help="finished trials wanted in the study, all workers together (a "
                             "resumed study counts its old ones)")
    parser.add_argument("--workers", type=cli.positive_int, default=2,
                        help="worker processes here")
    parser.add_argument("--seeds", type=cli.positive_int, default=3, help="episodes per trial")
    parser.add_argument("--randomise", action="store_true", help="randomised robot builds")
    parser.add_argument("--no-shaping", action="store_true", help="search the gains only, "
                        "not the firmware's set-point shaping (flashed at boot)")
    parser.add_argument("--sampler", choices=tuning_search.SAMPLERS, default="tpe")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0,
                        help="the samplers' seed")
    parser.add_argument("--out", type=Path, default=Path("out/tuning"))
    parser.add_argument("--storage", help="Optuna storage URL (default: sqlite in --out)")
    parser.add_argument("--study", help="study name (default: ubot-MODE-VISION)")
    parser.add_argument("--gains-out", type=Path, help="best gains file "
                        "(default: OUT/best_gains.json)")
    parser.add_argument("--report-tries", type=cli.positive_int, default=20,
                        help="Section 4 tries")
    parser.add_argument("--report-seed", type=cli.non_negative_int, default=2015)
    parser.add_argument("--validate", type=cli.positive_int, default=8, help="best trials "
                        "scored again on fresh seeds; the best of them is the result")
    parser.add_argument("--validation-seeds", type=cli.positive_int, default=6)
    parser.add_argument("--no-report", action="store_true", help="search only (a worker)")
    field = parser.add_argument_group("a real robot (or ubot_cli.sim_field) over its serial port")
    field.add_argument("--port", help="the robot's serial port: tune it, not the simulator")
    field.add_argument("--baud", type=cli.positive_int, default=115200)
    field.add_argument("--apply", type=Path, help="send these gains (a FirmwareConfig file, or "
                       "'tuned': the searched gains that ship) and read them back")
    field.add_argument("--identify", choices=classical_tuning.RULES, default="simc",
                       help="without --apply: identify the loops by step tests and tune them")
    field.add_argument("--loops", default=",".join(LOOP_NAMES), help="loops to identify")
    field.add_argument("--vision-address", default="224.5.23.2:10006")
    field.add_argument("--interface", default="127.0.0.1")
    field.add_argument("--vision-id", default="blue:0", help="the robot's SSL colour:id")
    field.add_argument("--speed", type=cli.positive_float, default=1.0,
                       help="clock speed (a simulated field's --speed)")
    args = parser.parse_args(argv)
    gains_out = args.gains_out or args.out / ("field_gains.json" if args.port
                                              else "best_gains.json")
    cli.check_output_folder(parser, "--out", args.out)
    cli.check_output_file(parser, "--gains-out", gains_out, suffixes=(".json",))
    if args.port:
        _check_field(parser, args)
        _field(args, gains_out, console=Console())
        return
    if args.sampler == "cmaes" and importlib.util.find_spec("cmaes") is None:
        parser.error("--sampler cmaes: needs the cmaes package (the tune extra); use tpe")
    if args.storage is not None:
        problem = tuning_search.storage_problem(args.storage)
        if problem:
            parser.error(f"--storage: {problem}")
    else:
        args.out.mkdir(parents=True, exist_ok=True)
    storage = args.storage or f"sqlite:///{args.out / 'study.db'}"
    name = args.study or f"ubot-{args.mode}-{args.vision}" + (
        f"-{Path(args.robot).stem}" if args.robot else "")
    setup = SearchSetup(args.mode, args.vision, tuple(range(args.seeds)), args.randomise,
                        not args.no_shaping, robot=args.robot)
    console = Console()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    start = time.perf_counter()

    study = _open_study(parser, args, storage, name, setup)
    args.out.mkdir(parents=True, exist_ok=True)
    setup = SearchSetup.from_attrs(study.user_attrs["setup"])
    if "classical" not in study.user_attrs:
        console.print("identifying the loops' plants over the link (step tests) ...")
        study.set_user_attr("classical", _classical(setup))
    classical = {rule: _gains(g) for rule, g in study.user_attrs["classical"].items()}
    tuning_search.enqueue_baselines(study, setup, {"default": {}, **classical})
    tuning_search.run_waiting(study, setup)
    _search(console, study, storage, name, args)
    search_s = time.perf_counter() - start
    if args.no_report:
        return

    from ubot_env.tuning import (
        report as tuning_report,  # matplotlib: only once there is a report to make
    )

    console.print(f"validating the {args.validate} best trials on "
                  f"{args.validation_seeds} fresh seeds ...")
    chosen, validation, candidates = tuning_search.validated_best(
        study, setup, args.validate, range(1000, 1000 + args.validation_seeds))
    best = tuning_search.trial_gains(chosen)
    gains_out.parent.mkdir(parents=True, exist_ok=True)
    _write_gains(gains_out, best, tuning_search.trial_limits(chosen))
    loaded = FirmwareConfig.from_file(gains_out)
    configs = {"default": FirmwareConfig(),
               **{f"classical ({rule.upper()})": FirmwareConfig().with_gains(**g)
                  for rule, g in classical.items()},
               "searched": loaded}
    console.print(f"running the Section 4 protocol on {len(configs)} gain sets ...")
    robot = setup.make_env().robot if setup.robot else None  # the robot file's, or the design
    results = [tuning_report.section4_result(n, c, v, args.report_tries, args.report_seed,
                                             robot=robot)
               for v in dict.fromkeys((setup.vision, "ssl")) for n, c in configs.items()]
    env = setup.make_env()
    env_costs = {n: tuning_search.evaluate(env, {loop: c.gains.of(loop) for loop in LOOP_NAMES},
                                           setup.seeds, _shaping(c) if setup.shaping else None
                                           )[0] for n, c in configs.items()}
    table = tuning_report.markdown_table(results)
    bound = tuning_report.bound_table(results, robot)
    values = [t.value for t in study.trials if t.value is not None]
    tuning_report.plot_search(values, args.out / "search.png",
                              {n: env_costs[n] for n in configs if n != "searched"})
    tuning_report.plot_step_comparison(configs, args.out / "step_responses_tuned.png",
                                       setup.vision, robot=robot)
    summary = (f"{tuning_search.finished(study)} finished trials in study {name!r} "
               f"({args.sampler}, {setup.mode} mode, {setup.vision} vision, "
               f"{len(setup.seeds)} episodes a trial); this run {search_s:.0f} s to here, "
               f"{time.perf_counter() - start:.0f} s in all")
    picked = (f"The result is trial {chosen.number} (search cost {chosen.value:.3f}), the best "
              f"on {args.validation_seeds} fresh seeds ({validation:.3f}) of the "
              f"{len(candidates)} best trials: " + ", ".join(
                  f"#{n} {c:.3f}" for n, c in candidates.items()) + ".")
    report = "\n\n".join([
        f"# PID tuning report\n\n{summary}\n\n{picked}",
        "## Section 4 (worst of the tries, true poses)\n\n" + table,
        "## Against the physical bound\n\nThe fastest any controller could make the moves on "
        "this robot: the plant alone at full effort in its best direction "
        "(`ubot_env.envelope`). The worst try of each gain set beside it:\n\n" + bound,
        "## Env cost (mean over the search's seeds)\n\n" + "\n".join(
            f"- {n}: {c:.3f}" for n, c in env_costs.items()),
        "## Gains\n\n" + tuning_report.gains_table(configs),
        f"Best gains: `{gains_out}` (`FirmwareConfig.from_file`).",
    ])
    cli.write_atomically(args.out / "report.md", report + "\n")
    cli.write_atomically(args.out / "report.json", json.dumps({
        "study": name, "setup": setup.to_attrs(), "trials": tuning_search.finished(study),
        "chosen_trial": chosen.number, "validation": candidates,
        "env_cost": env_costs,
        "section4": [{"name": r.name, "vision": r.vision, "cost": r.cost, "terms": r.terms,
                      "summary": dataclasses.asdict(r.summary),
                      "meets_paper": r.summary.meets_paper} for r in results],
        "gains": {n: c.to_dict()["gains"] for n, c in configs.items()},
        "limits": {n: _shaping(c) for n, c in configs.items()},
        "bounds": tuning_report.bounds_json(robot),
    }, indent=2))
    print(table)
    print(bound)
    console.print(f"\n{summary}\nwrote {args.out}/report.md, report.json, search.png, "
                  f"step_responses_tuned.png; best gains {gains_out}")


def _open_study(parser: cli.ArgumentParser, args, storage: str, name: str,
                setup: SearchSetup):
    """The study, created or joined; a storage that does not open, or a study that searches
    something else, is the user's mistake (one line naming the option)."""
    from sqlalchemy.exc import SQLAlchemyError

    try:
        return tuning_search.open_study(storage, name, setup, args.sampler, args.seed)
    except SQLAlchemyError as error:
        reason = getattr(error, "orig", None) or error
        parser.error(f"--storage: cannot open {tuning_search.shown_url(storage)}: {reason}")
    except tuning_search.StudyMismatch as error:
        parser.error(f"--study: {error}")


def _check_field(parser: cli.ArgumentParser, args) -> None:
    """Everything a field session needs, before its port is opened."""
    from fieldlink.ssl_vision import VisionIds
    from fieldlink.vision_udp import VisionAddress

    loops = tuple(args.loops.split(","))
    unknown = sorted(set(loops) - set(LOOP_NAMES))
    if unknown:
        parser.error(f"--loops: unknown {', '.join(unknown)}; the loops are "
                     f"{', '.join(LOOP_NAMES)}")
    for option, check in (("--vision-address",
                           lambda: VisionAddress.parse(args.vision_address, args.interface)),
                          ("--vision-id", lambda: VisionIds.parse(args.vision_id))):
        try:
            check()
        except ValueError as error:
            parser.error(f"{option}: {error}")
    if args.apply is not None:
        if str(args.apply) == "tuned" and not args.apply.exists():
            args.apply = TUNED_GAINS
        try:
            FirmwareConfig.from_file(args.apply)
        except (OSError, ValueError) as error:
            parser.error(f"--apply: {args.apply}: {error}")


def _field(args, gains_out: Path, console: Console) -> dict[str, PidGains]:
    """Tune (or load gains onto) one robot through its serial port and the vision feed."""
    from fieldlink.clock import ScaledClock
    from fieldlink.field_robot import FieldRobot
    from fieldlink.serial_transport import SerialParams, SerialTransport
    from fieldlink.ssl_vision import VisionIds
    from fieldlink.vision_udp import VisionAddress, VisionReceiver

    loops = tuple(args.loops.split(","))
    clock = ScaledClock(args.speed)
    with SerialTransport(SerialParams(args.port, args.baud)) as transport, \
            VisionReceiver(VisionAddress.parse(args.vision_address, args.interface),
                           VisionIds.parse(args.vision_id), clock.now_ms) as receiver:
        robot = FieldRobot(transport, receiver, clock)
        if not robot.wait_ready(5000 * args.speed):
            raise SystemExit(f"no status packet and vision of the robot on {args.port} in 5 s")
        session = robot.tuning_session()
        if args.apply:
            loaded = FirmwareConfig.from_file(args.apply).gains
            gains = {loop: loaded.of(loop) for loop in LOOP_NAMES}
            for loop, g in gains.items():
                session.set_gains(loop, g)  # confirmed by the robot's report
            console.print(f"the robot on {args.port} runs the gains of {args.apply}")
            return gains
        console.print(f"identifying {', '.join(loops)} on {args.port} by step tests ...")
        gains, _ = classical_tuning.classical_gains(session, args.identify, loops)
        gains_out.parent.mkdir(parents=True, exist_ok=True)
        _write_gains(gains_out, gains)
        for loop, g in gains.items():
            console.print(f"  {loop}: kp {g.kp:.4g}  ki {g.ki:.4g}  kff {g.kff:.4g}")
        console.print(f"the robot runs them now; written to {gains_out}")
        return gains


def _classical(setup: SearchSetup) -> dict[str, dict]:
    """SIMC and Ziegler–Nichols gains for the loops of the mode, identified on a fresh
    robot over the link (inner loops first)."""
    out = {}
    for rule in classical_tuning.RULES:
        env = setup.make_env()
        env.reset(seed=0)
        gains, _ = classical_tuning.classical_gains(env.session, rule, env.gain_space.loops)
        out[rule] = {loop: dataclasses.asdict(g) for loop, g in gains.items()}
    return out


def _gains(plain: dict[str, dict]) -> dict[str, PidGains]:
    return {loop: PidGains(**g) for loop, g in plain.items()}


def _write_gains(path: Path, gains: dict[str, PidGains],
                 limits: dict[str, float] | None = None) -> None:
    """The gains and any searched set-point shaping: ``FirmwareConfig.from_file`` keeps
    every other default."""
    full = FirmwareConfig().with_gains(**gains).to_dict()["gains"]
    data: dict = {"gains": full}
    if limits:
        data["limits"] = dict(limits)
    cli.write_atomically(path, json.dumps(data, indent=2) + "\n")


def _shaping(config: FirmwareConfig) -> dict[str, float]:
    """The set-point shaping a search may set, as ``config`` has it."""
    from ubot_env.tuning.env import SHAPING_RANGES

    return {name: getattr(config.limits, name) for name in SHAPING_RANGES}


def _search(console: Console, study, storage: str, name: str, args) -> None:
    """Run the workers as processes sharing the study, with a progress bar here."""
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=tuning_search.run_worker,
                               args=(storage, name, args.trials, args.sampler,
                                     args.seed + 1 + k)) for k in range(args.workers)]
    for w in workers:
        w.start()
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("best {task.fields[best]:.3f}"), TimeElapsedColumn())
    with Progress(*columns, console=console) as progress:
        task = progress.add_task(f"{args.workers} workers", total=args.trials,
                                 best=tuning_search.best_value(study))
        while any(w.is_alive() for w in workers):
            time.sleep(1.0)
            progress.update(task, completed=min(tuning_search.finished(study), args.trials),
                            best=tuning_search.best_value(study))
        progress.update(task, completed=min(tuning_search.finished(study), args.trials),
                        best=tuning_search.best_value(study))
    for w in workers:
        w.join()
        if w.exitcode:
            raise SystemExit(f"a worker failed (exit code {w.exitcode})")


if __name__ == "__main__":
    cli.run(main)
