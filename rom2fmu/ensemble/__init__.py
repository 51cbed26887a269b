"""Ensembles: one network simulated for many parameter sets, the sets solved together.

    import rom2fmu.ensemble as ens
    result = ens.ensemble(net, "samples.csv")             # or a DataFrame, or a Design
    design = ens.make_design(net, ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"],
                             n=1000, kind="sobol", seed=1)
    ens.ensemble(net, design).write("out.parquet")        # out.parquet + out.json
    ens.ensemble(net, design, scheduler="local", dataset="out/")   # Dask tasks, streamed parts
    ens.sensitivity(net, ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"], n=256).write("sobol/")

The package itself is callable, ``rom2fmu.ensemble(network, samples, ...)`` being
``rom2fmu.ensemble.ensemble``, so the public name and the package can be one.

Modules, one idea each: ``paths`` (parameter paths and patterns), ``samples`` (the sample
table), ``design`` (``--vary`` specs and designs), ``batch`` (the batched run), ``summaries``
(cap summaries), ``output`` (the files), ``run`` (the whole run), ``cluster`` (where chunks run:
Dask), ``dataset`` (a streamed, resumable folder of parts), ``sobol_indices`` (Sobol sensitivity
indices by SALib) and ``sobol_files`` (their table, JSON and chart).
"""
from __future__ import annotations

import sys
import types

from .design import DESIGNS, Design, VarySpec, make_design, parse_vary
from .output import network_hash, write_ensemble
from .paths import ParameterRef, resolve
from .run import EnsembleResult, ensemble
from .samples import Samples, resolve_samples
from .sobol_indices import SensitivityResult, sensitivity

__all__ = ["DESIGNS", "Design", "EnsembleResult", "ParameterRef", "Samples", "SensitivityResult", "VarySpec", "ensemble",
           "make_design", "network_hash", "parse_vary", "resolve", "resolve_samples", "sensitivity", "write_ensemble"]


class _CallableModule(types.ModuleType):
    """This package, callable as its ``ensemble`` function."""

    def __call__(self, *args, **kwargs) -> EnsembleResult:
        return ensemble(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
