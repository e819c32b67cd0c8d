"""Play a 2v2 U-bot match between two team policies; live score, a video at the end.

    python -m ubot_cli.play                              # trained vs baseline, 120 s, seed 0
    python -m ubot_cli.play --yellow still --seed 3 --vision lab --duration 60
    python -m ubot_cli.play --headless --video out/match.gif

Every robot runs its own firmware behind its own Bluetooth link, and the team
policies see only delayed vision and status packets. The match is shown in a
window when a display is available (``--headless`` never opens one), the score
is printed as it changes, and the match is written as an MP4 (or a GIF, by the
``--video`` suffix) at the end.
"""

from __future__ import annotations

import inspect
import os
import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from agents.registry import TEAM_NAMES, make_team, modules_needed
from agents.team import TeamPolicy, play_match
from controllers.param_checks import ParameterError
from ubot_cli import cli
from ubot_env.params import WorldParams
from ubot_env.referee import MatchRules
from ubot_env.soccer import UbotSoccer2v2
from ubot_env.video import VIDEO_SUFFIXES, video_problem, write_video
from ubot_env.vision import VISION_PROFILES

PPM_RANGE = (10.0, 200.0)  # px/m; below, the robots' ids do not fit; above, 120 s of frames
# held for the video pass 5 GB
MAX_SPEED = 100.0  # playback speed; beyond it a 120 s match is gone in a blink


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _decision_s() -> float:
    """The env's decision period, s, as ``UbotSoccer2v2()`` has it (known before building it)."""
    ticks = inspect.signature(UbotSoccer2v2).parameters["decision_ticks"].default
    return ticks * WorldParams().timing.tick_ms / 1000.0


def _team(parser: cli.ArgumentParser, option: str, name: str) -> TeamPolicy:
    """The team ``name`` names, or one line naming ``option`` if it names none."""
    try:
        return make_team(name)
    except (ValueError, OSError) as error:
        parser.error(f"{option}: {error}")
    except Exception as error:  # a policy file that is not one (a shipped name failing is a bug)
        if name in TEAM_NAMES:
            raise
        parser.error(f"{option}: cannot load {name!r} as a policy: "
                     f"{type(error).__name__}: {error}")


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    teams = (f"{', '.join(TEAM_NAMES)}, a trained policy file (.zip) or an RLlib checkpoint "
             f"folder")
    parser.add_argument("--blue", default="trained",
                        help=f"blue's policy: {teams} (default: the shipped trained policy)")
    parser.add_argument("--yellow", default="baseline", help=f"yellow's policy: {teams}")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--robot", type=cli.robot_file, help=cli.ROBOT_HELP)
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES),
                        help="ssl: 35-45 ms; lab: the paper's 0.5-1 s late frames")
    parser.add_argument("--duration", type=cli.positive_float, default=120.0,
                        help="match time, s")
    parser.add_argument("--headless", action="store_true", help="never open a window")
    parser.add_argument("--video", type=Path, default=Path("out/match.mp4"),
                        help=f"{' or '.join(VIDEO_SUFFIXES)}; written at the end")
    parser.add_argument("--no-video", action="store_true")
    parser.add_argument("--video-fps", type=cli.positive_float, default=10.0,
                        help="frames per second of match time kept in the video (at most one "
                             "a decision)")
    parser.add_argument("--speed", type=cli.positive_float, default=1.0,
                        help=f"video playback speed (2: twice real time; at most {MAX_SPEED:g})")
    parser.add_argument("--ppm", type=cli.positive_float, default=80.0,
                        help=f"video pixels per metre ({PPM_RANGE[0]:g}..{PPM_RANGE[1]:g})")
    args = parser.parse_args(argv)

    # Every check before the env is built or the match runs; first, what is not installed.
    needs = {module: f"{option} {name}" for option, name in (("--blue", args.blue),
             ("--yellow", args.yellow)) for module in modules_needed(name)}
    if not args.no_video and args.video.suffix.lower() == ".mp4":
        needs["imageio_ffmpeg"] = f"--video {args.video}"
    cli.require(needs)
    decision_s = _decision_s()
    if args.video_fps * decision_s > 1.0 + 1e-9:
        parser.error(f"--video-fps: at most {1.0 / decision_s:g} (one frame a decision; got "
                     f"{args.video_fps:g})")
    keep_every = max(1, round(1.0 / (args.video_fps * decision_s)))
    playback_fps = args.speed / (keep_every * decision_s)  # what is kept, not what was asked
    if not PPM_RANGE[0] <= args.ppm <= PPM_RANGE[1]:
        parser.error(f"--ppm: must be in {PPM_RANGE[0]:g}..{PPM_RANGE[1]:g} pixels per metre "
                     f"(got {args.ppm:g})")
    if args.speed > MAX_SPEED:
        parser.error(f"--speed: at most {MAX_SPEED:g} (got {args.speed:g})")
    record = not args.no_video
    if record:
        cli.check_output_file(parser, "--video", args.video, suffixes=VIDEO_SUFFIXES)
        problem = video_problem(args.video, playback_fps)
        if problem:
            parser.error(f"--video: {problem}")
    try:
        rules = MatchRules(duration_s=args.duration)
        rules.ticks(rules.duration_s, WorldParams().timing.tick_ms, "duration_s")
    except ParameterError as error:
        parser.error(f"--duration: {error}")
    blue_team = _team(parser, "--blue", args.blue)
    yellow_team = _team(parser, "--yellow", args.yellow)

    console = Console()
    env = UbotSoccer2v2(rules=rules, vision=args.vision, pixels_per_metre=args.ppm,
                        **({"robots": args.robot} if args.robot else {}))
    viewer = None
    if not args.headless:
        if _has_display():
            from ubot_env.viewer import PygameViewer

            viewer = PygameViewer(f"ubot-soccer: {args.blue} vs {args.yellow}",
                                  env.metadata["render_fps"])
        else:
            console.print("[dim]no display: playing headless (--headless hides this note)[/]")
    assert env.decision_ms == round(decision_s * 1000.0), "the default decision period moved"
    frames = []
    steps = 0
    goals_seen = 0

    progress = Progress(TextColumn("{task.description}"), BarColumn(),
                        TextColumn("{task.completed:>5.1f}/{task.total:.0f} s"),
                        TimeElapsedColumn(), console=console, transient=False)
    task = progress.add_task("blue 0 : 0 yellow", total=args.duration)

    def on_step(env_: UbotSoccer2v2, infos: dict) -> None:
        nonlocal steps, goals_seen
        steps += 1
        info = infos["blue_0"]
        for event in info["events"]:
            if event.kind == "goal":
                goals_seen += 1
                blue, yellow = info["score"]
                progress.console.print(f"{event.time_ms / 1000:6.1f} s  GOAL {event.team:<6}"
                                       f"  blue {blue} : {yellow} yellow")
        blue, yellow = info["score"]
        progress.update(task, completed=info["match_time_s"],
                        description=f"blue {blue} : {yellow} yellow")
        if viewer is not None or (record and steps % keep_every == 0):
            frame = env_.render_frame()
            if viewer is not None and not viewer.closed:
                viewer.show(frame)
            if record and steps % keep_every == 0:
                frames.append(frame)

    start = time.perf_counter()
    try:
        with progress:
            result = play_match(env, blue_team, yellow_team, seed=args.seed, on_step=on_step)
    finally:  # Ctrl-C or SIGTERM too: no window left open
        if viewer is not None:
            viewer.close()
        env.close()
    wall = time.perf_counter() - start
    blue, yellow = result.score
    winner = result.winner or "draw"
    console.print(f"[bold]Final: blue ({args.blue}) {blue} : {yellow} yellow ({args.yellow})"
                  f" — {winner if winner == 'draw' else winner + ' wins'}[/]  "
                  f"({result.match_time_s:.0f} s of match in {wall:.1f} s wall, "
                  f"{result.match_time_s / wall:.0f}× real time with rendering)")
    summary = {"blue": args.blue, "yellow": args.yellow, "seed": args.seed,
               "vision": args.vision, "score": [blue, yellow], "winner": result.winner,
               "match_time_s": result.match_time_s, "wall_s": wall}
    if record and frames:
        path = write_video(args.video, frames, playback_fps)
        console.print(f"video: {path} ({len(frames)} frames)")
        summary["video"] = str(path)
    return summary


if __name__ == "__main__":
    cli.run(main)
