"""Simulated U-bots behind pseudo-terminals and an SSL-Vision feed: a field for
`ubot_cli.team_server --mode field`, and a match SSL tools can watch.

    python -m ubot_cli.sim_field                       # ports in /tmp/ubot, blue's robots
    python -m ubot_cli.sim_field --robots all --speed 2 --vision lab
    python -m ubot_cli.sim_field --address 224.5.23.2:10020 --duration 60

Each robot with a port runs its firmware behind a simulated Bluetooth link ending in a
terminal, ``DIR/<agent>`` (a symlink, as ``/dev/rfcomm0`` names a Bluetooth port); robots
without one hold still. Vision frames go out as SSL-Vision packets when they arrive; the
referee restarts play after goals and balls out, and the score is printed as it changes;
with four robots the referee's decisions go out as SSL game-controller messages too
(``--referee-address``, 224.5.23.1:10003; ``--no-referee`` sends none), so a team server
plays a refereed match.
Runs until Ctrl-C (or ``--duration`` s of simulated time). The robots' firmware has its
command watchdog on (``--watchdog-ms``, 200 ms; 0 for the paper's firmware, which has none).
A mistake in the options is one ``error:`` line and exit status 2, before anything is made.
"""

from __future__ import annotations

from pathlib import Path

from fieldlink.clock import ScaledClock
from fieldlink.game_controller import GameControllerAddress
from fieldlink.simulated_field import FIELD_WATCHDOG_MS, SimulatedField, field_firmware
from fieldlink.ssl_vision import VisionIds
from fieldlink.vision_udp import VisionAddress
from ubot_cli import cli
from ubot_env.referee import MatchRules
from ubot_env.soccer import AGENTS
from ubot_env.vision import VISION_PROFILES


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ports", type=Path, default=Path("/tmp/ubot"),
                        help="directory for the robots' port symlinks")
    parser.add_argument("--robots", default="blue_0,blue_1",
                        help="robots with a port (comma separated, or 'all')")
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES))
    parser.add_argument("--address", default="224.5.23.2:10006",
                        help="where vision goes: SSL-Vision's group (or unicast) and port")
    parser.add_argument("--interface", default="127.0.0.1",
                        help="local address multicast goes out on")
    parser.add_argument("--referee-address", default="224.5.23.1:10003",
                        help="where the game controller's messages go: group (or unicast) "
                        "and port")
    parser.add_argument("--no-referee", action="store_true",
                        help="send no game-controller messages")
    parser.add_argument("--vision-ids", default="blue:0,blue:1,yellow:0,yellow:1")
    parser.add_argument("--kickoff", choices=("blue", "yellow", "random"), default="random")
    parser.add_argument("--speed", type=cli.positive_float, default=1.0,
                        help="simulated time per real time (give the team server the same)")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--duration", type=cli.positive_float,
                        help="stop after this much simulated time, s")
    parser.add_argument("--watchdog-ms", type=cli.non_negative_int, default=FIELD_WATCHDOG_MS,
                        help="the firmware's command watchdog, ms (0: off, as in the paper)")
    args = parser.parse_args(argv)
    wanted = AGENTS if args.robots == "all" else tuple(args.robots.split(","))
    unknown = set(wanted) - set(AGENTS)
    if unknown:
        parser.error(f"--robots {args.robots}: unknown robots {sorted(unknown)}; the robots "
                     f"are {', '.join(AGENTS)} (or 'all')")
    cli.check_output_folder(parser, "--ports", args.ports)
    address = cli.parsed(parser, "--address", args.address, VisionAddress.parse)
    address = cli.parsed(parser, "--interface", args.interface,
                         lambda interface: VisionAddress(address.host, address.port, interface))
    referee = None if args.no_referee else cli.parsed(
        parser, "--referee-address", args.referee_address,
        lambda text: GameControllerAddress.parse(text, address.interface))
    if referee is not None and (referee.host, referee.port) == (address.host, address.port):
        parser.error(f"--referee-address {args.referee_address}: the same as --address "
                     f"(the game controller has its own port)")
    ids = cli.parsed(parser, "--vision-ids", args.vision_ids, VisionIds.parse)
    if len(ids.robots) != len(AGENTS):
        parser.error(f"--vision-ids {args.vision_ids}: name the four robots "
                     f"{', '.join(AGENTS)} (got {len(ids.robots)})")
    try:
        ScaledClock(args.speed)  # the field's clock, made when it runs: its check now
    except ValueError as error:
        parser.error(f"--speed {args.speed:g}: {error}")
    try:
        firmware = field_firmware(args.watchdog_ms or None)
    except ValueError as error:
        parser.error(f"--watchdog-ms {args.watchdog_ms}: {error}")

    def report(event) -> None:
        if event.kind in ("goal", "kickoff"):
            blue, yellow = field.score
            print(f"{event.time_ms / 1000:7.1f} s  {event.kind:8s} {event.team or '':7s} "
                  f"blue {blue} : {yellow} yellow", flush=True)

    try:
        field = SimulatedField([args.ports / a if a in wanted else None for a in AGENTS],
                               vision=args.vision, address=address, ids=ids,
                               firmware=firmware, rules=MatchRules(first_kickoff=args.kickoff),
                               speed=args.speed, seed=args.seed, game_controller=referee)
    except OSError as error:
        raise cli.UsageError(f"cannot set up the field (--ports {args.ports}, --address "
                             f"{args.address} on --interface {args.interface}): "
                             f"{error.strerror or error}") from None
    field.on_event = report
    with field:
        for agent, port in zip(AGENTS, field.ports, strict=True):
            if port is not None:
                print(f"{agent}: {port.path} -> {port.device}")
        watchdog = f"{args.watchdog_ms} ms" if args.watchdog_ms else "off"
        gc = "off" if field.game_controller is None else args.referee_address
        print(f"vision: {args.address} on {args.interface}; referee {gc}; speed "
              f"{args.speed}x; firmware watchdog {watchdog}", flush=True)
        for event in field.events:
            report(event)
        try:
            field.run(args.duration)
        except KeyboardInterrupt:
            pass
        blue, yellow = field.score
        print(f"{field.match_ms / 1000:.1f} s simulated: blue {blue} : {yellow} yellow; "
              f"{field.frames_published} vision frames; at most {field.max_lag_ms} ms behind")


if __name__ == "__main__":
    cli.run(main)
