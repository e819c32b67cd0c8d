"""ubot_cli/team_server.py and ubot_cli/sim_field.py end to end: a short match in the simulator,
and one where the team server talks to simulated robots through pseudo-terminals and the
SSL-Vision feed over UDP, as it would to real robots."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.cli.cli_helpers import ctrl_c_reaches_it

if importlib.util.find_spec("serial") is None or importlib.util.find_spec("google.protobuf") \
        is None:
    pytest.skip("needs the field extra (pyserial, protobuf)", allow_module_level=True)

from fieldlink.simulated_field import SimulatedField  # noqa: E402
from tests.fieldlink.field_helpers import (  # noqa: E402
    loopback_referee_address,
    loopback_vision_address,
)
from ubot_cli import sim_field, team_server  # noqa: E402
from ubot_env.referee import MatchRules  # noqa: E402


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
            "--interface", address.interface, "--no-referee", "--json"])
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
    referee = loopback_referee_address()
    sim_field.main(["--ports", str(tmp_path), "--duration", "0.3", "--kickoff", "blue",
                    "--address", f"{address.host}:{address.port}",
                    "--referee-address", f"{referee.host}:{referee.port}"])
    out = capsys.readouterr().out
    assert f"blue_0: {tmp_path / 'blue_0'} -> /dev/pts/" in out
    assert "kickoff  blue" in out and "0.3 s simulated: blue 0 : 0 yellow" in out
    assert not (tmp_path / "blue_0").exists()  # the ports go with the field


@pytest.mark.timeout(90)
def test_a_refereed_match_end_to_end(tmp_path) -> None:
    """issue 20: the simulated field's referee speaks as a game controller; the team server
    follows it: its score, its restarts, and the HALT at the end of the half."""
    address, referee = loopback_vision_address(), loopback_referee_address()
    ports = [tmp_path / "blue_0", tmp_path / "blue_1", None, None]
    # The half is 5 s of match time; the team server plays 12 s from when all have spoken,
    # so the half's HALT reaches it even if the simulated field falls seconds behind on a
    # loaded machine.
    seconds = 12.0
    field = SimulatedField(ports, address=address, seed=0, game_controller=referee,
                           rules=MatchRules(first_kickoff="blue", duration_s=5.0))
    with field:
        field.start()
        result = team_server.main([
            "--mode", "field", "--team", "blue", "--policy", "baseline", "--duration",
            str(seconds), "--port", f"blue_0={ports[0]}", "--port", f"blue_1={ports[1]}",
            "--vision-address", f"{address.host}:{address.port}", "--interface",
            address.interface, "--referee-address", f"{referee.host}:{referee.port}",
            "--json"])
        field.stop()
        issued = [command for _, command in field.game_controller.issued]
    gc = result["referee"]
    print(issued, gc)  # (shown when it fails)
    assert result["ready"] and gc["heard"] and gc["bad"] == 0
    assert gc["score"] == list(field.score)  # the game controller's score is the field's
    assert gc["commands"]["NORMAL_START"] >= 1 and gc["stage"] == "POST_GAME"
    assert gc["command"] == "HALT" and issued[-1] == "HALT"
    assert gc["orders"]["play"] > 0 and gc["orders"]["halt"] > 0
    if field.score != (0, 0):  # a goal: STOP, then (time allowing) yellow's kick-off
        assert "STOP" in gc["commands"]
        if "PREPARE_KICKOFF_YELLOW" in issued[:-1]:
            assert "PREPARE_KICKOFF_YELLOW" in gc["commands"]


# --- issue 19: any datagram, any exit -----------------------------------------------------
class RecordedLink:
    """A robot's end of the simulated radio that keeps every byte the team server sent."""

    def __init__(self, link_end) -> None:
        self.link_end = link_end
        self.to_robot = bytearray()

    def write(self, data: bytes) -> None:
        self.to_robot += data
        self.link_end.write(data)

    def read(self) -> bytes:
        return self.link_end.read()

    def ready(self) -> bool:
        return self.link_end.ready()

    def commands(self) -> list:
        """The command packets in what was sent, in order."""
        from controllers.packets import decode_command

        return [decode_command(b"$" + chunk) for chunk in bytes(self.to_robot).split(b"$")
                if len(chunk) == 36]


def _recorded_field(tmp_path, address, **kwargs):
    ports = [tmp_path / "blue_0", tmp_path / "blue_1", None, None]
    field = SimulatedField(ports, address=address, rules=MatchRules(first_kickoff="blue"),
                           seed=0, **kwargs)
    links = []
    for bridge in field.bridges[:2]:
        bridge.link_end = RecordedLink(bridge.link_end)
        links.append(bridge.link_end)
    return field, ports, links


def _field_args(ports, address, seconds: float) -> list[str]:
    return ["--mode", "field", "--team", "blue", "--policy", "baseline", "--duration",
            str(seconds), "--port", f"blue_0={ports[0]}", "--port", f"blue_1={ports[1]}",
            "--vision-address", f"{address.host}:{address.port}",
            "--interface", address.interface, "--no-referee", "--json"]


def _until_delivered(field, links, timeout_s: float = 5.0) -> None:
    """Let the running field take in what the team server sent last: the commands a link
    recorded reach the firmware a link latency (10-30 ms of field time) later, and a loaded
    machine can stretch that. Returns once every firmware holds its last command's target,
    or after ``timeout_s`` (the assertions then say what is wrong)."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        lasts = [link.commands()[-1] if link.commands() else None for link in links]
        if all(last is not None and np.allclose(
                field.arena.firmwares[i].target,
                (last.target_x, last.target_y, last.target_theta), atol=1e-3)
               for i, last in enumerate(lasts)):
            time.sleep(0.1)  # and nothing more comes
            return
        time.sleep(0.02)


def _assert_told_to_stop(field, links, poses_then=None) -> None:
    """Each robot's last commands are the stop: a target where it is, dribbler off, no kick,
    and no vision (the policy's commands always carry some); its firmware holds it."""
    from controllers.packet_types import KICK_NONE, VALID_BALL, VALID_TARGET

    for i, link in enumerate(links):
        commands = link.commands()
        assert len(commands) > 30, i
        last = commands[-1]
        assert last.validity == VALID_TARGET | VALID_BALL, (i, last)
        assert (last.dribbler, last.kick_force, last.kick_command) == (0, 0, KICK_NONE)
        firmware = field.arena.firmwares[i]
        assert firmware.target == pytest.approx((last.target_x, last.target_y,
                                                 last.target_theta), abs=1e-3)
        if poses_then is not None:  # where it was when the team server went
            assert np.hypot(last.target_x - poses_then[i][0],
                            last.target_y - poses_then[i][1]) < 0.3, i


@pytest.mark.timeout(90)
def test_a_match_plays_on_through_every_bad_datagram(tmp_path) -> None:
    import socket
    import threading
    import time
    from collections import Counter

    from tests.fieldlink.field_helpers import bad_datagrams

    address = loopback_vision_address()
    field, ports, links = _recorded_field(tmp_path, address)
    bad, rounds, sent = bad_datagrams(), 3, []
    stop = threading.Event()

    def inject() -> None:  # one of each class of bad datagram every 0.5 s, three times
        end = time.monotonic() + 20.0
        while not links[0].to_robot:  # the team server is up: its vision socket is bound
            if stop.wait(0.01) or time.monotonic() > end:
                return
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            if address.multicast:
                tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
                tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                              socket.inet_aton(address.interface))
            for _ in range(rounds):
                if stop.wait(0.5):
                    return
                for reason, _, data in bad:
                    tx.sendto(data, (address.host, address.port))
                    sent.append(reason)
                    time.sleep(0.002)

    seconds = 3.0
    with field:
        field.start()
        injector = threading.Thread(target=inject, daemon=True)
        injector.start()
        try:
            result = team_server.main(_field_args(ports, address, seconds))
        finally:
            stop.set()
            injector.join(5)
        _until_delivered(field, links)
        field.stop()
    assert len(sent) == rounds * len(bad)  # all went out while the match was on
    assert result["vision"]["dropped"] == dict(Counter(sent))
    assert result["vision"]["bad"] == len(sent)
    # The match went on as without them.
    assert result["ready"] and result["match_ms"] >= seconds * 1000
    assert result["decisions"] == 30 and result["late_decisions"] <= 2
    assert result["vision_frames"] > 0.8 * 60 * seconds
    for agent, row in result["robots"].items():
        assert row["commands_sent"] > 0.9 * 60 * seconds, agent
        assert row["frames_dropped"] == {}, agent
    assert result["stop_commands"] == {"blue_0": 3, "blue_1": 3}
    _assert_told_to_stop(field, links)


@pytest.mark.timeout(90)
def test_an_exception_mid_match_still_stops_the_robots(tmp_path, monkeypatch) -> None:
    from agents.registry import make_team

    class Crashes:
        """The baseline, until its tenth decision raises."""

        def __init__(self) -> None:
            self.team, self.decisions = make_team("baseline"), 0

        def reset(self, spec, seed=None) -> None:
            self.team.reset(spec, seed)

        def act(self, observations):
            self.decisions += 1
            if self.decisions == 10:
                raise RuntimeError("the policy fell over")
            return self.team.act(observations)

    monkeypatch.setattr(team_server, "make_team", lambda name: Crashes())
    address = loopback_vision_address()
    # The paper's firmware, with no watchdog: only the team server's stop stops it.
    from controllers import FirmwareConfig

    field, ports, links = _recorded_field(tmp_path, address, firmware=FirmwareConfig())
    with field:
        field.start()
        with pytest.raises(RuntimeError, match="fell over"):
            team_server.main(_field_args(ports, address, 10.0))
        poses = field.arena.world.robot_poses().copy()
        _until_delivered(field, links)
        field.stop()
    _assert_told_to_stop(field, links, poses)


@pytest.mark.timeout(120)
@pytest.mark.parametrize(("signum", "status", "said"),
                         [("SIGTERM", 143, "error: stopped (SIGTERM)"),
                          ("SIGINT", 130, "error: interrupted (Ctrl-C)")])
def test_a_killed_team_server_tells_the_robots_to_stop(tmp_path, signum, status,
                                                       said) -> None:
    import os
    import signal
    import subprocess
    import time

    from controllers import FirmwareConfig

    root = Path(__file__).resolve().parents[2]
    address = loopback_vision_address()
    field, ports, links = _recorded_field(tmp_path, address, firmware=FirmwareConfig())
    with field:
        field.start()
        server = subprocess.Popen(
            [sys.executable, "-m", "ubot_cli.team_server", *_field_args(ports, address, 60.0)],
            cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(root)},
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=ctrl_c_reaches_it)
        try:
            deadline = time.monotonic() + 60.0
            while min(len(link.commands()) for link in links) < 90:  # 1.5 s of the match
                assert server.poll() is None and time.monotonic() < deadline
                time.sleep(0.1)
            server.send_signal(getattr(signal, signum))
            _, err = server.communicate(timeout=20)
        finally:
            if server.poll() is None:
                server.kill()
        poses = field.arena.world.robot_poses().copy()
        _until_delivered(field, links)
        field.stop()
    assert server.returncode == status, err
    assert err.strip().splitlines()[-1] == said and "Traceback" not in err
    _assert_told_to_stop(field, links, poses)
