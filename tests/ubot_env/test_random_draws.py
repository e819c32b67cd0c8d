"""integer_draws: numpy's own integers, draw for draw, from the same generator state."""

import numpy as np
import pytest

from ubot_env.random_draws import integer_draws


@pytest.mark.parametrize("kind", [np.random.PCG64, np.random.MT19937, np.random.Philox])
def test_the_same_integers_as_generator_integers(kind):
    ours, theirs = np.random.Generator(kind(7)), np.random.Generator(kind(7))
    draw = integer_draws(ours)
    rng = np.random.default_rng(1)  # picks the ranges and the other draws in between
    for k in range(5000):
        # Small ranges, the links' and vision's (jitter + 1), n = 1 (no draw), and large
        # ones: where rejection bites, the largest 32-bit range, and 64-bit ones.
        n = int(rng.choice([1, 2, 5, 8, 491, 10_001, 3_000_000_000, 2**32 - 1, 2**32, 2**40]))
        assert draw(n) == int(theirs.integers(0, n)), (k, n)
        if k % 5 == 0:  # other draws from the same generator keep it in step
            assert ours.random() == theirs.random()
            assert np.array_equal(ours.standard_normal(3), theirs.standard_normal(3))
    # Both left in the same state, the 32-bit half some bit generators hold back included.
    for _ in range(9):
        assert int(ours.integers(0, 1000)) == int(theirs.integers(0, 1000))
    assert np.array_equal(ours.bit_generator.random_raw(9), theirs.bit_generator.random_raw(9))


@pytest.mark.parametrize("kind", [np.random.PCG64, np.random.MT19937, np.random.Philox])
def test_random_is_generator_random_draw_for_draw(kind):
    """IntegerDraws.random: rng.random()'s double from the same state, interleaved with
    integers and numpy's own draws (the links draw a loss and a jitter per write)."""
    ours, theirs = np.random.Generator(kind(11)), np.random.Generator(kind(11))
    draw = integer_draws(ours)
    for k in range(3000):
        assert draw.random() == theirs.random(), k
        if k % 3 == 0:
            assert draw(21) == int(theirs.integers(0, 21))
        if k % 7 == 0:
            assert np.array_equal(ours.random(4), theirs.random(4))
    assert np.array_equal(ours.bit_generator.random_raw(9), theirs.bit_generator.random_raw(9))


def test_the_draws_call_the_bit_generator_directly_when_compiled_else_through_cffi():
    """With the compiled build, the draws take the bit generator's functions from its
    capsule (ubot_env/bitgen_calls.c), which refuse anything else; in plain Python they go
    through its cffi interface. The tests above check that both give numpy's numbers."""
    import ubot_compiled
    import ubot_env.random_draws as random_draws

    rng = np.random.default_rng(3)
    draw = integer_draws(rng)
    if not ubot_compiled.state().active:
        assert random_draws._capsule_next_uint32 is None
        interface = rng.bit_generator.cffi
        assert draw._next_uint32 is interface.next_uint32 and draw._state is interface.state
        return
    from ubot_env import bitgen_calls

    assert draw._next_uint32 is bitgen_calls.next_uint32
    assert draw._state is not None and type(draw._state).__name__ == "PyCapsule"
    twin = np.random.default_rng(3)
    assert bitgen_calls.next_uint32(rng.bit_generator.capsule) == \
        int(twin.bit_generator.cffi.next_uint32(twin.bit_generator.cffi.state))
    assert bitgen_calls.next_double(rng.bit_generator.capsule) == twin.random()
    for wrong in (None, 3, rng, b"BitGenerator"):
        with pytest.raises((TypeError, ValueError)):
            bitgen_calls.next_uint32(wrong)
        with pytest.raises((TypeError, ValueError)):
            bitgen_calls.next_double(wrong)


def test_the_draw_as_a_method_is_the_call():
    ours, theirs = np.random.default_rng(8), np.random.default_rng(8)
    by_method, by_call = integer_draws(ours), integer_draws(theirs)
    for n in (2, 6, 491, 2**32 - 1, 2**40, 1):
        assert [by_method.integer(n) for _ in range(50)] == [by_call(n) for _ in range(50)]
