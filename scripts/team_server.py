"""Run a team policy as a team server: in the simulator, or on a field through serial ports
and SSL-Vision, by the same team-server code.

    python -m scripts.team_server --mode sim --policy baseline --opponent still --duration 60
    python -m scripts.team_server --mode field --team blue --policy baseline \\
        --port blue_0=/dev/rfcomm0 --port blue_1=/dev/rfcomm1 --duration 300
    python -m scripts.team_server --mode field --port blue_0=/tmp/ubot/blue_0 \\
        --port blue_1=/tmp/ubot/blue_1          # against `python -m scripts.sim_field`

``sim`` plays a whole match in-process (``UbotSoccer2v2``: both teams, the referee).
``field`` drives this team's two robots: a ``RobotClient`` per serial port, the vision
feed from SSL-Vision's multicast group (224.5.23.2:10006 by default), the wall clock; the
policy sees the env's observations and its actions go out as the env's would. The
``--policy`` is any name ``agents.team.make_team`` knows. docs/field.md has the details.
"""

from __future__ import annotations

import argparse
import json
from contextlib import ExitStack

from agents.team import TeamSpec, make_team, play_match
from ubot_env.match import TEAMS, MatchRules
from ubot_env.vision import VISION_PROFILES


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("sim", "field"), default="sim")
    parser.add_argument("--team", choices=TEAMS, default="blue", help="the team this server is")
    parser.add_argument("--policy", default="baseline", help="anything agents.team.make_team "
                        "takes: baseline, still, random, or a trained policy's file")
    parser.add_argument("--opponent", default="still", help="sim mode: the other team's policy")
    parser.add_argument("--duration", type=float, default=120.0, help="match time, s")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES),
                        help="sim mode: the vision profile")
    parser.add_argument("--port", action="append", default=[], metavar="AGENT=DEVICE",
                        help="field mode: a robot's serial port, e.g. blue_0=/dev/rfcomm0 "
                        "(both robots of the team)")
    parser.add_argument("--baud", type=int, default=115200)
    parser.add_argument("--vision-address", default="224.5.23.2:10006",
                        help="field mode: SSL-Vision's group (or a unicast address) and port")
    parser.add_argument("--interface", default="127.0.0.1", help="field mode: the local "
                        "address to join the vision group on (the vision network's card)")
    parser.add_argument("--vision-ids", default="blue:0,blue:1,yellow:0,yellow:1",
                        help="SSL colour:id of blue_0, blue_1, yellow_0, yellow_1")
    parser.add_argument("--turned", action="store_true", help="field mode: blue defends "
                        "SSL's positive half (our world frame is SSL's turned by π)")
    parser.add_argument("--speed", type=float, default=1.0, help="field mode: clock speed; "
                        "the same as a simulated field's --speed (1 on a real field)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    result = _sim(args) if args.mode == "sim" else _field(args, parser)
    print(json.dumps(result, indent=2) if args.json else _summary(result))
    return result


def _sim(args) -> dict:
    from ubot_env.soccer import UbotSoccer2v2

    env = UbotSoccer2v2(rules=MatchRules(duration_s=args.duration), vision=args.vision)
    ours, theirs = make_team(args.policy), make_team(args.opponent)
    blue, yellow = (ours, theirs) if args.team == "blue" else (theirs, ours)
    match = play_match(env, blue, yellow, seed=args.seed)
    return {"mode": "sim", "team": args.team, "score": list(match.score),
            "goals_for": match.goals_for(args.team),
            "goals_against": match.goals_against(args.team),
            "match_time_s": match.match_time_s}


def _field(args, parser: argparse.ArgumentParser) -> dict:
    from fieldlink.clock import ScaledClock
    from fieldlink.field_team import FieldTeamServer, hold_in_place, link_report
    from fieldlink.serial_transport import SerialParams, SerialTransport
    from fieldlink.ssl_vision import VisionIds
    from fieldlink.vision_udp import VisionAddress, VisionReceiver

    ports = dict(item.split("=", 1) for item in args.port if "=" in item)
    agents = (f"{args.team}_0", f"{args.team}_1")
    if set(ports) != set(agents) or len(args.port) != 2:
        parser.error(f"field mode needs --port {agents[0]}=DEVICE --port {agents[1]}=DEVICE")
    clock = ScaledClock(args.speed)
    with ExitStack() as stack:
        transports = [stack.enter_context(SerialTransport(SerialParams(ports[a], args.baud)))
                      for a in agents]
        receiver = stack.enter_context(VisionReceiver(
            VisionAddress.parse(args.vision_address, args.interface),
            VisionIds.parse(args.vision_ids), clock.now_ms, turned=args.turned))
        server = FieldTeamServer(args.team, transports, receiver, clock,
                                 duration_s=args.duration)
        policy = make_team(args.policy)
        policy.reset(TeamSpec(args.team, server.agents, server.codec, server.field,
                              server.decision_ms / 1000.0), args.seed)
        run = server.run(policy.act)
        hold_in_place(server)
        server.service(clock.now_ms())
        clock.sleep_until(clock.now_ms() + 100)
        server.service(clock.now_ms())
        return {"mode": "field", "team": args.team, "match_ms": run.match_ms,
                "ready": run.ready, "ready_ms": run.ready_ms, "decisions": run.decisions,
                "late_decisions": run.late_decisions, "vision_frames": run.frames,
                "vision": {"datagrams": receiver.counters.datagrams,
                           "bad": receiver.counters.bad,
                           "geometry": receiver.geometry is not None},
                "robots": link_report(server)}


def _summary(result: dict) -> str:
    if result["mode"] == "sim":
        blue, yellow = result["score"]
        return (f"{result['match_time_s']:.0f} s: blue {blue} : {yellow} yellow "
                f"({result['team']} is this team server)")
    lines = [f"{result['match_ms'] / 1000:.1f} s on the field as {result['team']}: "
             f"{result['decisions']} decisions ({result['late_decisions']} late), "
             f"{result['vision_frames']} vision frames"]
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
    main()
