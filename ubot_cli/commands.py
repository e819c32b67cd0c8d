"""The console commands a wheel installs (``[project.scripts]`` in pyproject.toml): one per
user-facing tool, each the same as ``python -m ubot_cli.<module>``.

``COMMANDS`` is the table; pyproject.toml names ``ubot_cli.commands:<attribute>`` for each
row, and a test holds the two to each other. Each command imports its tool inside
:func:`ubot_cli.cli.run_module`'s guard, so a tool whose optional extra is not installed says
which one in one line (exit 2) instead of a ``ModuleNotFoundError``. The developers' tools
(``build_native``, ``calibrate_paper``, ``fault_table``, ``bench_physics``, ``bench_arena``,
``bench_env``, ``bench_firmware``, ``bench_sysid``, ``bench_peers``) stay
``python -m ubot_cli.<module>`` only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NoReturn

from ubot_cli import cli

# command -> (tool module in ubot_cli, its entry function, what it does)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "ubot-play": ("play", "main", "a 2v2 match, live score and a video: the main job"),
    "ubot-paper": ("reproduce_paper", "exit_with_status", "the paper's Section 4, reproduced"),
    "ubot-train": ("train_strategy", "main", "train a team policy with SB3 ('train' extra)"),
    "ubot-train-rllib": ("train_rllib", "main", "train with Ray RLlib ('scale' extra)"),
    "ubot-evaluate": ("evaluate", "main", "N seeded matches of two teams, the statistics"),
    "ubot-round-robin": ("round_robin", "main", "every pairing of some teams, a cross table"),
    "ubot-tune": ("tune_pid", "main", "the PID gain search, or a robot's gains ('tune')"),
    "ubot-team-server": ("team_server", "main", "a team server, simulated or on a field"),
    "ubot-sim-field": ("sim_field", "main", "simulated robots behind ptys ('field' extra)"),
    "ubot-bench": ("bench", "main", "the whole stack's benchmark"),
    "ubot-calibrate": ("calibrate", "main", "identify your own robot ('tune' extra)"),
    "ubot-soak": ("soak", "exit_with_status", "many ticks of matches, every tick checked"),
    "ubot-demo-physics": ("demo_physics", "main", "the plant alone, driven open loop, a GIF"),
}


def _command(module: str, function: str) -> Callable[[], NoReturn]:
    def command() -> NoReturn:
        cli.run_module(f"ubot_cli.{module}", function)

    command.__name__ = module
    return command


play = _command(*COMMANDS["ubot-play"][:2])
paper = _command(*COMMANDS["ubot-paper"][:2])
train = _command(*COMMANDS["ubot-train"][:2])
train_rllib = _command(*COMMANDS["ubot-train-rllib"][:2])
evaluate = _command(*COMMANDS["ubot-evaluate"][:2])
round_robin = _command(*COMMANDS["ubot-round-robin"][:2])
tune = _command(*COMMANDS["ubot-tune"][:2])
team_server = _command(*COMMANDS["ubot-team-server"][:2])
sim_field = _command(*COMMANDS["ubot-sim-field"][:2])
bench = _command(*COMMANDS["ubot-bench"][:2])
calibrate = _command(*COMMANDS["ubot-calibrate"][:2])
soak = _command(*COMMANDS["ubot-soak"][:2])
demo_physics = _command(*COMMANDS["ubot-demo-physics"][:2])
