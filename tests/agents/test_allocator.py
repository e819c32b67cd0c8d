"""The learner's allocator setting (agents.allocator): freed memory stays for the next
tensors, only where glibc is and the user has not set it, once a process."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

import agents.allocator as allocator

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason=(
    "keep_freed_memory acts through glibc's mallopt, on Linux only (elsewhere it leaves the "
    "allocator alone, tested below)"))

# Allocate and free eight 1 MB blocks twenty times, as a minibatch's activations come and go,
# and count the page faults the loop takes, before the setting and after it.
FAULTS = textwrap.dedent("""
    import json, resource, numpy as np
    from agents.allocator import keep_freed_memory

    def faults():
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(20):
            blocks = [np.ones(1 << 18, np.float32) for _ in range(8)]
            del blocks
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

    faults()  # numpy's own first use
    default = faults()
    kept = keep_freed_memory()
    faults()  # the heap grows to hold the blocks once
    print(json.dumps({"default": default, "kept": kept, "after": faults()}))
""")


@linux
def test_freed_blocks_are_reused_instead_of_faulted_in_again():
    env = {k: v for k, v in os.environ.items() if k not in allocator.USER_SETTINGS}
    run = subprocess.run([sys.executable, "-c", FAULTS], capture_output=True, text=True,
                         check=True, env=env)
    counts = json.loads(run.stdout)
    assert counts["kept"] is True
    pages = 20 * 8 * (1 << 20) // 4096  # what the loop touches
    assert counts["default"] > pages // 2  # glibc gives the blocks back and faults them in
    assert counts["after"] < pages // 50  # now they stay


@linux
def test_it_applies_once_and_says_so(monkeypatch):
    allocator.keep_freed_memory.cache_clear()
    calls = []
    monkeypatch.setattr(allocator, "_apply", lambda: calls.append(1) or True)
    try:
        assert allocator.keep_freed_memory() is True
        assert allocator.keep_freed_memory() is True
        assert calls == [1]
    finally:
        allocator.keep_freed_memory.cache_clear()  # the next call applies it for real


@pytest.mark.parametrize("name", allocator.USER_SETTINGS)
def test_a_users_own_setting_stands(monkeypatch, name):
    monkeypatch.setenv(name, "65536")
    assert allocator._apply() is False


def test_other_systems_are_left_alone(monkeypatch):
    monkeypatch.setattr(allocator.sys, "platform", "darwin")
    assert allocator._apply() is False
