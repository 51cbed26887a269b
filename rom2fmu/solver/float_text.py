"""C's ``%.16e`` of a float64 array, vectorised: the text of every number at numpy speed.

Python formats one float in about 0.5-1 us (an exact big-number conversion per number),
which dominates writing a large result table. Here every finite, non-zero ``x`` is written
as ``d.dddddddddddddddde±XX``, the 17 significant digits being round(|x| 10^q) for the q that
puts it in [1e16, 1e17): the product is formed in double-double arithmetic (about 100 bits)
from an exact table of powers of ten, so the integer it rounds to is exact unless the
product lies within 1e-6 of a rounding tie; those rare numbers (like zeros, NaN and inf)
are formatted by Python's own ``%``, so the text is always exactly what ``"%.16e" % x`` gives
(which is what C's printf gives, except that Python writes every NaN as ``nan``).
"""
from __future__ import annotations

import numpy as np

#: bytes per number: sign, 17 digits, point, 'e', exponent sign, 3 exponent digits
WIDTH = 24
_Q_MIN, _Q_MAX = -310, 345          # powers of ten that bring any double to [1e16, 1e17)
_SPLIT = 134217729.0                # 2^27 + 1, Veltkamp's splitter for 53-bit doubles
_TIE_MARGIN = 1e-6                  # the double-double error is ~1e-13 of a unit here
_DIGIT_PLACES = [1, *range(3, 19)]  # where the 17 digits go: d.dddddddddddddddd


_T_HI = np.zeros(_Q_MAX - _Q_MIN + 1)
_T_LO = np.zeros(_Q_MAX - _Q_MIN + 1)
_T_EXP = np.zeros(_Q_MAX - _Q_MIN + 1, dtype=np.int64)
_T_DONE = np.zeros(_Q_MAX - _Q_MIN + 1, dtype=bool)


def _powers_of_ten(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """10^q = (hi + lo) 2^E with hi + lo in [1, 2), exact to 2^-106, as arrays indexed by
    q - _Q_MIN; the entries a call needs are computed (exactly, in integers: Python's int / int
    is correctly rounded) and kept."""
    need = np.zeros(_T_DONE.size, dtype=bool)
    need[q - _Q_MIN] = True                     # (np.unique would import numpy.ma: 50 ms)
    for k in np.flatnonzero(need & ~_T_DONE):
        power = int(k + _Q_MIN)
        num, den = (10 ** power, 1) if power >= 0 else (1, 10 ** -power)
        e = num.bit_length() - den.bit_length()   # 2^e <= 10^q < 2^(e+1) after the fix below
        if (den << e if e >= 0 else den) > (num if e >= 0 else num << -e):
            e -= 1
        num, den = (num, den << e) if e >= 0 else (num << -e, den)   # 10^q / 2^e = num / den
        hi = num / den
        mantissa = int(hi * 2.0 ** 52)            # hi = mantissa / 2^52 exactly
        _T_HI[k] = hi
        _T_LO[k] = ((num << 52) - mantissa * den) / (den << 52)
        _T_EXP[k], _T_DONE[k] = e, True
    return _T_HI, _T_LO, _T_EXP


def _two_product(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a b = p + err exactly (Dekker), for |a|, |b| of order 1."""
    p = a * b
    ca, cb = _SPLIT * a, _SPLIT * b
    a_hi, b_hi = ca - (ca - a), cb - (cb - b)
    a_lo, b_lo = a - a_hi, b - b_hi
    err = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return p, err


def _scaled(a: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a 10^q as a double-double (hi, lo), for positive finite a."""
    t_hi, t_lo, t_exp = _powers_of_ten(q)
    k = q - _Q_MIN
    m, e = np.frexp(a)
    p, err = _two_product(m, t_hi[k])
    err = err + m * t_lo[k]
    hi = p + err
    lo = err - (hi - p)
    shift = e + t_exp[k]
    return np.ldexp(hi, shift), np.ldexp(lo, shift)


def _digits(av: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(17 significant digits as one integer, decimal exponent, too close to a tie to tell)
    of the positive finite numbers ``av``."""
    e10 = np.floor(np.log10(av)).astype(np.int64)
    hi, lo = _scaled(av, 16 - e10)
    # log10 may miss the decade by one next to a power of ten
    for _ in range(2):
        low = (hi < 1e16) | ((hi == 1e16) & (lo < 0.0))
        high = (hi > 1e17) | ((hi == 1e17) & (lo >= 0.0))
        fix = low | high
        if not fix.any():
            break
        e10[fix] += np.where(high[fix], 1, -1)
        hi[fix], lo[fix] = _scaled(av[fix], 16 - e10[fix])
    floor_lo = np.floor(lo)
    frac = lo - floor_lo
    digits = hi.astype(np.int64) + floor_lo.astype(np.int64) + (frac > 0.5)
    carry = digits >= 10 ** 17
    digits[carry] //= 10
    e10[carry] += 1
    return digits, e10, np.abs(frac - 0.5) < _TIE_MARGIN


def format_e16(x: np.ndarray) -> np.ndarray:
    """``"%.16e" % v`` for every v of the 1-D float array ``x``, as an (n, WIDTH) uint8 array:
    each row the ASCII text with NUL bytes where it is shorter (drop them when joining)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    finite = np.isfinite(x)
    a = np.where(finite, np.abs(x), 0.0)                # NaN and inf: by Python below
    nonzero = a > 0.0
    if nonzero.all():
        digits, e10, tie = _digits(a)
    else:                                               # zeros: 0.0000000000000000e+00
        digits, e10, tie = np.zeros(x.size, np.int64), np.zeros(x.size, np.int64), np.zeros(x.size, bool)
        digits[nonzero], e10[nonzero], tie[nonzero] = _digits(a[nonzero])
    cols = np.zeros((WIDTH, x.size), dtype=np.uint8)   # text column by column, each contiguous
    cols[0] = np.where(np.signbit(x), ord("-"), 0)
    cols[2], cols[19] = ord("."), ord("e")
    high, low = np.divmod(digits, 10 ** 8)                # the first 9 and the last 8 digits
    for part, places in ((high, _DIGIT_PLACES[:9]), (low, _DIGIT_PLACES[9:])):
        part = part.astype(np.int32)
        for place in places[::-1]:
            part, cols[place] = np.divmod(part, 10)
    cols[_DIGIT_PLACES] += 48
    cols[20] = np.where(e10 < 0, ord("-"), ord("+"))
    ea = np.abs(e10).astype(np.int32)
    cols[21] = np.where(ea >= 100, 48 + ea // 100, 0)
    cols[22] = 48 + (ea // 10) % 10
    cols[23] = 48 + ea % 10
    out = np.ascontiguousarray(cols.T)
    for i in np.flatnonzero(~finite | tie):
        text = ("%.16e" % x[i]).encode()
        out[i] = 0
        out[i, :len(text)] = np.frombuffer(text, dtype=np.uint8)
    return out
