"""Chamber activation functions A(t) in [0, 1] (svZeroDSolver's ``activation_function``).

Each takes one time or an array of times, each value as at a single time. A single time (an
FMU's step, one step at a time) skips numpy's array machinery, about 1 us per operation:
the same operations on a float, the cosine still numpy's (its SIMD loops may round apart
from ``math.cos``) and ``math.fmod`` (exact, as ``np.fmod``), so the same bits.
"""
from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

#: 25-mode Fourier series of the normalised ventricular elastance (Sankaran et al. 2012),
#: (cosine, sine) coefficients of mode i, as in the reference's closed-loop heart.
FOURIER_MODES = np.array([
    (0.283748803, 0.000000000), (0.031830626, -0.374299825), (-0.209472400, -0.018127770),
    (0.020520047, 0.073971113), (0.008316883, -0.047249597), (-0.041677660, 0.003212163),
    (0.000867323, 0.019441411), (-0.001675379, -0.005565534), (-0.011252277, 0.003401432),
    (-0.000414677, 0.008376795), (0.000253749, -0.000071880), (-0.002584966, 0.001566861),
    (0.000584752, 0.003143555), (0.000028502, -0.000024787), (0.000022961, -0.000007476),
    (0.000018735, -0.000001281), (0.000015573, 0.000001781), (0.000013133, 0.000003494),
    (0.000011199, 0.000004507), (0.000009634, 0.000005117), (0.000008343, 0.000005481),
    (0.000007265, 0.000005687), (0.000006354, 0.000005789), (0.000005575, 0.000005821),
    (0.000004903, 0.000005805),
])


#: 2 pi i of each mode, and the coefficients as contiguous arrays (evaluated at every step)
_TWO_PI_MODE = 2.0 * np.pi * np.arange(FOURIER_MODES.shape[0])
_COSINE, _SINE = FOURIER_MODES[:, 0].copy(), FOURIER_MODES[:, 1].copy()


def _plain(value: np.ndarray) -> "float | np.ndarray":
    """A 0-d result as a float (a scalar time gives plain values), arrays as they are."""
    return float(value) if np.ndim(value) == 0 else value


def fourier_elastance(tc: "float | np.ndarray", period: float) -> "float | np.ndarray":
    """The unscaled 25-mode elastance at cycle time ``tc`` [s] (a float, or an array of times:
    the modes run along a new last axis, each time's sum as at a single time)."""
    phase = _TWO_PI_MODE * np.expand_dims(tc, -1) / period
    return _plain((_COSINE * np.cos(phase) - _SINE * np.sin(phase)).sum(axis=-1))


def atrial_cosine(tc: "float | np.ndarray", period: float, Tsa: "float | np.ndarray",
                  tpwave: "float | np.ndarray") -> "float | np.ndarray":
    """The atrial activation of the closed-loop heart at cycle time ``tc`` [s] (a float or an
    array of times), wrapping over the cycle boundary.

    ``Tsa`` is the atrial systole as a fraction of the period, the P wave starts at
    ``period / tpwave`` (the reference divides).
    """
    tsa, tpw = period * Tsa, period / tpwave
    early = 0.5 * (1.0 - np.cos(2.0 * np.pi * (tc - tpw + tsa) / tsa))
    late = 0.5 * (1.0 - np.cos(2.0 * np.pi * (tc - tpw - (period - tsa)) / tsa))
    return _plain(np.where(tc <= tpw, early, np.where((tc >= period - tsa + tpw) & (tc < period), late, 0.0)))


def make_activation(spec: dict[str, Any], period: float) -> Callable[[Any], Any]:
    """A(t) for an ``activation_function`` dict (t: absolute time [s], a float or an array of
    times, each value as at a single time)."""
    kind = spec["type"]
    if kind == "half_cosine":
        t_active, t_twitch = spec["t_active"], spec["t_twitch"]

        def half_cosine(t: Any) -> Any:
            if isinstance(t, float):  # one step's time: the array form's operations on a float
                tc = math.fmod(t, period)
                contract = tc - t_active if tc >= t_active else 0.0
                return -0.5 * float(np.cos(2.0 * np.pi * contract / t_twitch)) + 0.5 if contract <= t_twitch else 0.0
            tc = np.fmod(t, period)
            contract = np.where(tc >= t_active, tc - t_active, 0.0)
            return _plain(np.where(contract <= t_twitch, -0.5 * np.cos(2.0 * np.pi * contract / t_twitch) + 0.5, 0.0))

        return half_cosine
    if kind == "piecewise_cosine":
        c0, r0 = spec["contract_start"], spec["relax_start"]
        cd, rd = spec["contract_duration"], spec["relax_duration"]

        def piecewise_cosine(t: Any) -> Any:
            if isinstance(t, float):  # one step's time: the array form's operations on a float
                c, r = math.fmod(t - c0, period), math.fmod(t - r0, period)
                if 0.0 <= c < cd:
                    return 0.5 * (1.0 - float(np.cos(np.pi * c / cd)))
                return 0.5 * (1.0 + float(np.cos(np.pi * r / rd))) if 0.0 <= r < rd else 0.0
            c, r = np.fmod(t - c0, period), np.fmod(t - r0, period)
            return _plain(np.where((0.0 <= c) & (c < cd), 0.5 * (1.0 - np.cos(np.pi * c / cd)),
                                   np.where((0.0 <= r) & (r < rd), 0.5 * (1.0 + np.cos(np.pi * r / rd)), 0.0)))

        return piecewise_cosine
    if kind == "two_hill":
        shift, tau1, tau2, m1, m2 = (spec[k] for k in ("t_shift", "tau_1", "tau_2", "m1", "m2"))

        def shape(s: Any) -> Any:
            g1, g2 = (s / tau1) ** m1, (s / tau2) ** m2
            return g1 / (1.0 + g1) / (1.0 + g2)

        # The reference normalises by the maximum over samples 1e-5 s apart, accumulated
        # by repeated addition; the same samples give the same factor.
        samples = np.cumsum(np.full(int(period / 1e-5) + 2, 1e-5)) - 1e-5
        peak = float(np.max(shape(samples[samples < period])))
        factor = 1.0 / peak

        def two_hill(t: Any) -> Any:
            s = np.fmod(np.fmod(t, period) - shift, period)
            return _plain(factor * shape(np.where(s < 0.0, s + period, s)))

        return two_hill
    if kind == "fourier":
        values = fourier_elastance(np.linspace(0.0, period, 10001), period)
        lo, hi = float(values.min()), float(values.max())

        def fourier(t: Any) -> Any:
            return _plain((fourier_elastance(np.fmod(t, period), period) - lo) / (hi - lo))

        return fourier
    if kind == "wrapping_cosine":
        Tsa, tpwave = spec["Tsa"], spec["tpwave"]
        return lambda t: atrial_cosine(np.fmod(t, period), period, Tsa, tpwave)
    raise ValueError(f"unknown activation function {kind!r}")
