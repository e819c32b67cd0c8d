"""``Generator.integers`` for one small integer at a time, and ``Generator.random`` for one
double, without their per-call overhead.

The links draw a jitter and a loss for every radio write (about nine a tick with four
robots), and ``int(rng.integers(0, n))`` spends over a microsecond there in argument
handling and in numpy's dispatch, far more than the draw. :func:`integer_draws` returns a
function that gives the very same integers from the very same bit-generator state, draw for
draw: numpy takes such an integer (n up to 2**32 - 1) from one 32-bit output of the bit
generator by Lemire's multiply-and-reject method, and so does this, through the bit
generator's public cffi interface; its ``random()`` is the bit generator's ``next_double``,
which is what ``rng.random()`` returns. With the compiled build it calls those two through
``ubot_env.bitgen_calls`` (a C extension: the bit generator's functions from its capsule,
about 30 ns a call where cffi's take 300). It checks once per bit-generator type that it
reproduces numpy, and otherwise (or with neither way to call) just calls ``rng.integers``
and ``rng.random``. The function pickles and deep-copies as the same function of the copied
generator (an env copies exactly, see ``ubot_env.world``).
"""

from __future__ import annotations

import functools
from typing import Any, Final

import numpy as np

try:  # the compiled build's direct calls (ubot_env/bitgen_calls.c, ubot_compiled.build)
    from ubot_env.bitgen_calls import next_double as _capsule_next_double
    from ubot_env.bitgen_calls import next_uint32 as _capsule_next_uint32
except ImportError:  # plain Python, or no build: the bit generator's cffi interface
    _capsule_next_double = _capsule_next_uint32 = None

_U32: Final = 0xFFFFFFFF


def integer_draws(rng: np.random.Generator) -> IntegerDraws:
    """``draw(n)``, equal to ``int(rng.integers(0, n))`` and advancing ``rng`` alike."""
    return IntegerDraws(rng)


def draws_for(draws: IntegerDraws | None, rng: np.random.Generator) -> IntegerDraws:
    """``draws`` while it draws from ``rng``, else new draws from ``rng``: for an owner
    whose generator may be replaced (a reset with another ``rng``), set up once per
    generator."""
    return draws if draws is not None and draws.rng is rng else IntegerDraws(rng)


class IntegerDraws:
    """``integer_draws(rng)``: a callable that pickles as itself for the unpickled ``rng``.

    The draw works through the bit generator's cffi handles, which do not pickle; a copy
    takes its own from the copied generator (whose state, the 32-bit half numpy holds
    back included, travels with it). The draw is the call itself, not a call on to a
    closure: the links make one per radio write."""

    __slots__ = ("rng", "_next_uint32", "_next_double", "_state")

    def __init__(self, rng: np.random.Generator, check: bool = True) -> None:
        """``check=False`` takes the cffi interface untested (``_reproduces_numpy`` does)."""
        self.rng = rng
        self._next_uint32: Any = None  # None: numpy's own rng.integers and rng.random
        self._next_double: Any = None
        self._state: Any = None
        if not check or _reproduces_numpy(type(rng.bit_generator)):
            self._next_uint32, self._next_double, self._state = _calls(rng.bit_generator)

    def random(self) -> float:
        """``rng.random()``: one double in [0, 1), the same one from the same state. numpy
        takes it from the bit generator's ``next_double`` (``random_standard_uniform``), and
        so does this, without the Generator method's argument handling (the links draw one
        per radio write, the camera one per frame)."""
        next_double = self._next_double
        if next_double is None:
            return float(self.rng.random())
        value: float = next_double(self._state)
        return value

    def __call__(self, n: int) -> int:
        return self.integer(n)

    def integer(self, n: int) -> int:
        """The call itself, as a method: compiled callers call it natively, where calling
        the object goes through Python's generic call (three times the draw's cost)."""
        next_uint32 = self._next_uint32
        if next_uint32 is None or not 1 < n <= _U32:
            # Another numpy, or an n numpy draws differently: nothing for n = 1, 64 bits
            # for larger n.
            return int(self.rng.integers(0, n))
        # numpy's buffered_bounded_lemire_uint32 with rng = n - 1.
        state = self._state
        m: int = next_uint32(state) * n
        leftover = m & _U32
        if leftover < n:
            threshold = (_U32 + 1 - n) % n
            while leftover < threshold:
                m = next_uint32(state) * n
                leftover = m & _U32
        return m >> 32

    def __reduce__(self) -> tuple[type[IntegerDraws], tuple[np.random.Generator]]:
        return IntegerDraws, (self.rng,)


def _calls(bit_generator: np.random.BitGenerator) -> tuple[Any, Any, Any]:
    """(next_uint32, next_double, their argument) of ``bit_generator``: the direct calls
    where the compiled build has them, else its cffi interface (ImportError without cffi)."""
    if _capsule_next_uint32 is not None:
        return _capsule_next_uint32, _capsule_next_double, bit_generator.capsule
    interface = bit_generator.cffi
    return interface.next_uint32, interface.next_double, interface.state


@functools.cache
def _reproduces_numpy(kind: type[np.random.BitGenerator]) -> bool:
    """Whether draws through the cffi interface equal numpy's for this bit generator."""
    try:
        ours, theirs = np.random.Generator(kind(20150)), np.random.Generator(kind(20150))
        draw = IntegerDraws(ours, check=False)
    except Exception:  # pragma: no cover - no way to call, or a bit generator without a seed
        return False
    # Small and large ranges, one whose rejection threshold bites, and other draws between.
    for k in range(2000):
        n = (2, 5, 491, 10_001, 3_000_000_000, _U32)[k % 6]
        if draw(n) != int(theirs.integers(0, n)):
            return False  # pragma: no cover
        if k % 7 == 0 and ours.random() != theirs.random():
            return False  # pragma: no cover
        if k % 5 == 0 and draw.random() != theirs.random():
            return False  # pragma: no cover
    # And both generators left in the same state (32-bit halves held back included).
    return (np.array_equal(ours.integers(0, 1000, 9), theirs.integers(0, 1000, 9))
            and np.array_equal(ours.bit_generator.random_raw(9),
                               theirs.bit_generator.random_raw(9)))
