"""Sample designs from ``--vary`` specs: ``PATH=DIST(ARGS)``, drawn at random, by Latin hypercube or Sobol.

A spec draws a *factor* that multiplies the network's own value of every parameter its path
(or pattern) names, one draw per row shared by all of them: ``RCR_*.Rd=lognormal(0,0.2)``
scales every RCR's distal resistance by the same log-normal factor (median 1);
``INFLOW.scale=uniform(0.8,1.2)`` scales the inflow waveform. Distributions (of the factor):

- ``uniform(a, b)``: between a and b;
- ``normal(mu, sigma)``: Gaussian;
- ``lognormal(mu, sigma)``: exp of a Gaussian of mean mu and deviation sigma;
- ``loguniform(a, b)``: log-uniform between a > 0 and b.

Designs (``scipy.stats.qmc`` for the quasi-random ones) give points u in [0, 1)^d, mapped to
each factor by its distribution's inverse CDF: ``random`` (independent uniforms), ``lhs``
(Latin hypercube), ``sobol`` (scrambled Sobol; balanced when n is a power of two). The same
``seed`` gives the same design.
"""
from __future__ import annotations

import logging
import math
import re
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats
from scipy.stats import qmc

from ..errors import InputError
from ..network.model import Network
from .paths import ParameterRef, nominal_value, resolve, row_problem

log = logging.getLogger("rom2fmu")

DESIGNS = ("random", "lhs", "sobol")
#: distribution -> (its arguments, a check of them returning what is wrong or None, the frozen scipy distribution)
_DISTRIBUTIONS = {
    "uniform": (("a", "b"), lambda a, b: None if b > a else "needs a < b", lambda a, b: stats.uniform(a, b - a)),
    "normal": (("mu", "sigma"), lambda mu, s: None if s > 0 else "needs sigma > 0", lambda mu, s: stats.norm(mu, s)),
    "lognormal": (("mu", "sigma"), lambda mu, s: None if s > 0 else "needs sigma > 0",
                  lambda mu, s: stats.lognorm(s, scale=math.exp(mu))),
    "loguniform": (("a", "b"), lambda a, b: None if 0 < a < b else "needs 0 < a < b", lambda a, b: stats.loguniform(a, b)),
}
_SPEC = re.compile(r"^\s*(?P<path>[^=]+?)\s*=\s*(?P<dist>[A-Za-z_]+)\s*\((?P<args>[^()]*)\)\s*$")


@dataclass(frozen=True)
class VarySpec:
    """One ``--vary`` spec: a path or pattern and the distribution of its factor."""

    path: str
    distribution: str
    args: tuple[float, ...]

    @property
    def text(self) -> str:
        return f"{self.path}={self.distribution}({','.join(f'{a:g}' for a in self.args)})"

    def frozen(self):
        return _DISTRIBUTIONS[self.distribution][2](*self.args)


def parse_vary(spec: str) -> VarySpec:
    """``'RCR_*.Rd=lognormal(0,0.2)'`` as a ``VarySpec``; ``InputError`` naming the spec and the fix."""
    match = _SPEC.match(spec)
    forms = ", ".join(f"{d}({','.join(a)})" for d, (a, _, _) in _DISTRIBUTIONS.items())
    if match is None:
        raise InputError(f"vary='{spec}': write PATH=DISTRIBUTION(ARGS), e.g. RCR_*.Rd=lognormal(0,0.2); "
                         f"the distributions are {forms}", option="vary")
    name = match["dist"].lower()
    if name not in _DISTRIBUTIONS:
        raise InputError(f"vary='{spec}': unknown distribution '{match['dist']}'; use one of {forms}", option="vary")
    names, check, _ = _DISTRIBUTIONS[name]
    raw = [a.strip() for a in match["args"].split(",")] if match["args"].strip() else []
    try:
        args = tuple(float(a) for a in raw)
    except ValueError:
        raise InputError(f"vary='{spec}': the arguments of {name} must be numbers: {name}({','.join(names)})",
                         option="vary") from None
    if len(args) != len(names) or not all(math.isfinite(a) for a in args):
        raise InputError(f"vary='{spec}': {name} takes {len(names)} finite numbers: {name}({','.join(names)})",
                         option="vary")
    wrong = check(*args)
    if wrong:
        raise InputError(f"vary='{spec}': {name}({','.join(names)}) {wrong}", option="vary")
    return VarySpec(match["path"], name, args)


def unit_points(kind: str, n: int, d: int, seed: int | None) -> np.ndarray:
    """(n, d) points in [0, 1) of design ``kind`` (``DESIGNS``)."""
    if kind not in DESIGNS:
        raise InputError(f"design='{kind}' unknown; use one of {', '.join(DESIGNS)}", option="design")
    if n < 1:
        raise InputError(f"n={n}: give at least 1 sample", option="n")
    rng = np.random.default_rng(seed)
    if kind == "random":
        u = rng.random((n, d))
    elif kind == "lhs":
        u = _engine(qmc.LatinHypercube, d, rng).random(n)
    else:
        if n & (n - 1):
            log.warning("design='sobol' with n=%d: Sobol points are balanced only for a power of two (%d or %d)",
                        n, 1 << (n.bit_length() - 1), 1 << n.bit_length())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # the balance warning, said above in our words
            u = _engine(qmc.Sobol, d, rng).random(n)
    return u


def _engine(cls, d: int, rng: np.random.Generator):
    """A scipy.stats.qmc engine seeded with ``rng`` (``rng=`` since scipy 1.15, ``seed=`` before)."""
    try:
        return cls(d, rng=rng)
    except TypeError:
        return cls(d, seed=rng)


@dataclass
class Design:
    """A drawn design: per spec its factors (``factors``, a column per spec) and the sample
    table they make (``samples``: a column per parameter, the factor times its nominal value)."""

    specs: list[VarySpec]
    kind: str
    seed: int | None
    factors: pd.DataFrame
    samples: pd.DataFrame

    def describe(self) -> dict[str, Any]:
        """What the results' JSON records about the design."""
        return {"kind": self.kind, "n": len(self.factors), "seed": self.seed, "vary": [s.text for s in self.specs],
                "convention": "each spec's factor multiplies the network's value of every parameter it names"}


def make_design(network: Network, vary: list[str] | list[VarySpec], n: int, kind: str = "random",
                seed: int | None = None) -> Design:
    """``n`` rows of factors for the ``vary`` specs, drawn by design ``kind``, and their sample
    table; ``InputError`` naming the spec for a bad spec, a path naming nothing, two specs
    naming one parameter, or a negative resistance (capacitance, inductance, scale) drawn."""
    specs, refs = resolve_specs(network, vary)
    seed = chosen_seed(seed)
    return design_from_points(network, specs, refs, unit_points(kind, n, len(specs), seed), kind, seed)


def chosen_seed(seed: int | None) -> int:
    """``seed``, or a fresh one from the operating system's entropy, logged and recorded with the
    design, so that every run can be repeated."""
    if seed is not None:
        return int(seed)
    seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> np.uint64(1))
    log.info("ensemble: random seed %d (give it as the seed to repeat this design)", seed)
    return seed


def resolve_specs(network: Network, vary: list[str] | list[VarySpec]) -> tuple[list[VarySpec], list[list[ParameterRef]]]:
    """The specs of ``vary`` and, per spec, the parameters it names; ``InputError`` naming the
    spec for a bad spec, a path naming nothing or two specs naming one parameter."""
    specs = [s if isinstance(s, VarySpec) else parse_vary(s) for s in vary]
    if not specs:
        raise InputError("vary=: give at least one spec, e.g. RCR_*.Rd=lognormal(0,0.2)", option="vary")
    refs: list[list[ParameterRef]] = []
    owner: dict[ParameterRef, str] = {}
    for spec in specs:
        found = resolve(network, spec.path, source=f"vary='{spec.text}'")
        for ref in found:
            if ref in owner:
                raise InputError(f"vary='{spec.text}' and vary='{owner[ref]}' both vary {ref.path}; "
                                 "narrow one pattern or drop one spec", option="vary")
            owner[ref] = spec.text
        refs.append(found)
    return specs, refs


def design_from_points(network: Network, specs: list[VarySpec], refs: list[list[ParameterRef]], u: np.ndarray,
                       kind: str, seed: int | None) -> Design:
    """The design of (n, specs) points ``u`` in [0, 1]: each spec's factor by its inverse CDF;
    ``InputError`` naming the spec when a factor makes a resistance (capacitance, ...) negative."""
    # an inverse CDF is infinite at 0 and 1: keep the points strictly inside
    u = np.clip(u, np.finfo(float).tiny, 1.0 - np.finfo(float).eps)
    factors = np.column_stack([spec.frozen().ppf(u[:, j]) for j, spec in enumerate(specs)])
    columns: dict[str, np.ndarray] = {}
    for j, (spec, found) in enumerate(zip(specs, refs)):
        for ref in found:
            values = factors[:, j] * nominal_value(network, ref)
            for i, v in enumerate(values):
                why = row_problem(ref, float(v))
                if why is not None:
                    raise InputError(f"vary='{spec.text}': row {i} draws factor {factors[i, j]:.6g}, so {why}; "
                                     "use a positive distribution (lognormal, loguniform, uniform(a>0, b))", option="vary")
            columns[ref.path] = values
    return Design(specs, kind, seed, pd.DataFrame(factors, columns=[s.path for s in specs]), pd.DataFrame(columns))
