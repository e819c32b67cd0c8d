"""Suite-wide: tests that patch compiled classes run only where they are plain Python;
hypothesis without its per-example deadline."""

import pytest

import ubot_compiled as compiled

try:
    from hypothesis import settings
except ImportError:  # the dev extra brings it; without it, its tests are not collected
    pass
else:
    # hypothesis fails an example that takes over 200 ms by default: a timing test, which
    # a loaded 2-core machine in plain Python on the lowest admitted versions can trip (one
    # link-parser example did, once). Speed is the benchmarks' to check, not the tests'.
    settings.register_profile("ubot", deadline=None)
    settings.load_profile("ubot")


def pytest_collection_modifyitems(config, items):
    state = compiled.state()
    if not state.active:
        return
    skip = pytest.mark.skip(reason=f"patches classes that are {state} here; "
                                   f"`make test-pure` runs it (UBOT_PURE_PYTHON=1)")
    for item in items:
        if item.get_closest_marker("pure_python"):
            item.add_marker(skip)
