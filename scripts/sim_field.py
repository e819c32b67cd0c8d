"""Simulated U-bots behind pseudo-terminals and an SSL-Vision feed: a field for
`scripts.team_server --mode field`, and a match SSL tools can watch.

    python -m scripts.sim_field                       # ports in /tmp/ubot, blue's robots
    python -m scripts.sim_field --robots all --speed 2 --vision lab
    python -m scripts.sim_field --address 224.5.23.2:10020 --duration 60

Each robot with a port runs its firmware behind a simulated Bluetooth link ending in a
terminal, ``DIR/<agent>`` (a symlink, as ``/dev/rfcomm0`` names a Bluetooth port); robots
without one hold still. Vision frames go out as SSL-Vision packets when they arrive; the
referee restarts play after goals and balls out, and the score is printed as it changes.
Runs until Ctrl-C (or ``--duration`` s of simulated time).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fieldlink.sim_field import SimulatedField
from fieldlink.ssl_vision import VisionIds
from fieldlink.vision_udp import VisionAddress
from ubot_env.match import MatchRules
from ubot_env.soccer import AGENTS
from ubot_env.vision import VISION_PROFILES


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ports", type=Path, default=Path("/tmp/ubot"),
                        help="directory for the robots' port symlinks")
    parser.add_argument("--robots", default="blue_0,blue_1",
                        help="robots with a port (comma separated, or 'all')")
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES))
    parser.add_argument("--address", default="224.5.23.2:10006",
                        help="where vision goes: SSL-Vision's group (or unicast) and port")
    parser.add_argument("--interface", default="127.0.0.1",
                        help="local address multicast goes out on")
    parser.add_argument("--vision-ids", default="blue:0,blue:1,yellow:0,yellow:1")
    parser.add_argument("--kickoff", choices=("blue", "yellow", "random"), default="random")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="simulated time per real time (give the team server the same)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, help="stop after this much simulated time, s")
    args = parser.parse_args(argv)
    wanted = AGENTS if args.robots == "all" else tuple(args.robots.split(","))
    unknown = set(wanted) - set(AGENTS)
    if unknown:
        parser.error(f"unknown robots {sorted(unknown)}; the robots are {', '.join(AGENTS)}")

    def report(event) -> None:
        if event.kind in ("goal", "kickoff"):
            blue, yellow = field.score
            print(f"{event.time_ms / 1000:7.1f} s  {event.kind:8s} {event.team or '':7s} "
                  f"blue {blue} : {yellow} yellow", flush=True)

    field = SimulatedField([args.ports / a if a in wanted else None for a in AGENTS],
                           vision=args.vision,
                           address=VisionAddress.parse(args.address, args.interface),
                           ids=VisionIds.parse(args.vision_ids),
                           rules=MatchRules(first_kickoff=args.kickoff), speed=args.speed,
                           seed=args.seed)
    field.on_event = report
    with field:
        for agent, port in zip(AGENTS, field.ports, strict=True):
            if port is not None:
                print(f"{agent}: {port.path} -> {port.device}")
        print(f"vision: {args.address} on {args.interface}; speed {args.speed}x", flush=True)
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
    main()
