"""scripts/team_server.py and scripts/sim_field.py end to end: a short match in the simulator,
and one where the team server talks to simulated robots through pseudo-terminals and the
SSL-Vision feed over UDP, as it would to real robots."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

if importlib.util.find_spec("serial") is None or importlib.util.find_spec("google.protobuf") \
        is None:
    pytest.skip("needs the field extra (pyserial, protobuf)", allow_module_level=True)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fieldlink"))
from field_helpers import loopback_vision_address  # noqa: E402

from fieldlink.sim_field import SimulatedField  # noqa: E402
from scripts import sim_field, team_server  # noqa: E402
from ubot_env.match import MatchRules  # noqa: E402


def test_sim_mode_plays_a_match_in_process(capsys) -> None:
    result = team_server.main(["--mode", "sim", "--policy", "baseline", "--opponent", "still",
                               "--duration", "2", "--seed", "1"])
    assert result["mode"] == "sim" and result["match_time_s"] == 2.0
    assert result["goals_against"] == 0
    assert "blue" in capsys.readouterr().out


def test_field_mode_needs_both_ports() -> None:
    with pytest.raises(SystemExit):
        team_server.main(["--mode", "field", "--port", "blue_0=/dev/null"])


@pytest.mark.timeout(60)
def test_a_short_match_over_ptys_and_udp(tmp_path) -> None:
    address = loopback_vision_address()
    ports = [tmp_path / "blue_0", tmp_path / "blue_1", None, None]  # yellow: no team server
    field = SimulatedField(ports, address=address, rules=MatchRules(first_kickoff="blue"),
                           seed=0)
    start = field.arena.world.robot_poses().copy()
    with field:
        field.start()
        seconds = 3.0
        result = team_server.main([
            "--mode", "field", "--team", "blue", "--policy", "baseline", "--duration",
            str(seconds), "--port", f"blue_0={ports[0]}", "--port", f"blue_1={ports[1]}",
            "--vision-address", f"{address.host}:{address.port}",
            "--interface", address.interface, "--json"])
        field.stop()
        moved = np.hypot(*(field.arena.world.robot_poses()[:2, :2] - start[:2, :2]).T)
        ball = field.arena.world.ball_state()
    assert result["ready"] and result["match_ms"] >= seconds * 1000
    assert result["decisions"] == 30 and result["late_decisions"] <= 2
    assert result["vision_frames"] > 0.8 * 60 * seconds  # 60 fps, a few dropped by the profile
    assert result["vision"]["bad"] == 0 and result["vision"]["geometry"]
    for agent, row in result["robots"].items():
        assert row["commands_sent"] > 0.9 * 60 * seconds, agent  # 60 commands a second
        assert row["statuses"] > 0.8 * 50 * seconds, agent  # a status packet each 20 ms
        assert row["frames_dropped"] == {} and row["junk_bytes"] == 0, agent
        assert row["transport"]["bytes_dropped"] == 0, agent
        assert row["transport"]["reconnects"] == 0, agent
    for firmware, row in zip(field.arena.firmwares[:2], result["robots"].values(), strict=True):
        assert firmware.counters.frames_dropped == {}  # every command arrived whole
        if field.score == (0, 0):  # (a goal reboots the robots: their counts start again)
            assert firmware.counters.frames_ok["command"] >= row["commands_sent"] - 2
    # The baseline played: blue's attacker went for the ball, which moved (or went in).
    assert moved[0] > 0.2 or field.score[0] > 0
    assert np.hypot(ball[0], ball[1]) > 0.1 or field.score[0] > 0
    assert field.max_lag_ms < 100


def test_sim_field_script_runs_and_reports(tmp_path, capsys) -> None:
    address = loopback_vision_address()
    sim_field.main(["--ports", str(tmp_path), "--duration", "0.3", "--kickoff", "blue",
                    "--address", f"{address.host}:{address.port}"])
    out = capsys.readouterr().out
    assert f"blue_0: {tmp_path / 'blue_0'} -> /dev/pts/" in out
    assert "kickoff  blue" in out and "0.3 s simulated: blue 0 : 0 yellow" in out
    assert not (tmp_path / "blue_0").exists()  # the ports go with the field
