"""Exact moment sums S[a,b,c] = sum x^a y^b z^c, a+b+c <= 4 (docs/MODELS.md).

The same 35 numbers the board accumulates, as Python integers, so a host
replay of a recording can be compared with the board bit for bit. Unlike the
board this has no sample limit (the board refuses sample 65,536).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MOM_COUNT = 35
MAX_N_BOARD = 65535  # the board's (and the C core's) limit, samples
INT16_MIN, INT16_MAX = -32768, 32767


def _canonical_exponents() -> tuple[tuple[int, int, int], ...]:
    """Graded, then by descending power of x, then of y (the order of docs/MODELS.md)."""
    out = []
    for degree in range(5):
        for a in range(degree, -1, -1):
            for b in range(degree - a, -1, -1):
                out.append((a, b, degree - a - b))
    return tuple(out)


EXPONENTS = _canonical_exponents()
"""EXPONENTS[i] = (a, b, c) of sum number i."""

_DEGREE4 = [i for i, e in enumerate(EXPONENTS) if sum(e) == 4]
_LOW = [i for i, e in enumerate(EXPONENTS) if sum(e) < 4]

# Per-chunk bounds that keep every int64 partial sum exact: a degree <= 3
# product is at most 2^45 in magnitude, and the degree-4 products (up to 2^60)
# are split into a 32-bit low half and a signed high half (up to 2^28).
_CHUNK = 1 << 16


@dataclass(frozen=True)
class MomentSums:
    """The 35 exact sums of a set of samples; `sums[i]` has exponents EXPONENTS[i]."""

    n: int
    sums: tuple[int, ...]

    def __add__(self, other: MomentSums) -> MomentSums:
        """Sums of the union of both sample sets (exact, order-free)."""
        return MomentSums(self.n + other.n, tuple(a + b for a, b in zip(self.sums, other.sums)))

    def get(self, a: int, b: int, c: int) -> int:
        """S[a,b,c]."""
        return self.sums[EXPONENTS.index((a, b, c))]


def as_int16_samples(samples: np.ndarray) -> np.ndarray:
    """samples (n x 3) as int64, after checking they are integers in the int16 range."""
    arr = np.asarray(samples)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"samples must be an n x 3 array, got shape {arr.shape}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError("moment sums need integer samples (raw counts)")
    elif arr.dtype.kind not in "iu":
        raise ValueError(f"moment sums need integer samples, got dtype {arr.dtype}")
    if arr.size and (arr.min() < INT16_MIN or arr.max() > INT16_MAX):
        raise ValueError("samples outside the int16 range -32768..32767")
    return arr.astype(np.int64)


def mean_moments(w: np.ndarray) -> np.ndarray:
    """The 35 mean moments E[x^a y^b z^c] of float samples (n x 3), in EXPONENTS order."""
    return np.array([np.mean(w[:, 0] ** a * w[:, 1] ** b * w[:, 2] ** c) for a, b, c in EXPONENTS])


def _products(chunk: np.ndarray) -> np.ndarray:
    """x^a y^b z^c for every sample (rows) and every canonical exponent (columns), int64."""
    powers = [np.ones_like(chunk)]
    for _ in range(4):
        powers.append(powers[-1] * chunk)  # |v|^4 <= 2^60 fits int64
    out = np.empty((len(chunk), MOM_COUNT), dtype=np.int64)
    for i, (a, b, c) in enumerate(EXPONENTS):
        out[:, i] = powers[a][:, 0] * powers[b][:, 1] * powers[c][:, 2]
    return out


def _chunk_sums(chunk: np.ndarray) -> list[int]:
    prod = _products(chunk)
    sums = [0] * MOM_COUNT
    low = prod[:, _LOW].sum(axis=0)
    for i, s in zip(_LOW, low):
        sums[i] = int(s)
    quartic = prod[:, _DEGREE4]
    lo = (quartic & 0xFFFFFFFF).sum(axis=0)  # each < 2^32, sum < 2^48
    hi = (quartic >> 32).sum(axis=0)  # arithmetic shift, each |.| <= 2^28
    for i, h, lw in zip(_DEGREE4, hi, lo):
        sums[i] = (int(h) << 32) + int(lw)
    return sums


def moment_sums(samples: np.ndarray) -> MomentSums:
    """Exact sums of integer samples (n x 3, raw int16 counts), any n."""
    ints = as_int16_samples(samples)
    total = [0] * MOM_COUNT
    for start in range(0, len(ints), _CHUNK):
        for i, s in enumerate(_chunk_sums(ints[start : start + _CHUNK])):
            total[i] += s
    total[0] = len(ints)
    return MomentSums(len(ints), tuple(total))
