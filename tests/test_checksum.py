"""CRC-32 of files assembled from pieces (cpod.sweep.checksum), against zlib's."""

import os
import random
import zlib

import pytest

from cpod.sweep.checksum import AppendedCrc, crc32_combine, crc32_text, file_crc32


def test_combined_crc_is_the_crc_of_the_concatenation():
    rng = random.Random(0)
    for _ in range(500):
        first = rng.randbytes(rng.randrange(0, 200))
        second = rng.randbytes(rng.choice([0, 1, 2, 3, 7, 8, 255, 256, 4097]))
        combined = crc32_combine(zlib.crc32(first), zlib.crc32(second), len(second))
        assert combined == zlib.crc32(first + second)


def test_many_pieces_of_a_long_text_combine_to_its_crc():
    """strides.csv as the parent builds it: a header, then pieces of any size."""
    rng = random.Random(1)
    text = rng.randbytes(3_000_000)
    cuts = sorted(rng.sample(range(1, len(text)), 40))
    crc = 0
    for a, b in zip([0, *cuts], [*cuts, len(text)], strict=True):
        crc = crc32_combine(crc, zlib.crc32(text[a:b]), b - a)
    assert crc == zlib.crc32(text)


@pytest.mark.parametrize("length", [1 << 20, 10**7 + 3])
def test_appending_zeros_matches_zlib_for_long_lengths(length):
    """The shift by x^(8n) for lengths of many binary digits (a zero piece has
    CRC-32 crc32(zeros), so the identity tests the shift alone)."""
    head = b"strides.csv header\n"
    zeros = bytes(length)
    assert crc32_combine(zlib.crc32(head), zlib.crc32(zeros), length) == zlib.crc32(head + zeros)


def test_combining_is_associative_for_lengths_beyond_a_file_in_memory():
    a, b, c = 0x1234ABCD, 0x0BADF00D, 0xFFFFFFFF
    n_b, n_c = 3 << 40, (1 << 45) + 12345
    left = crc32_combine(crc32_combine(a, b, n_b), c, n_c)
    right = crc32_combine(a, crc32_combine(b, c, n_c), n_b + n_c)
    assert left == right


def test_file_crc_and_a_file_followed_as_it_grows(tmp_path):
    path = tmp_path / "grows.bin"
    path.write_bytes(b"")
    follower = AppendedCrc(path)
    written = b""
    try:
        assert follower.catch_up() == 0
        for size in (10, 0, 1 << 20, 3, 70_000):
            piece = os.urandom(size)
            with open(path, "ab") as handle:
                handle.write(piece)
            written += piece
            assert follower.catch_up() == zlib.crc32(written)
    finally:
        follower.close()
        follower.close()  # (again: nothing)
    assert file_crc32(path) == zlib.crc32(written)
    assert crc32_text(zlib.crc32(written)) == f"{zlib.crc32(written):08x}"
    assert crc32_text(5) == "00000005"


def _zlib_combine():
    """zlib's own crc32_combine64, from the C library, where it can be loaded."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("z") or "libz.so.1"
    try:
        combine = ctypes.CDLL(name).crc32_combine64
    except (OSError, AttributeError):
        pytest.skip("zlib's C library is not loadable here")
    combine.restype = ctypes.c_ulong
    combine.argtypes = [ctypes.c_ulong, ctypes.c_ulong, ctypes.c_int64]
    return combine


def test_combination_agrees_with_zlibs_own_for_any_length_up_to_2_to_the_63():
    combine = _zlib_combine()
    rng = random.Random(2)
    lengths = [0, 1, 2, 3, 2**31, 2**32, 2**61, 2**62 + 5, 2**63 - 1]
    lengths += [rng.getrandbits(rng.randrange(1, 64)) for _ in range(500)]
    for length in lengths:
        a, b = rng.getrandbits(32), rng.getrandbits(32)
        assert crc32_combine(a, b, length) == combine(a, b, length), length


def test_a_negative_length_is_refused():
    with pytest.raises(ValueError, match="negative"):
        crc32_combine(1, 2, -1)
