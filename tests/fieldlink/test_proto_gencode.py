"""The committed SSL-Vision and game-controller modules are what protoc makes of our .protos
(`make proto`)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("grpc_tools", reason="protoc comes with grpcio-tools, in the dev extra")

FIELDLINK = Path(__file__).resolve().parents[2] / "fieldlink"
PROTOS = ("ssl_vision_wrapper", "ssl_gc_referee_message")


def _descriptor(text: str) -> str:
    found = re.search(r"AddSerializedFile\((b'.*?')\)\n", text, re.S)
    assert found, "no serialized descriptor in the module"
    return found.group(1)


def _gencode_version(text: str) -> str:
    return re.search(r"# Protobuf Python Version: (\S+)", text).group(1)


@pytest.mark.parametrize("name", PROTOS)
def test_committed_pb2_matches_a_fresh_protoc_run(tmp_path: Path, name: str) -> None:
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", f"-I{FIELDLINK}",
                    f"--python_out={tmp_path}", str(FIELDLINK / f"{name}.proto")], check=True)
    fresh = (tmp_path / f"{name}_pb2.py").read_text()
    committed = (FIELDLINK / f"{name}_pb2.py").read_text()
    # The messages themselves, whatever protoc made them: run `make proto` if this fails.
    assert _descriptor(fresh) == _descriptor(committed)
    if _gencode_version(fresh) == _gencode_version(committed):
        assert fresh == committed


def test_runtime_accepts_the_committed_gencode() -> None:
    # pyproject's protobuf range starts at the gencode's version: the runtime checks it.
    import google.protobuf

    from fieldlink import ssl_vision_wrapper_pb2

    text = (FIELDLINK / "ssl_vision_wrapper_pb2.py").read_text()
    gencode = tuple(int(v) for v in _gencode_version(text).split("."))
    runtime = tuple(int(v) for v in google.protobuf.__version__.split(".")[:3])
    assert runtime >= gencode and runtime[0] == gencode[0]
    fields = ssl_vision_wrapper_pb2.SSL_WrapperPacket.DESCRIPTOR.fields_by_name
    assert (fields["detection"].number, fields["geometry"].number) == (1, 2)
    assert _gencode_version((FIELDLINK / "ssl_gc_referee_message_pb2.py").read_text()) \
        == _gencode_version(text)  # one protoc for both: one floor in pyproject


def test_referee_numbers_are_the_game_controllers() -> None:
    """Spot checks against upstream's proto/state/ssl_gc_referee_message.proto."""
    from fieldlink import ssl_gc_referee_message_pb2 as pb

    fields = pb.Referee.DESCRIPTOR.fields_by_name
    numbers = {name: fields[name].number for name in (
        "packet_timestamp", "stage", "stage_time_left", "command", "command_counter",
        "command_timestamp", "yellow", "blue", "designated_position",
        "blue_team_on_positive_half", "next_command", "current_action_time_remaining",
        "source_identifier", "status_message")}
    assert numbers == {"packet_timestamp": 1, "stage": 2, "stage_time_left": 3, "command": 4,
                       "command_counter": 5, "command_timestamp": 6, "yellow": 7, "blue": 8,
                       "designated_position": 9, "blue_team_on_positive_half": 10,
                       "next_command": 12, "current_action_time_remaining": 15,
                       "source_identifier": 18, "status_message": 20}
    team = pb.Referee.TeamInfo.DESCRIPTOR.fields_by_name
    assert [team[n].number for n in ("name", "score", "red_cards", "yellow_card_times",
                                      "yellow_cards", "timeouts", "timeout_time",
                                      "goalkeeper", "can_place_ball", "max_allowed_bots")] \
        == [1, 2, 3, 4, 5, 6, 7, 8, 12, 13]
    command = pb.Referee.Command
    assert (command.HALT, command.STOP, command.NORMAL_START, command.FORCE_START,
            command.PREPARE_KICKOFF_YELLOW, command.PREPARE_PENALTY_BLUE,
            command.DIRECT_FREE_BLUE, command.TIMEOUT_YELLOW,
            command.BALL_PLACEMENT_YELLOW, command.BALL_PLACEMENT_BLUE) \
        == (0, 1, 2, 3, 4, 7, 9, 12, 16, 17)
    assert (pb.Referee.Stage.NORMAL_FIRST_HALF, pb.Referee.Stage.POST_GAME) == (1, 13)
