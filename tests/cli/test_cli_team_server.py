"""ubot_cli/team_server.py and ubot_cli/sim_field.py as a user runs them: every mistake is one
``error:`` line naming the option, exit 2, before any match or field is made, nothing
written (issue 19). A serial port that cannot be opened is such a mistake, with the
operating system's message, unless --allow-missing-ports is given."""

from __future__ import annotations

import importlib.util
import json
import socket

import pytest

from tests.cli.cli_helpers import assert_usage_error, run_batch, snapshot

if importlib.util.find_spec("serial") is None or importlib.util.find_spec("google.protobuf") \
        is None:
    pytest.skip("needs the field extra (pyserial, protobuf)", allow_module_level=True)

NOT_HERE = "10.255.255.1"  # an IPv4 address no test machine has (TEST-NET-like, private)


def _free_udp() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"127.0.0.1:{s.getsockname()[1]}"


def _ports(a: str = "/nonexistent/blue_0", b: str = "/nonexistent/blue_1") -> list[str]:
    return ["--mode", "field", "--port", f"blue_0={a}", "--port", f"blue_1={b}"]


FIELD = _ports()
# (arguments, words the one line must hold)
TEAM_SERVER_MISTAKES = [
    (["--duration", "0"], ["--duration", "> 0"]),
    (["--duration", "nan"], ["--duration", "finite"]),
    (["--seed", "-1"], ["--seed"]),
    (["--speed", "0"], ["--speed"]),
    (["--mode", "bogus"], ["--mode", "bogus"]),
    (["--team", "red"], ["--team", "red"]),
    (["--policy", "nosuch"], ["--policy", "nosuch", "unknown team"]),
    (["--policy", "missing.zip"], ["--policy", "missing.zip", "no policy file"]),
    (["--opponent", "nosuch"], ["--opponent", "nosuch"]),
    (["--vision", "bogus"], ["--vision", "bogus"]),
    (["--open-timeout", "0"], ["--open-timeout"]),
    (["--baud", "x"], ["--baud"]),
    ([*FIELD, "--baud", "100"], ["--baud", "100", ">= 300"]),
    ([*FIELD, "--speed", "500"], ["--speed", "500", "0.01..100"]),
    (["--mode", "field"], ["field mode needs", "--port blue_0=DEVICE"]),
    (["--mode", "field", "--port", "blue_0"], ["--port blue_0", "AGENT=DEVICE"]),
    (["--mode", "field", "--port", "yellow_0=/x", "--port", "blue_1=/y"],
     ["--port yellow_0=/x", "not a robot of team blue"]),
    (["--mode", "field", "--port", "blue_0=/x", "--port", "blue_0=/y"],
     ["--port blue_0=/y", "already has a port"]),
    ([*FIELD, "--vision-address", "vision.local:10006"], ["--vision-address", "IPv4"]),
    ([*FIELD, "--vision-address", "224.5.23.2:0"], ["--vision-address", "1..65535"]),
    ([*FIELD, "--vision-address", "224.5.23.2:port"], ["--vision-address", "port"]),
    ([*FIELD, "--interface", "lo"], ["--interface", "lo", "IPv4"]),
    ([*FIELD, "--vision-ids", "blue:x"], ["--vision-ids", "colour:id"]),
    ([*FIELD, "--vision-ids", "blue:0,blue:1,yellow:0"], ["--vision-ids", "four robots"]),
    ([*FIELD, "--vision-ids", "blue:0,blue:0,yellow:0,yellow:1"], ["--vision-ids", "twice"]),
    ([*FIELD, "--referee-address", "gc.local:10003"], ["--referee-address", "IPv4"]),
    ([*FIELD, "--referee-address", "224.5.23.1:70000"], ["--referee-address", "1..65535"]),
    ([*FIELD, "--referee-address", "224.5.23.1:gc"], ["--referee-address", "gc"]),
    ([*FIELD, "--referee-address", "224.5.23.2:10006"],
     ["--referee-address", "same as --vision-address"]),
]


@pytest.fixture(scope="module")
def team_server_runs(tmp_path_factory):
    return run_batch("ubot_cli.team_server", [args for args, _ in TEAM_SERVER_MISTAKES],
                     tmp_path_factory.mktemp("team_server"), lambda folder: None)


@pytest.mark.parametrize("index", range(len(TEAM_SERVER_MISTAKES)),
                         ids=[" ".join(a[-2:]) for a, _ in TEAM_SERVER_MISTAKES])
def test_team_server_mistakes_fail_at_once(team_server_runs, index) -> None:
    run, before = team_server_runs[index]
    assert_usage_error(run, *TEAM_SERVER_MISTAKES[index][1], before=before)


def test_a_port_that_does_not_open_fails_with_the_os_message(tool, tmp_path) -> None:
    before = snapshot(tmp_path)
    run = tool("ubot_cli.team_server", *_ports(), "--vision-address", _free_udp())
    assert_usage_error(run, "--port blue_0=/nonexistent/blue_0", "No such file or directory",
                       "--port blue_1=/nonexistent/blue_1", "--allow-missing-ports",
                       before=before)


def test_a_port_that_is_not_a_serial_port_fails_with_the_os_message(tool, tmp_path) -> None:
    before = snapshot(tmp_path)
    run = tool("ubot_cli.team_server", *_ports("/dev/null", "/dev/null"), "--vision-address",
               _free_udp())
    assert_usage_error(run, "--port blue_0=/dev/null", "Inappropriate ioctl", before=before)


def test_a_vision_address_that_cannot_be_bound_fails_with_the_os_message(tool,
                                                                         tmp_path) -> None:
    before = snapshot(tmp_path)
    run = tool("ubot_cli.team_server", *FIELD, "--vision-address", f"{NOT_HERE}:10006")
    assert_usage_error(run, "--vision-address", NOT_HERE, "Cannot assign requested address",
                       before=before)


def test_debug_shows_the_traceback_of_a_mistake(tool) -> None:
    run = tool("ubot_cli.team_server", *_ports(), "--vision-address", _free_udp(), "--debug")
    assert run.returncode == 2 and "Traceback" in run.stderr
    assert run.stderr_lines[-1].startswith("error: --port blue_0=")


@pytest.mark.timeout(60)
def test_missing_ports_allowed_play_on_with_a_warning(tool, tmp_path) -> None:
    before = snapshot(tmp_path)
    run = tool("ubot_cli.team_server", *_ports(), "--vision-address", _free_udp(),
               "--allow-missing-ports", "--duration", "0.2", "--json")
    assert run.returncode == 0, run.stderr
    warnings = [line for line in run.stderr_lines if line.startswith("warning: ")]
    assert len(warnings) == 2 and "No such file or directory" in warnings[0]
    result = json.loads(run.stdout)
    assert not result["ready"] and result["decisions"] == 2
    assert result["stop_commands"] == {"blue_0": 0, "blue_1": 0}  # no port to write to
    assert snapshot(tmp_path) == before


def _sim_field_mistakes(tmp_path):
    (tmp_path / "a_file").write_text("x")
    ports = ["--ports", str(tmp_path / "ports")]
    return [
        ([*ports, "--speed", "0"], ["--speed"]),
        ([*ports, "--speed", "500"], ["--speed", "0.01..100"]),
        ([*ports, "--duration", "-1"], ["--duration"]),
        ([*ports, "--seed", "x"], ["--seed"]),
        ([*ports, "--robots", "blue_0,red_9"], ["--robots", "red_9"]),
        (["--ports", str(tmp_path / "a_file")], ["--ports", "not a folder"]),
        (["--ports", str(tmp_path / "a_file" / "ports")], ["--ports", "not a folder"]),
        ([*ports, "--address", "vision.local"], ["--address", "IPv4"]),
        ([*ports, "--address", "224.5.23.2:99999"], ["--address", "1..65535"]),
        ([*ports, "--interface", "lo"], ["--interface", "IPv4"]),
        ([*ports, "--interface", NOT_HERE], ["--interface", NOT_HERE]),
        ([*ports, "--vision-ids", "nope"], ["--vision-ids", "colour:id"]),
        ([*ports, "--vision-ids", "blue:0"], ["--vision-ids", "four robots"]),
        ([*ports, "--watchdog-ms", "5"], ["--watchdog-ms", "one period"]),
        ([*ports, "--watchdog-ms", "-1"], ["--watchdog-ms"]),
        ([*ports, "--kickoff", "red"], ["--kickoff", "red"]),
        ([*ports, "--vision", "bogus"], ["--vision", "bogus"]),
        ([*ports, "--referee-address", "gc.local"], ["--referee-address", "IPv4"]),
        ([*ports, "--referee-address", "224.5.23.2:10006"],
         ["--referee-address", "same as --address"]),
    ]


SIM_FIELD_CASES = 19


@pytest.mark.parametrize("case", range(SIM_FIELD_CASES))
def test_sim_field_mistakes_fail_at_once(tool, tmp_path, case) -> None:
    mistakes = _sim_field_mistakes(tmp_path)
    assert len(mistakes) == SIM_FIELD_CASES
    args, words = mistakes[case]
    before = snapshot(tmp_path)
    assert_usage_error(tool("ubot_cli.sim_field", *args), *words, before=before)
    assert not (tmp_path / "ports").exists()
