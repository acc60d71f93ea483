"""Generators seeded as ``numpy.random.default_rng(SeedSequence(entropy))``, for many entropies at once.

numpy's ``SeedSequence`` mixes its entropy in Python-level loops (about 20 µs) and ``PCG64`` seeds from it
(15 µs more); the planner's tables seed one search per (agent, strength, objective), about 150 a step.
:func:`pcg64_states` runs numpy's algorithms (``SeedSequence.mix_entropy`` and ``generate_state``, then
``pcg_setseq_128_srandom_r``) on all the entropies at once, and :func:`seeded` sets one reusable generator to
each state: the same draws as a fresh generator, bit for bit (a test compares them with numpy's own).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

_POOL = 4
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_PCG_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_MASK128 = (1 << 128) - 1


def _hashmix(value: np.ndarray, hash_const: int) -> tuple[np.ndarray, int]:
    value = value ^ np.uint32(hash_const)
    hash_const = (hash_const * _MULT_A) & 0xFFFFFFFF
    value = value * np.uint32(hash_const)
    return value ^ (value >> np.uint32(16)), hash_const


def _mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    result = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
    return result ^ (result >> np.uint32(16))


def pcg64_states(entropies: Sequence[Sequence[int]]) -> list[tuple[int, int]]:
    """(state, inc) of ``PCG64(SeedSequence(e))`` for each entropy ``e`` (equally long sequences of
    non-negative integers; numpy's own seeding where a value needs more than 32 bits)."""
    if not len(entropies):
        return []
    if any(len(e) != len(entropies[0]) for e in entropies):
        raise ValueError("pcg64_states needs entropies of one length")
    big = [any(not 0 <= int(v) <= 0xFFFFFFFF for v in e) for e in entropies]
    if any(big):
        small = [e for e, b in zip(entropies, big) if not b]
        fast = iter(pcg64_states(small))
        return [_numpy_state(e) if b else next(fast) for e, b in zip(entropies, big)]
    words = np.asarray(entropies, dtype=np.uint64).astype(np.uint32)
    n = words.shape[1]
    with np.errstate(over="ignore"):
        h = _INIT_A
        mixer = []
        for i in range(_POOL):
            v, h = _hashmix(words[:, i] if i < n else np.zeros(len(words), np.uint32), h)
            mixer.append(v)
        for src in range(_POOL):
            for dst in range(_POOL):
                if src != dst:
                    v, h = _hashmix(mixer[src], h)
                    mixer[dst] = _mix(mixer[dst], v)
        for src in range(_POOL, n):
            for dst in range(_POOL):
                v, h = _hashmix(words[:, src], h)
                mixer[dst] = _mix(mixer[dst], v)
        h = _INIT_B
        out = []
        for i in range(8):  # generate_state(4, uint64): 8 words drawn cyclically from the pool
            v = mixer[i % _POOL] ^ np.uint32(h)
            h = (h * _MULT_B) & 0xFFFFFFFF
            v = v * np.uint32(h)
            out.append(v ^ (v >> np.uint32(16)))
    state = np.stack(out, axis=1).astype(np.uint64)
    u64 = (state[:, 0::2] | (state[:, 1::2] << np.uint64(32))).tolist()  # little-endian pairs
    seeded = []
    for a, b, c, d in u64:
        initstate, initseq = (a << 64) | b, (c << 64) | d
        inc = ((initseq << 1) | 1) & _MASK128
        s = inc  # state 0, one step: 0 * mult + inc
        s = (s + initstate) & _MASK128
        s = (s * _PCG_MULT + inc) & _MASK128
        seeded.append((s, inc))
    return seeded


def _numpy_state(entropy) -> tuple[int, int]:
    state = np.random.PCG64(np.random.SeedSequence([int(v) for v in entropy])).state["state"]
    return state["state"], state["inc"]


class SeededGenerators:
    """One ``numpy.random.Generator`` set in turn to the states of :func:`pcg64_states`."""

    def __init__(self):
        self.bits = np.random.PCG64()
        self.generator = np.random.Generator(self.bits)

    def seeded(self, state: tuple[int, int]) -> np.random.Generator:
        """The generator, as ``default_rng(SeedSequence(entropy))`` would be fresh (valid until the next call)."""
        self.bits.state = {"bit_generator": "PCG64", "state": {"state": state[0], "inc": state[1]},
                           "has_uint32": 0, "uinteger": 0}
        return self.generator
