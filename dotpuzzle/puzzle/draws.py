"""Random draws inside compiled kernels from a block of a PCG64 stream's raw 64-bit outputs.

The annealing of :mod:`dotpuzzle.puzzle.labels` draws from a ``numpy.random.Generator`` in
its inner loop, which runs compiled (``_labels.pyx``) and cannot call the Generator. Here the
caller draws the raw words beforehand (``PCG64.random_raw`` on a copy of the generator's bit
generator) and the kernel reads them through the same formulas as numpy's Generator
(``_labels.pyx``: ``_integers``, ``_random``; ``_labels.draws`` runs them from Python):

- ``integers(0, n)`` for ``n < 2**32``: Lemire's rejection on the bit generator's 32-bit
  output, which PCG64 takes from the low half of a 64-bit word and keeps the high half for
  the next 32-bit draw (``has_uint32`` and ``uinteger`` of its state); no draw when ``n == 1``;
- ``random()``: the top 53 bits of a 64-bit word times 2**-53.

The stream's state is an int64 array ``[position, has_uint32, uinteger, overflowed]``;
:func:`settle_state` puts the Generator where the same draws would have left it.
"""
from __future__ import annotations

import numpy as np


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
