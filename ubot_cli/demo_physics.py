"""A short physics demo: four U-bots driven open loop, one dribbles and scores. Writes a GIF.

Open loop means motor duties straight from the paper's Eq. 2 with a
feed-forward gain, no firmware: it shows the plant (omni wheels, dribbler,
kicker, ball, walls, goals) on its own.

    python -m ubot_cli.demo_physics [--seconds 4] [--out out/demo_physics.gif]
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from controllers.kinematics import wheel_speeds
from ubot_cli import cli
from ubot_env.field import goal_scored
from ubot_env.render import FieldRenderer
from ubot_env.video import GIF_MAX_FPS, write_video
from ubot_env.world import World

MAX_SECONDS = 60.0  # s; a demo's frames are all held for the GIF


def _open_loop_duties(world: World, robot: int, vf: float, vn: float, omega: float):
    """Duties for robot-frame velocities: Eq. 2, then the wheel's no-load speed per unit duty."""
    rp = world.robot_params[robot]
    # m/s of rim speed at duty 1
    per_duty = rp.motor.no_load_speed(rp.battery.voltage) * rp.wheel.radius
    return [v / per_duty for v in wheel_speeds(vf, vn, omega, rp.wheel_base)]


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=cli.positive_float, default=4.0,
                        help=f"s of simulated time (at most {MAX_SECONDS:g})")
    parser.add_argument("--out", type=Path, default=Path("out/demo_physics.gif"))
    parser.add_argument("--fps", type=cli.int_range(1, int(GIF_MAX_FPS)), default=25,
                        help="GIF frames per second")
    args = parser.parse_args(argv)
    if args.seconds > MAX_SECONDS:
        parser.error(f"--seconds: at most {MAX_SECONDS:g} (got {args.seconds:g}): every frame "
                     f"is held in memory")
    cli.check_output_file(parser, "--out", args.out, suffixes=(".gif",))

    world = World(robots=4)
    f, ball_r = world.params.field, world.params.ball.radius
    world.set_robot_pose(0, 1.2, -0.3, 0.25)
    world.set_ball(*world.ball_at_mouth(0))
    world.set_robot_pose(1, -1.0, 1.0, 0.0)
    world.set_robot_pose(2, -1.5, -1.0, 0.0)
    world.set_robot_pose(3, 0.0, 1.2, -math.pi / 2)
    renderer = FieldRenderer(f, world.params.ball, world.robot_params, pixels_per_metre=90,
                             labels=["B0", "B1", "Y0", "Y1"])

    ticks = int(args.seconds * 1000 / world.params.timing.tick_ms)
    frame_every = max(1, round(1000 / args.fps / world.params.timing.tick_ms))
    frames, trails = [], [[] for _ in range(4)]
    kicked_at = None
    goal_at = None
    start = time.perf_counter()
    for t in range(ticks):
        s = t * world.params.timing.tick_ms / 1000
        world.set_dribbler(0, 1.0 if s < 1.0 else 0.0)
        world.set_duties(0, *_open_loop_duties(world, 0, 0.6 if s < 1.0 else 0.0, 0.0, 0.0))
        if kicked_at is None and s >= 1.0:
            world.fire_kicker(0, 9)
            kicked_at = s
        world.set_duties(1, *_open_loop_duties(world, 1, 0.8, 0.0, 1.6))  # a circle
        world.set_duties(2, *_open_loop_duties(world, 2, 0.0, 0.0, 4.0))  # a spin
        world.set_duties(3, *_open_loop_duties(world, 3, 0.0, 0.9 * math.sin(2 * s), 0.0))
        world.step()
        state = world.state()
        bx, by = state.ball[0], state.ball[1]
        if goal_at is None and goal_scored(f, bx, by, ball_r):
            goal_at = s
        for i in range(4):
            trails[i].append(tuple(state.robot_poses[i, :2]))
        if t % frame_every == 0:
            caption = f"t = {s:4.2f} s   open loop, no firmware"
            if goal_at is not None:
                caption += f"   GOAL at {goal_at:.2f} s"
            frames.append(renderer.draw(state, trails=[tr[-60:] for tr in trails],
                                        caption=caption))
    wall = time.perf_counter() - start
    write_video(args.out, frames, 1000 / (frame_every * world.params.timing.tick_ms))  # as kept
    kick = world.kicks[0] if world.kicks else None
    print(f"simulated {args.seconds:.1f} s in {wall:.2f} s with rendering "
          f"({args.seconds / wall:.0f}× real time)")
    if kick:
        print(f"kick at {kick[0] / 1000:.2f} s: level {kick[2]}, ball speed {kick[3]:.2f} m/s")
    outcome = f"goal at {goal_at:.2f} s" if goal_at is not None else "no goal"
    print(f"{outcome} — wrote {args.out} ({len(frames)} frames)")


if __name__ == "__main__":
    cli.run(main)
