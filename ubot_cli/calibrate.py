"""Calibrate a U-bot: identify its plant from its own link, write its robot file.

    python -m ubot_cli.calibrate --sim --log-out run.csv --robot-out robot.json --plots out/cal
    python -m ubot_cli.calibrate --sim-random 7 --robot-out robot.json   # a hidden robot
    python -m ubot_cli.calibrate --refit run.csv --robot-out robot.json  # no driving
    python -m ubot_cli.calibrate --port /dev/rfcomm0 --vision-address 224.5.23.2:10006 \\
        --log-out run.csv --robot-out robot.json

The experiment (``ubot_env.sysid.experiment``: spins on the spot, straight moves out and
back, link pings) runs through the robot's link and the vision feed only; its time and the
floor it needs are printed before it starts. The log is written as soon as the robot is
done, the robot file only once the fit succeeded; neither replaces a file unless it is
complete (a log never replaces another log). docs/calibration.md, "Calibrate your own
robot", explains it all.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from ubot_cli import cli
from ubot_env.params import RobotParams
from ubot_env.sysid import experiment, fit, log, robot_file
from ubot_env.sysid.experiment import CALIBRATION_PLAN, QUICK_PLAN

PLANS = {"calibration": CALIBRATION_PLAN, "quick": QUICK_PLAN}


def _say(text: str) -> None:
    print(text, flush=True)


def _field_runner(args):
    """A runner on a real robot (or ubot_cli.sim_field) through its serial port and SSL-Vision;
    returns (runner, the things to close)."""
    from fieldlink.clock import ScaledClock
    from fieldlink.field_robot import FieldRobot
    from fieldlink.serial_transport import SerialParams, SerialTransport
    from fieldlink.ssl_vision import VisionIds
    from fieldlink.vision_udp import VisionAddress, VisionReceiver

    clock = ScaledClock(args.speed)
    try:
        transport = SerialTransport(SerialParams(args.port, args.baud))
    except (OSError, ValueError) as error:
        raise cli.UsageError(f"--port {args.port}: cannot open it ({error})") from None
    try:
        receiver = VisionReceiver(VisionAddress.parse(args.vision_address, args.interface),
                                  VisionIds.parse(args.vision_id), clock.now_ms)
    except (OSError, ValueError) as error:
        transport.close()
        raise cli.UsageError(f"--vision-address {args.vision_address}: {error}") from None
    robot = FieldRobot(transport, receiver, clock)
    session = robot.tuning_session()
    runner = experiment.ExperimentRunner(session)
    robot.frame_listeners.append(
        lambda frame: runner.on_frame(frame.capture_ms, frame.arrival_ms,
                                      frame.robots[robot.index]))
    return runner, (transport, receiver)


def _summary(result: fit.FitResult, truth: dict[str, float] | None) -> str:
    lines = [f"{'parameter':22s} {'value':>12s} {'± 95 %':>10s} unit"
             + ("        truth   error" if truth else "")]
    for name, e in result.estimates.items():
        line = f"{name:22s} {e.value:12.5g} {e.ci95:10.2g} {e.unit}"
        if truth and name in truth:
            t = truth[name]
            err = f"{100 * (e.value - t) / t:+7.2f} %" if t else f"{e.value - t:+.2g}"
            line += f"  {t:12.5g} {err}"
        lines.append(line)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(prog="python -m ubot_cli.calibrate",
                                description="Identify a U-bot's plant and write robot.json.")
    robot = parser.add_mutually_exclusive_group()
    robot.add_argument("--sim", action="store_true", help="the default simulated robot "
                       "(the default)")
    robot.add_argument("--sim-random", type=cli.non_negative_int, metavar="SEED",
                       help="a simulated robot drawn from the manufacturing tolerances with "
                       "SEED, hidden from the fit")
    robot.add_argument("--port", help="a real robot's serial port (e.g. /dev/rfcomm0)")
    robot.add_argument("--refit", type=Path, metavar="LOG", help="fit a saved log; drive "
                       "nothing")
    parser.add_argument("--plan", choices=sorted(PLANS), default="calibration")
    parser.add_argument("--vision", choices=("lab", "ssl"), default="ssl",
                        help="the simulated robot's vision profile")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0,
                        help="the simulation's own randomness (link, vision)")
    parser.add_argument("--design", type=Path, help="a robot file of the catalogue design "
                        "whose fixed values the fit takes (default: the U-bot's)")
    parser.add_argument("--log-out", type=Path, help="the run's raw log (.csv), new file")
    parser.add_argument("--robot-out", type=Path, help="the calibrated robot file (.json)")
    parser.add_argument("--plots", type=Path, metavar="DIR", help="data vs fitted model")
    field = parser.add_argument_group("a real robot (or ubot_cli.sim_field)")
    field.add_argument("--baud", type=cli.positive_int, default=115200)
    field.add_argument("--vision-address", default="224.5.23.2:10006")
    field.add_argument("--interface", default="127.0.0.1")
    field.add_argument("--vision-id", default="blue:0", help="the robot's SSL colour:id")
    field.add_argument("--speed", type=cli.positive_float, default=1.0,
                       help="clock speed (a simulated field's --speed)")
    field.add_argument("--ready-timeout", type=cli.positive_float, default=5.0,
                       help="s to wait for the robot's first status packet")
    args = parser.parse_args(argv)

    if args.log_out is not None:
        cli.check_output_file(parser, "--log-out", args.log_out, suffixes=(".csv",))
        if args.log_out.exists():
            parser.error(f"--log-out: {args.log_out} exists; a log is raw data, never "
                         "replaced: choose a new name")
    if args.robot_out is not None:
        cli.check_output_file(parser, "--robot-out", args.robot_out, suffixes=(".json",))
    if args.plots is not None:
        cli.check_output_folder(parser, "--plots", args.plots)
    if args.refit is not None and args.log_out is not None:
        parser.error("--log-out: a refit drives nothing and logs nothing")
    try:
        design = (robot_file.read_robot_file(args.design) if args.design is not None
                  else RobotParams())
    except robot_file.RobotFileError as error:
        raise cli.UsageError(f"--design: {error}") from None
    plan = PLANS[args.plan]

    truth = None
    if args.refit is not None:
        try:
            saved = log.read_log(args.refit)
        except log.LogError as error:
            raise cli.UsageError(f"--refit: {error}") from None
        record, source = saved.record, saved.header.get("source", {})
        _say(f"refitting {args.refit} ({record.plan.experiment_id}, robot "
             f"{source.get('robot', '?')})")
        if source.get("robot") == "sim-random":
            truth = fit.truth_values(experiment.hidden_robot(int(source["seed"]), design))
    else:
        extent = plan.floor_extent(robot_radius=design.radius)
        _say(f"experiment {plan.experiment_id}: {plan.duration:.0f} s on the robot, "
             f"{len(plan.excitations)} excitations; clear floor: a square "
             f"{2 * extent:.2f} m × {2 * extent:.2f} m centred where the robot stands")
        closers = ()
        if args.port is not None:
            runner, closers = _field_runner(args)
            source = {"robot": "serial", "port": args.port, "baud": args.baud,
                      "vision_address": args.vision_address}
            # A real robot: its first status packet within the timeout, or one line.
            timeout_ms = int(args.ready_timeout * 1000)
        else:
            if args.sim_random is not None:
                hidden = experiment.hidden_robot(args.sim_random, design)
                source = {"robot": "sim-random", "seed": args.sim_random}
                truth = fit.truth_values(hidden)
            else:
                hidden = design
                source = {"robot": "sim"}
                truth = fit.truth_values(hidden)
            source.update(vision=args.vision, sim_seed=args.seed)
            _, runner = experiment.sim_robot(hidden, seed=args.seed, vision=args.vision)
            timeout_ms = 1000
        try:
            runner.wait_for_status(timeout_ms)
            record = runner.run(plan, progress=lambda s: _say(f"  {s}"))
        except experiment.TuningLinkError as error:
            who = f"--port {args.port}" if args.port is not None else "the simulated robot"
            raise cli.UsageError(f"{who}: {error}") from None
        finally:
            for c in closers:
                c.close()
        if record.vision:
            xs = [v[2] for v in record.vision]
            ys = [v[3] for v in record.vision]
            _say(f"the robot used {max(xs) - min(xs):.2f} m × {max(ys) - min(ys):.2f} m of "
                 f"floor (its centre, seen by vision)")
        if args.log_out is not None:
            args.log_out.parent.mkdir(parents=True, exist_ok=True)
            cli.write_atomically(args.log_out, log.log_text(record, source))
            _say(f"log: {args.log_out}")

    try:
        result = fit.fit_record(record, design)
    except fit.FitError as error:
        raise cli.UsageError(f"fit: {error}") from None
    _say(_summary(result, truth))
    _say(f"residual {result.residual_rms:.2f} counts per 20 ms period "
         f"({result.iterations} model runs)")
    _say("not identifiable from this experiment (fixed at the design's values):")
    for name, why in fit.NOT_IDENTIFIABLE.items():
        _say(f"  {name}: {why}")
    calibrated = fit.calibrated_robot(result, design)
    if args.plots is not None:
        from ubot_env.sysid.plots import plot_fit

        args.plots.mkdir(parents=True, exist_ok=True)
        metres = 2 * math.pi * design.wheel.radius / design.motor.counts_per_wheel_rev
        plot_fit(result, args.plots / "fit.png", metres)
        _say(f"plot: {args.plots / 'fit.png'}")
    if args.robot_out is not None:
        text = robot_file.robot_file_text(
            calibrated, fit={k: v.as_dict() for k, v in result.estimates.items()},
            measured={"link_latency": result.link_latency.value,
                      "vision_latency": result.vision_latency.value,
                      "residual_counts": result.residual_rms},
            source={**source, "experiment_id": record.plan.experiment_id,
                    "log": str(args.refit or args.log_out or "")})
        robot_file.robot_from_dict(json.loads(text))  # it must read back
        args.robot_out.parent.mkdir(parents=True, exist_ok=True)
        cli.write_atomically(args.robot_out, text)
        _say(f"robot file: {args.robot_out}")


if __name__ == "__main__":
    cli.run(main, sys.argv[1:])
