"""The committed SSL-Vision module is what protoc makes of our .proto (`make proto`)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("grpc_tools", reason="protoc comes with grpcio-tools, in the dev extra")

FIELDLINK = Path(__file__).resolve().parents[2] / "fieldlink"
PROTO = "ssl_vision_wrapper.proto"


def _descriptor(text: str) -> str:
    found = re.search(r"AddSerializedFile\((b'.*?')\)\n", text, re.S)
    assert found, "no serialized descriptor in the module"
    return found.group(1)


def _gencode_version(text: str) -> str:
    return re.search(r"# Protobuf Python Version: (\S+)", text).group(1)


def test_committed_pb2_matches_a_fresh_protoc_run(tmp_path: Path) -> None:
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", f"-I{FIELDLINK}",
                    f"--python_out={tmp_path}", str(FIELDLINK / PROTO)], check=True)
    fresh = (tmp_path / "ssl_vision_wrapper_pb2.py").read_text()
    committed = (FIELDLINK / "ssl_vision_wrapper_pb2.py").read_text()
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
