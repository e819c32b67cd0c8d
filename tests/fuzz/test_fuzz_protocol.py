"""The atheris protocol fuzz target runs clean for a short while (the CI run of issue 9).
Longer runs: ``python tests/fuzz/fuzz_protocol.py -max_total_time=600``."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("atheris", reason="atheris is in the dev extra (cp311 manylinux wheels only)")

TARGET = Path(__file__).with_name("fuzz_protocol.py")


def test_the_protocol_fuzz_target_finds_no_crash_in_a_short_run(tmp_path: Path) -> None:
    # A fixed seed and run count keep it repeatable and about 2 s long.
    result = subprocess.run(
        [sys.executable, str(TARGET), "-atheris_runs=3000", "-seed=1", "-max_len=1024"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-4000:]
    assert "Done 3000 in" in result.stderr
    assert not list(tmp_path.glob("crash-*"))
