"""The shipped training configs (``--config NAME``) load from any working folder into a
valid TrainConfig; a policy file a shipped config starts from is found where it is installed."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")

from agents.training import TrainConfig  # noqa: E402
from ubot_cli import train_strategy  # noqa: E402
from ubot_cli.train_strategy import SHIPPED_CONFIGS  # noqa: E402


@pytest.mark.parametrize("name", sorted(SHIPPED_CONFIGS))
def test_every_shipped_config_is_a_valid_run_from_anywhere(name, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # not the repository: relative paths must not matter
    parser = train_strategy.build_parser()
    args = parser.parse_args(["--config", name])
    changes = train_strategy._changes(args, parser)
    config = TrainConfig.from_dict(changes)
    if config.start_from is not None:
        start = Path(config.start_from)
        assert start.is_absolute() and start.is_file()
        assert start.parent.name == "policies"


def test_the_second_stage_starts_from_the_shipped_checkpoint(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    parser = train_strategy.build_parser()
    changes = train_strategy._changes(parser.parse_args(["--config", "pure_ppo_more"]), parser)
    assert Path(changes["start_from"]).name == "pure_ppo_wip.zip"
    assert changes["learning_rate"] == 5e-5 and changes["eval_matches"] == 40
