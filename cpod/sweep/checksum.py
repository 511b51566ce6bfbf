"""CRC-32 (zlib's) of files that are assembled from pieces.

strides.csv is the workers' CSV pieces, copied one after another by the kernel: each
worker computes its piece's CRC-32 while the text is in its cache, and the parent
combines them (crc32_combine, zlib's algorithm) without reading the text again.  The
manifest records the tables' CRC-32s and sizes, by which a table that a power cut
damaged is told from a finished one.

CRC-32 is the checksum of a polynomial division over GF(2): appending ``n`` bytes to
data of checksum ``a`` multiplies ``a`` by x^(8n) modulo the CRC polynomial, which is
what makes the combination possible in about log2(n) products.
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path

_POLYNOMIAL = 0xEDB88320  # the CRC-32 polynomial, bit-reversed as zlib uses it
_ONE = 1 << 31  # the polynomial 1 (x^0), bit-reversed


def _multiply_mod_p(a: int, b: int) -> int:
    """a(x) b(x) modulo the CRC polynomial (bit-reversed operands, as in zlib)."""
    product = 0
    mask = _ONE
    while a:
        if a & mask:
            product ^= b
            a ^= mask
        mask >>= 1
        b = (b >> 1) ^ _POLYNOMIAL if b & 1 else b >> 1
    return product


def _powers_of_x() -> list[int]:
    """x^(2^k) modulo the polynomial, k = 0 .. 31: they repeat with period 32, since
    x^(2^32) = x modulo CRC-32's polynomial, so k & 31 indexes them (as in zlib)."""
    powers = [_ONE >> 1]  # x^1
    for _ in range(31):
        powers.append(_multiply_mod_p(powers[-1], powers[-1]))
    return powers


_X_TO_2_TO_THE = _powers_of_x()


def crc32_combine(crc_first: int, crc_second: int, length_second: int) -> int:
    """The CRC-32 of two byte strings one after the other, from the CRC-32 of each
    and the second's length: zlib.crc32(a + b) == crc32_combine(zlib.crc32(a),
    zlib.crc32(b), len(b))."""
    if length_second < 0:
        raise ValueError(f"a length cannot be negative, got {length_second}")
    shift = _ONE  # x^(8 * length_second), built from its binary digits
    k = 3  # (8 = 2^3)
    n = length_second
    while n:
        if n & 1:
            shift = _multiply_mod_p(_X_TO_2_TO_THE[k & 31], shift)
        n >>= 1
        k += 1
    return _multiply_mod_p(shift, crc_first) ^ crc_second


def file_crc32(path: Path) -> int:
    """zlib's CRC-32 of a whole file."""
    crc = 0
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            crc = zlib.crc32(block, crc)
    return crc


def crc32_text(crc: int) -> str:
    """A CRC-32 as the manifest records it: eight hexadecimal digits."""
    return f"{crc:08x}"


class AppendedCrc:
    """CRC-32 of a file that another writer only appends to (Parquet's): catch_up()
    takes in what was appended since and returns the CRC-32 so far."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_RDONLY)
        self._done = 0
        self._crc = 0

    def catch_up(self) -> int:
        while block := os.pread(self._fd, 1 << 22, self._done):
            self._crc = zlib.crc32(block, self._crc)
            self._done += len(block)
        return self._crc

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
