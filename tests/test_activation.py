"""The chambers' activation functions: one time (an FMU's step) as float arithmetic gives the
bits the array form gives at that time (a run's chunk of steps evaluates them as arrays),
and the functions are those svZeroDSolver's cases define."""
from __future__ import annotations

import numpy as np
import pytest

from rom2fmu.solver.blocks.activation import make_activation

SPECS = [
    {"type": "half_cosine", "t_active": 0.2, "t_twitch": 0.3},
    {"type": "piecewise_cosine", "contract_start": 0.025, "relax_start": 0.08625, "contract_duration": 0.06125,
     "relax_duration": 0.18375},
    {"type": "two_hill", "t_shift": 0.15, "tau_1": 0.215, "tau_2": 0.362, "m1": 1.32, "m2": 27.4},
]


@pytest.mark.parametrize("spec", SPECS, ids=[s["type"] for s in SPECS])
def test_one_time_gives_the_array_forms_bits(spec):
    period = 0.8
    activation = make_activation(spec, period)
    rng = np.random.default_rng(5)
    edges = [spec.get(k, 0.0) for k in ("t_active", "contract_start", "relax_start", "t_shift")]
    times = np.concatenate([rng.uniform(0.0, 20.0, 5000), np.arange(0.0, 8.0, 1e-3), edges,
                            [spec.get("t_active", 0.0) + spec.get("t_twitch", 0.0), period, 2 * period]])
    one_by_one = np.array([activation(float(t)) for t in times])
    assert np.array_equal(activation(times), one_by_one)
    assert all(isinstance(activation(float(t)), float) for t in times[:10])


def test_half_cosine_is_its_formula():
    activation = make_activation(SPECS[0], 0.8)
    assert activation(0.1) == 0.0 and activation(0.2) == 0.0
    assert activation(0.275) == pytest.approx(0.5, abs=1e-15)  # a quarter of the twitch
    assert activation(0.35) == pytest.approx(1.0, abs=1e-15)  # its middle: the peak
    assert activation(0.5) == pytest.approx(0.0, abs=1e-15) and activation(0.6) == 0.0
    assert activation(0.8 + 0.35) == pytest.approx(1.0, abs=1e-15)  # periodic


def test_piecewise_cosine_contracts_and_relaxes():
    spec = SPECS[1]
    activation = make_activation(spec, 0.8)
    c0, cd, r0, rd = (spec[k] for k in ("contract_start", "contract_duration", "relax_start", "relax_duration"))
    assert activation(c0) == 0.0
    assert activation(c0 + cd / 2) == pytest.approx(0.5, abs=1e-15)
    assert activation(r0) == pytest.approx(1.0, abs=1e-15)
    assert activation(r0 + rd / 2) == pytest.approx(0.5, abs=1e-15)
    assert activation(r0 + rd + 0.01) == 0.0
