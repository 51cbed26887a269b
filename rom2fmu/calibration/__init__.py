"""Calibration of a 0D network's vessel and junction parameters to observed flows and
pressures (svZeroDCalibrator's job): ``calibrate(config) -> dict``.

    from rom2fmu.calibration import calibrate_with_report
    calibrated, report = calibrate_with_report(json.load(open("in.json")))
    print(report.summary())

Modules: ``inputs`` (the two input schemas), ``residual`` (the residual and its parameter
Jacobian from the solver's block equations), ``levenberg_marquardt`` (the optimiser and
its report), ``output`` (the calibrated network), ``from_results`` (``y``/``dy`` from a
simulation result, mapped to the network's degrees of freedom).
"""
from __future__ import annotations

import os
from typing import Any, Callable

from ..network.jsonfile import read_json
from ..progress import Progress
from .inputs import Problem, Settings, read_problem
from .levenberg_marquardt import CalibrationReport, Iteration, optimize
from .output import calibrated_config, write_config
from .residual import groups as block_groups

__all__ = ["CalibrationReport", "Iteration", "Problem", "Settings", "calibrate", "calibrate_file",
           "calibrate_from_results", "calibrate_with_report", "read_problem"]


def calibrate_with_report(config: dict[str, Any], *, source: str = "<calibration input>",
                          on_iteration: Callable[[Iteration], None] | None = None,
                          progress: Progress | None = None) -> tuple[dict[str, Any], CalibrationReport]:
    """Calibrate the network ``config`` (either schema, see ``inputs``) to its ``y``/``dy``.

    Returns the calibrated network (``config`` is not modified) and the report. Bad input
    raises ``InputError`` naming ``source`` and the item.
    """
    problem = read_problem(config, source)
    groups = block_groups(problem.blocks, problem.variables)
    values, report = optimize(groups, problem.y, problem.dy, problem.settings,
                              on_iteration=on_iteration, progress=progress, source=source)
    return calibrated_config(config, problem, groups, values), report


def calibrate(config: dict[str, Any], **options: Any) -> dict[str, Any]:
    """The calibrated network (``calibrate_with_report`` without the report)."""
    return calibrate_with_report(config, **options)[0]


def calibrate_file(path: str | os.PathLike[str], output: str | os.PathLike[str], **options: Any) -> CalibrationReport:
    """Calibrate the JSON file ``path`` and write the result to ``output`` (atomically)."""
    config = read_json(path, "calibration input", "an svZeroDSolver network with y, dy and calibration_parameters")
    calibrated, report = calibrate_with_report(config, source=str(path), **options)
    write_config(calibrated, output)
    return report


def calibrate_from_results(network: str | os.PathLike[str], results: str | os.PathLike[str], output: str | os.PathLike[str],
                           *, results_network: str | os.PathLike[str] | None = None,
                           deck: str | os.PathLike[str] | None = None, **options: Any) -> CalibrationReport:
    """Calibrate the network file ``network`` to the result CSV ``results`` (computed on
    ``network`` itself, on the 0D network ``results_network`` or the 1D ``deck``: see
    ``from_results``) and write the calibrated network to ``output`` (atomically)."""
    from .from_results import with_observations  # noqa: PLC0415 - needs pandas, only this entry point

    what = "an svZeroDSolver network"
    config = read_json(network, "network", what)
    other = None if results_network is None else read_json(results_network, "results network", what)
    observed = with_observations(config, results, results_network=other, deck=deck, source=str(results))
    calibrated, report = calibrate_with_report(observed, source=str(network), **options)
    write_config(calibrated, output)
    return report
