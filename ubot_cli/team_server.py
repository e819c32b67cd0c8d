"""Run a team policy as a team server: in the simulator, or on a field through serial ports
and SSL-Vision, by the same team-server code.

    python -m ubot_cli.team_server --mode sim --policy baseline --opponent still --duration 60
    python -m ubot_cli.team_server --mode field --team blue --policy baseline \\
        --port blue_0=/dev/rfcomm0 --port blue_1=/dev/rfcomm1 --duration 300
    python -m ubot_cli.team_server --mode field --port blue_0=/tmp/ubot/blue_0 \\
        --port blue_1=/tmp/ubot/blue_1          # against `python -m ubot_cli.sim_field`

``sim`` plays a whole match in-process (``UbotSoccer2v2``: both teams, the referee).
``field`` drives this team's two robots: a ``RobotClient`` per serial port, the vision
feed from SSL-Vision's multicast group (224.5.23.2:10006 by default), the wall clock; the
policy sees the env's observations and its actions go out as the env's would. The SSL
game controller referees (its Referee messages from 224.5.23.1:10003 by default: HALT,
STOP, kick-offs, free kicks, penalties, ball placement, score, cards); ``--no-referee``
plays without one. The ``--policy`` is any name ``agents.registry.make_team`` knows.
docs/field.md has the details.

Every check (the options, the policy, the vision socket, each serial port) runs before the
match; a mistake is one ``error:`` line and exit status 2 (``ubot_cli/cli.py``). A port that
cannot be opened is such a mistake, with the operating system's message, unless
``--allow-missing-ports`` lets the match go ahead while it keeps trying. However a field
match ends (its time is up, an exception, Ctrl-C, SIGTERM), every robot is told to stop and
hold where it is before the tool exits.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager

from agents.registry import make_team
from agents.team import TeamSpec, play_match
from ubot_cli import cli
from ubot_env.referee import TEAMS, MatchRules
from ubot_env.vision import VISION_PROFILES

OPEN_TIMEOUT_S = 10.0  # s; an rfcomm port can take seconds to open while Bluetooth connects


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("sim", "field"), default="sim")
    parser.add_argument("--team", choices=TEAMS, default="blue", help="the team this server is")
    parser.add_argument("--policy", default="baseline", help="anything agents.registry.make_team "
                        "takes: baseline, still, random, or a trained policy's file")
    parser.add_argument("--opponent", default="still", help="sim mode: the other team's policy")
    parser.add_argument("--duration", type=cli.positive_float, default=120.0,
                        help="match time, s")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES),
                        help="sim mode: the vision profile")
    parser.add_argument("--port", action="append", default=[], metavar="AGENT=DEVICE",
                        help="field mode: a robot's serial port, e.g. blue_0=/dev/rfcomm0 "
                        "(both robots of the team)")
    parser.add_argument("--baud", type=cli.positive_int, default=115200)
    parser.add_argument("--allow-missing-ports", action="store_true", help="field mode: "
                        "play even if a port cannot be opened (it is retried every 0.5 s)")
    parser.add_argument("--open-timeout", type=cli.positive_float, default=OPEN_TIMEOUT_S,
                        help="field mode: the longest to wait for the ports to open, s")
    parser.add_argument("--vision-address", default="224.5.23.2:10006",
                        help="field mode: SSL-Vision's group (or a unicast address) and port")
    parser.add_argument("--interface", default="127.0.0.1", help="field mode: the local "
                        "address to join the vision group on (the vision network's card)")
    parser.add_argument("--vision-ids", default="blue:0,blue:1,yellow:0,yellow:1",
                        help="SSL colour:id of blue_0, blue_1, yellow_0, yellow_1")
    parser.add_argument("--referee-address", default="224.5.23.1:10003", help="field mode: "
                        "the SSL game controller's group (or a unicast address) and port, "
                        "joined on --interface")
    parser.add_argument("--no-referee", action="store_true", help="field mode: play without "
                        "a game controller (the score reads 0-0, no restarts)")
    parser.add_argument("--turned", action="store_true", help="field mode: blue defends "
                        "SSL's positive half (our world frame is SSL's turned by π)")
    parser.add_argument("--speed", type=cli.positive_float, default=1.0, help="field mode: "
                        "clock speed; the same as a simulated field's --speed (1 on a field)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    ours = _policy(parser, "--policy", args.policy)
    if args.mode == "sim":
        result = _sim(args, ours, _policy(parser, "--opponent", args.opponent))
    else:
        result = _field(args, parser, ours)
    print(json.dumps(result, indent=2) if args.json else _summary(result))
    return result


def _policy(parser: cli.ArgumentParser, option: str, name: str):
    try:
        return make_team(name)
    except Exception as error:  # noqa: BLE001 - whatever is wrong with the user's policy
        parser.error(f"{option} {name}: {error}")


def _sim(args, ours, theirs) -> dict:
    from ubot_env.soccer import UbotSoccer2v2

    env = UbotSoccer2v2(rules=MatchRules(duration_s=args.duration), vision=args.vision)
    blue, yellow = (ours, theirs) if args.team == "blue" else (theirs, ours)
    match = play_match(env, blue, yellow, seed=args.seed)
    return {"mode": "sim", "team": args.team, "score": list(match.score),
            "goals_for": match.goals_for(args.team),
            "goals_against": match.goals_against(args.team),
            "match_time_s": match.match_time_s}


def _field_checks(args, parser: cli.ArgumentParser):
    """Every field-mode option checked, before anything is opened."""
    from fieldlink.clock import ScaledClock
    from fieldlink.serial_transport import SerialParams
    from fieldlink.ssl_vision import VisionIds
    from fieldlink.vision_udp import VisionAddress

    agents = (f"{args.team}_0", f"{args.team}_1")
    wanted = f"--port {agents[0]}=DEVICE --port {agents[1]}=DEVICE"
    ports: dict[str, str] = {}
    for item in args.port:
        agent, sign, device = item.partition("=")
        if not sign or not device:
            parser.error(f"--port {item}: expected AGENT=DEVICE (field mode needs {wanted})")
        if agent not in agents:
            parser.error(f"--port {item}: {agent!r} is not a robot of team {args.team} "
                         f"(field mode needs {wanted})")
        if agent in ports:
            parser.error(f"--port {item}: {agent} already has a port ({ports[agent]})")
        ports[agent] = device
    if set(ports) != set(agents):
        parser.error(f"field mode needs {wanted}")
    try:
        params = {a: SerialParams(ports[a], args.baud) for a in agents}
    except ValueError as error:
        parser.error(f"--baud {args.baud}: {error}")
    address = cli.parsed(parser, "--vision-address", args.vision_address, VisionAddress.parse)
    address = cli.parsed(parser, "--interface", args.interface,
                         lambda interface: VisionAddress(address.host, address.port, interface))
    ids = cli.parsed(parser, "--vision-ids", args.vision_ids, VisionIds.parse)
    if len(ids.robots) != 4:
        parser.error(f"--vision-ids {args.vision_ids}: name the four robots blue_0, blue_1, "
                     f"yellow_0, yellow_1 (got {len(ids.robots)})")
    referee = None
    if not args.no_referee:
        from fieldlink.game_controller import GameControllerAddress

        referee = cli.parsed(parser, "--referee-address", args.referee_address,
                             lambda text: GameControllerAddress.parse(text, address.interface))
        if (referee.host, referee.port) == (address.host, address.port):
            parser.error(f"--referee-address {args.referee_address}: the same as "
                         f"--vision-address (the game controller has its own port)")
    try:
        clock = ScaledClock(args.speed)
    except ValueError as error:
        parser.error(f"--speed {args.speed:g}: {error}")
    return agents, params, address, ids, clock, referee


def _open_ports(transports, params, allow_missing: bool, timeout_s: float) -> None:
    """Wait until each port is open or its first attempt failed; a port that failed is a
    user mistake (the OS's message), unless ``allow_missing``: then a warning."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(not t.connected and t.last_error is None
                                              for t in transports.values()):
        time.sleep(0.005)
    problems = [f"--port {agent}={params[agent].port}: "
                + (transport.last_error or f"not open after {timeout_s:g} s")
                for agent, transport in transports.items() if not transport.connected]
    if problems and not allow_missing:
        raise cli.UsageError("; ".join(problems)
                             + " (give --allow-missing-ports to play without it)")
    for problem in problems:
        print(f"warning: {problem}; playing on, retrying every "
              f"{min(p.reconnect_interval for p in params.values()):g} s", file=sys.stderr,
              flush=True)


@contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM wait while the robots are told to stop (a second one would cut the
    stop short); one that came meanwhile is raised afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, lambda signum, _frame: caught.append(signum))
                for sig in held}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        if caught:
            signal.raise_signal(caught[0])


def _field(args, parser: cli.ArgumentParser, policy) -> dict:
    from fieldlink.field_team import FieldTeamServer, link_report
    from fieldlink.serial_transport import SerialTransport
    from fieldlink.vision_udp import VisionReceiver

    agents, params, address, ids, clock, referee = _field_checks(args, parser)
    with ExitStack() as stack:
        try:
            receiver = stack.enter_context(VisionReceiver(address, ids, clock.now_ms,
                                                          turned=args.turned))
        except OSError as error:
            raise cli.UsageError(f"--vision-address {args.vision_address} on --interface "
                                 f"{args.interface}: {error.strerror or error}") from None
        game = None
        if referee is not None:
            from fieldlink.game_commands import RefereedPlay
            from fieldlink.game_controller import GameControllerReceiver

            try:
                game = RefereedPlay(stack.enter_context(GameControllerReceiver(
                    referee, clock.now_ms, turned=args.turned)), args.team)
            except OSError as error:
                raise cli.UsageError(f"--referee-address {args.referee_address} on "
                                     f"--interface {args.interface}: "
                                     f"{error.strerror or error}") from None
        transports = {a: stack.enter_context(SerialTransport(params[a])) for a in agents}
        _open_ports(transports, params, args.allow_missing_ports, args.open_timeout)
        server = FieldTeamServer(args.team, [transports[a] for a in agents], receiver, clock,
                                 duration_s=args.duration, game=game)
        try:
            policy.reset(TeamSpec(args.team, server.agents, server.codec, server.field,
                                  server.decision_ms / 1000.0), args.seed)
            run = server.run(policy.act)
        finally:  # however the match ends: the robots stop and hold
            with _signals_held():
                stopped = server.stop_robots()
        counters = receiver.counters
        return {"mode": "field", "team": args.team, "match_ms": run.match_ms,
                "ready": run.ready, "ready_ms": run.ready_ms, "decisions": run.decisions,
                "late_decisions": run.late_decisions, "vision_frames": run.frames,
                "vision": {"datagrams": counters.datagrams, "bad": counters.bad,
                           "dropped": dict(counters.dropped),
                           "receive_errors": counters.receive_errors,
                           "geometry": receiver.geometry is not None},
                "referee": game.report() if game is not None else None,
                "stop_commands": stopped, "robots": link_report(server)}


def _summary(result: dict) -> str:
    if result["mode"] == "sim":
        blue, yellow = result["score"]
        return (f"{result['match_time_s']:.0f} s: blue {blue} : {yellow} yellow "
                f"({result['team']} is this team server)")
    lines = [f"{result['match_ms'] / 1000:.1f} s on the field as {result['team']}: "
             f"{result['decisions']} decisions ({result['late_decisions']} late), "
             f"{result['vision_frames']} vision frames"]
    vision = result["vision"]
    lines.append(f"  vision: {vision['datagrams']} datagrams, dropped "
                 f"{vision['dropped'] or 'none'}; stop commands written "
                 f"{', '.join(f'{a} x{n}' for a, n in result['stop_commands'].items())}")
    referee = result["referee"]
    if referee is not None:
        blue, yellow = referee["score"]
        lines.append(f"  referee: {referee['datagrams']} datagrams, dropped "
                     f"{referee['dropped'] or 'none'}; commands {referee['commands'] or 'none'}"
                     f"; last {referee['stage']} {referee['command']}, blue {blue} : {yellow} "
                     f"yellow")
        if not referee["heard"]:
            lines.append("  warning: no message from the game controller, so the robots were "
                         "halted (--referee-address? --no-referee to play without one)")
    if not result["ready"]:
        lines.append("  warning: no status packet from every robot, or no vision frame, "
                     "before the match began (ports? vision address and interface?)")
    for agent, row in result["robots"].items():
        transport = row.get("transport", {})
        lines.append(f"  {agent}: {row['commands_sent']} commands "
                     f"({row['commands_skipped_busy']} held back), {row['statuses']} status "
                     f"packets, dropped {row['frames_dropped'] or 'none'}, reconnects "
                     f"{transport.get('reconnects', 0)}")
    return "\n".join(lines)


if __name__ == "__main__":
    cli.run(main)
