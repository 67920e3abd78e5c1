"""Random draws inside numba kernels from a block of a PCG64 stream's raw 64-bit outputs.

A kernel that took a ``numpy.random.Generator`` made numba compile its Generator support
(``integers`` and ``random`` alone took about 3 s, on every first run after an install,
docs/benchmarks.md section 14) and import it in every process. Here the caller draws the raw
words beforehand (``PCG64.random_raw`` on a copy of the generator's bit generator) and the
kernel reads them through the same formulas as numpy's (and numba's) Generator:

- ``integers(0, n)`` for ``n < 2**32``: Lemire's rejection on the bit generator's 32-bit
  output, which PCG64 takes from the low half of a 64-bit word and keeps the high half for
  the next 32-bit draw (``has_uint32`` and ``uinteger`` of its state); no draw when ``n == 1``;
- ``random()``: the top 53 bits of a 64-bit word times 2**-53.

The stream's state is an int64 array ``[position, has_uint32, uinteger, overflowed]``;
:func:`settle_state` puts the Generator where the same draws would have left it.
"""
from __future__ import annotations

import numba
import numpy as np

_LOW32 = np.uint64(0xFFFFFFFF)
_SHIFT32 = np.uint64(32)
_SHIFT11 = np.uint64(11)


@numba.njit(nogil=True)
def next_uint64(raw, st):
    """The next 64-bit word (0, and the overflow flag set, past the block's end)."""
    if st[0] >= len(raw):
        st[3] = 1
        return np.uint64(0)
    x = raw[st[0]]
    st[0] += 1
    return x


@numba.njit(nogil=True)
def next_uint32(raw, st):
    """PCG64's 32-bit output: the high half of the last word if kept, else a new word's low
    half (its high half kept)."""
    if st[1]:
        st[1] = 0
        return np.uint64(st[2])
    x = next_uint64(raw, st)
    st[1] = 1
    st[2] = np.int64(x >> _SHIFT32)
    return x & _LOW32


@numba.njit(nogil=True)
def integers(raw, st, n):
    """``Generator.integers(0, n)`` for ``1 <= n < 2**32``."""
    if n == 1:
        return np.int64(0)
    excl = np.uint64(n)
    m = next_uint32(raw, st) * excl
    if (m & _LOW32) < excl:
        threshold = (_LOW32 - np.uint64(n - 1)) % excl
        while (m & _LOW32) < threshold:
            m = next_uint32(raw, st) * excl
    return np.int64(m >> _SHIFT32)


@numba.njit(nogil=True)
def random(raw, st):
    """``Generator.random()``."""
    return np.float64(next_uint64(raw, st) >> _SHIFT11) * (1.0 / 9007199254740992.0)


def raw_block(rng, n):
    """``n`` raw words of ``rng``'s stream from where it stands (``rng`` does not move) and the
    state array that reads them."""
    bg = rng.bit_generator
    if type(bg) is not np.random.PCG64:
        raise TypeError(f"the draws follow PCG64's, not {type(bg).__name__}'s")
    copy = np.random.PCG64()
    copy.state = state = bg.state
    st = np.array([0, state["has_uint32"], state["uinteger"], 0], np.int64)
    return copy.random_raw(int(n)), st


def settle_state(rng, st):
    """Move ``rng`` past the words the kernel read, with PCG64's kept half as it left it."""
    bg = rng.bit_generator
    bg.advance(int(st[0]))                  # resets the kept half; set it as the kernel left it
    state = bg.state
    state["has_uint32"], state["uinteger"] = int(st[1]), int(st[2])
    bg.state = state
