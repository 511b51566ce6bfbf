"""The shortest decimal text that reads back as the same float64, compiled.

Writing strides.csv is most of what a sweep adds to the strides' own cost, and most
of that is turning floats into text.  This is Ulf Adams' Ryu algorithm (PLDI 2018,
"Ryu: fast float-to-string conversion"): the decimal interval of reals that round to
the float is computed exactly with 128-bit fixed-point powers of 5, then digits are
removed while the interval still holds a shorter number.  The result is the shortest
digit string that round-trips, and of those the one closest to the float, which is
what Python's repr and Arrow's CSV writer print.

The layout of the text follows Arrow's CSV writer exactly, so that strides.csv is the
file Arrow would write: positional notation for decimal exponents -6 to 9
("0.000015", "1234567890.5", "100"), otherwise "1.5e+10", "1e-7"; "-0"; "inf".

numba has no 128-bit integer, so the 64 x 128-bit products are assembled from 32-bit
halves.  Every constant is a uint64: numba turns a uint64 mixed with a signed integer
into a float64, which would silently lose bits.
"""

from __future__ import annotations

import numpy as np

from cpod.model._jit import compiled

POW5_INV_BITCOUNT = 122
POW5_BITCOUNT = 121
_INV_TABLE_SIZE = 291  # q <= floor(969 log10 2) - 1 = 290 for the largest exponent
_TABLE_SIZE = 326  # i <= 1076 - 751 = 325 for the smallest subnormal


def _split_tables() -> tuple[np.ndarray, np.ndarray]:
    """5**i and 2**k / 5**i as 121- and 122-bit integers, split into (low, high)
    64-bit words; computed exactly with Python's integers."""
    low_mask = (1 << 64) - 1
    pow5 = np.empty((_TABLE_SIZE, 2), np.uint64)
    for i in range(_TABLE_SIZE):
        p = 5**i
        shift = p.bit_length() - POW5_BITCOUNT
        value = p >> shift if shift >= 0 else p << -shift
        pow5[i] = value & low_mask, value >> 64
    pow5_inv = np.empty((_INV_TABLE_SIZE, 2), np.uint64)
    for i in range(_INV_TABLE_SIZE):
        p = 5**i
        value = (1 << (p.bit_length() - 1 + POW5_INV_BITCOUNT)) // p + 1
        pow5_inv[i] = value & low_mask, value >> 64
    return pow5, pow5_inv


POW5_SPLIT, POW5_INV_SPLIT = _split_tables()

_U0 = np.uint64(0)
_U1 = np.uint64(1)
_U2 = np.uint64(2)
_U4 = np.uint64(4)
_U5 = np.uint64(5)
_U10 = np.uint64(10)
_U32 = np.uint64(32)
_U52 = np.uint64(52)
_U48 = np.uint64(48)  # '0'
_U64 = np.uint64(64)
_MASK32 = np.uint64(0xFFFFFFFF)
_POW10 = np.array([10**k for k in range(20)], dtype=np.uint64)
_U100 = np.uint64(100)
_DIGIT_PAIRS = np.frombuffer("".join(f"{k:02d}" for k in range(100)).encode(), np.uint8).copy()
_MANTISSA_MASK = np.uint64((1 << 52) - 1)
_HIDDEN_BIT = np.uint64(1 << 52)
_EXPONENT_MASK = np.uint64(0x7FF)
_SIGN_BIT = np.uint64(1 << 63)


@compiled
def product_128(a: np.uint64, b: np.uint64) -> tuple:
    """(high, low) 64-bit words of the 128-bit product a * b."""
    a_lo = a & _MASK32
    a_hi = a >> _U32
    b_lo = b & _MASK32
    b_hi = b >> _U32
    b00 = a_lo * b_lo
    b01 = a_lo * b_hi
    b10 = a_hi * b_lo
    b11 = a_hi * b_hi
    mid1 = b10 + (b00 >> _U32)
    mid2 = b01 + (mid1 & _MASK32)
    high = b11 + (mid1 >> _U32) + (mid2 >> _U32)
    low = (mid2 << _U32) | (b00 & _MASK32)
    return high, low


@compiled
def mul_shift(m: np.uint64, factor_low: np.uint64, factor_high: np.uint64, j: int) -> np.uint64:
    """(m * factor) >> j for a 128-bit factor, where the result fits 64 bits
    (64 < j < 128)."""
    high0, _ = product_128(m, factor_low)
    high1, low1 = product_128(m, factor_high)
    total = high0 + low1
    if total < high0:
        high1 += _U1
    dist = np.uint64(j - 64)
    return (high1 << (_U64 - dist)) | (total >> dist)


@compiled
def pow5_bits(e: int) -> int:
    """ceil(e log2 5), the bit length of 5**e (1 for e = 0)."""
    if e == 0:
        return 1
    return (e * 23219280 + 10000000 - 1) // 10000000


@compiled
def pow5_factor(value: np.uint64) -> int:
    """The largest p with 5**p dividing value > 0."""
    count = 0
    while value > _U0:
        if value % _U5 != _U0:
            return count
        value //= _U5
        count += 1
    return 0


@compiled
def shortest_decimal(bits: np.uint64) -> tuple:
    """The shortest round-trip decimal of the finite, nonzero float64 with these bits:
    (digits, number of digits, decimal exponent of the first digit), so that the
    float reads back from d.ddd x 10**exponent."""
    ieee_mantissa = bits & _MANTISSA_MASK
    ieee_exponent = int((bits >> _U52) & _EXPONENT_MASK)
    if ieee_exponent == 0:
        e2 = 1 - 1023 - 52 - 2  # two extra bits for the interval's bounds
        m2 = ieee_mantissa
    else:
        e2 = ieee_exponent - 1023 - 52 - 2
        m2 = _HIDDEN_BIT | ieee_mantissa
    accept_bounds = (m2 & _U1) == _U0  # round-half-even reads an even mantissa's bounds
    mv = _U4 * m2
    mm_shift = _U1 if (ieee_mantissa != _U0 or ieee_exponent <= 1) else _U0

    vm_trailing_zeros = False
    vr_trailing_zeros = False
    vp_is_exact = False  # the upper bound is itself the shortest: step inside it
    # The three bounds are (4 m2 + d) * factor >> shift, with a 128-bit factor:
    # 2**k / 5**q for e2 >= 0, else 5**i / 2**k.
    if e2 >= 0:
        q = max(0, (e2 * 3010299) // 10000000 - 1)  # floor(e2 log10 2) - 1
        e10 = q
        shift = -e2 + q + POW5_INV_BITCOUNT + pow5_bits(q) - 1
        lo = POW5_INV_SPLIT[q, 0]
        hi = POW5_INV_SPLIT[q, 1]
        if q <= 21:
            # At most one of mp, mv and mm is a multiple of 5.
            if mv % _U5 == _U0:
                vr_trailing_zeros = pow5_factor(mv) >= q
            elif accept_bounds:
                vm_trailing_zeros = pow5_factor(mv - _U1 - mm_shift) >= q
            else:
                vp_is_exact = pow5_factor(mv + _U2) >= q
    else:
        q = max(0, (-e2 * 6989700) // 10000000 - 1)  # floor(-e2 log10 5) - 1
        e10 = q + e2
        i = -e2 - q
        shift = q - (pow5_bits(i) - POW5_BITCOUNT)
        lo = POW5_SPLIT[i, 0]
        hi = POW5_SPLIT[i, 1]
        if q <= 1:
            vr_trailing_zeros = (~mv & _U1) >= np.uint64(q)
            if accept_bounds:
                vm_trailing_zeros = (~(mv - _U1 - mm_shift) & _U1) >= np.uint64(q)
            else:
                vp_is_exact = True
        elif q < 63:
            vr_trailing_zeros = (mv & ((_U1 << np.uint64(q - 1)) - _U1)) == _U0
    vr = mul_shift(_U4 * m2, lo, hi, shift)
    vp = mul_shift(_U4 * m2 + _U2, lo, hi, shift)
    vm = mul_shift(_U4 * m2 - _U1 - mm_shift, lo, hi, shift)
    if vp_is_exact:
        vp -= _U1

    vp_length = decimal_length(vp)
    exponent = e10 + vp_length - 1
    removed = 0
    last_removed = _U0
    if vm_trailing_zeros or vr_trailing_zeros:
        # The rare general case: the interval's bounds may themselves be exact.
        while vp // _U10 > vm // _U10:
            vm_trailing_zeros &= vm % _U10 == _U0
            vr_trailing_zeros &= last_removed == _U0
            last_removed = vr % _U10
            vr //= _U10
            vp //= _U10
            vm //= _U10
            removed += 1
        if vm_trailing_zeros:
            while vm % _U10 == _U0:
                vr_trailing_zeros &= last_removed == _U0
                last_removed = vr % _U10
                vr //= _U10
                vp //= _U10
                vm //= _U10
                removed += 1
        if vr_trailing_zeros and last_removed == _U5 and vr % _U2 == _U0:
            last_removed = np.uint64(4)  # exactly halfway: round to even
        round_up = (vr == vm and (not accept_bounds or not vm_trailing_zeros)) or (
            last_removed >= _U5
        )
    else:
        # Two digits at a time while that stays inside the interval (most floats
        # lose none of their 17 digits; short ones, many).
        while vp // _U100 > vm // _U100:
            last_removed = (vr % _U100) // _U10
            vr //= _U100
            vp //= _U100
            vm //= _U100
            removed += 2
        if vp // _U10 > vm // _U10:
            last_removed = vr % _U10
            vr //= _U10
            vp //= _U10
            vm //= _U10
            removed += 1
        round_up = vr == vm or last_removed >= _U5
    digits = vr + (_U1 if round_up else _U0)
    return digits, vp_length - removed, exponent


@compiled
def decimal_length(v: np.uint64) -> int:
    """Number of decimal digits of v >= 1 (at most 17 here): counted from the top,
    since most floats' bounds have 17."""
    for n in range(19, 0, -1):
        if v >= _POW10[n]:
            return n + 1
    return 1


@compiled
def write_float_text(bits: np.uint64, buf: np.ndarray, pos: int) -> int:
    """Write the float64 with these bits at buf[pos:] as Arrow's CSV writer does
    (finite or infinite; a NaN is the caller's null); returns the end position.
    At most 25 bytes: "-0.0000012345678901234567"."""
    bits = np.uint64(bits)  # the same bits, should a caller pass them as int64
    if bits & _SIGN_BIT:
        buf[pos] = 45  # '-'
        pos += 1
    magnitude = bits & ~_SIGN_BIT
    if magnitude == _U0:
        buf[pos] = 48
        return pos + 1
    if (magnitude >> _U52) == _EXPONENT_MASK:
        buf[pos] = 105  # "inf"
        buf[pos + 1] = 110
        buf[pos + 2] = 102
        return pos + 3
    digits, n, exponent = shortest_decimal(magnitude)
    if -6 <= exponent < 10:  # positional
        if exponent < 0:
            buf[pos] = 48
            buf[pos + 1] = 46  # '.'
            pos += 2
            for _ in range(-exponent - 1):
                buf[pos] = 48
                pos += 1
            put_digits(digits, n, buf, pos)
            return pos + n
        whole = exponent + 1
        if n <= whole:
            put_digits(digits, n, buf, pos)
            for k in range(n, whole):
                buf[pos + k] = 48
            return pos + whole
        # The digits one place on, then the whole part moved back before the point
        # (rather than dividing by a power of 10 that is known only here).
        put_digits(digits, n, buf, pos + 1)
        for k in range(whole):
            buf[pos + k] = buf[pos + k + 1]
        buf[pos + whole] = 46
        return pos + n + 1
    if n == 1:
        buf[pos] = _U48 + digits
        pos += 1
    else:
        put_digits(digits, n, buf, pos + 1)
        buf[pos] = buf[pos + 1]
        buf[pos + 1] = 46
        pos += n + 1
    buf[pos] = 101  # 'e'
    buf[pos + 1] = 43 if exponent >= 0 else 45
    pos += 2
    e = abs(exponent)
    width = 1 if e < 10 else (2 if e < 100 else 3)
    for k in range(width - 1, -1, -1):
        buf[pos + k] = 48 + e % 10
        e //= 10
    return pos + width


@compiled
def put_digits(value: np.uint64, n: int, buf: np.ndarray, pos: int) -> None:
    """Write exactly n decimal digits of value (leading zeros included) at buf[pos:],
    two at a time from the end: the divisions are the cost."""
    k = pos + n
    while k - pos >= 2:
        pair = int(value % _U100) * 2
        value //= _U100
        buf[k - 2] = _DIGIT_PAIRS[pair]
        buf[k - 1] = _DIGIT_PAIRS[pair + 1]
        k -= 2
    if k > pos:
        buf[pos] = _U48 + value % _U10
