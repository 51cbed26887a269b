"""``rom2fmu calibrate``: a 0D network's element values fitted to observed flows and pressures
(svZeroDCalibrator's job), from its own ``y``/``dy`` or from a simulation result."""
from __future__ import annotations

import argparse

from rom2fmu.errors import InputError


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate", help="fit a 0D network's R, C, L and stenosis coefficients to observations (svZeroDCalibrator)",
        description="Levenberg-Marquardt on the blocks' residuals at the observed y, dy (docs/calibration.md). "
        "INPUT is an svZeroDSolver network with y, dy and calibration_parameters (or per-block 'calibrate' "
        "lists), or, with --from-results, any network whose observations come from a result file.")
    p.add_argument("input", help="calibration input (.json)")
    p.add_argument("-o", "--output", required=True, help="the calibrated network (.json)")
    p.add_argument("--from-results", metavar="RESULTS", help="take y/dy from this result (0D CSV of the input "
                   "network or of --network-of-results, or the 1D tidy CSV of --deck)")
    p.add_argument("--network-of-results", metavar="JSON", help="the 0D network RESULTS was computed on")
    p.add_argument("--deck", metavar="IN", help="the 1D deck RESULTS was computed on")
    p.add_argument("--quiet", action="store_true", help="no line per iteration")


def run(args: argparse.Namespace) -> int:
    from rom2fmu.calibration import calibrate_file, calibrate_from_results

    def show(iteration) -> None:
        print(f"rom2fmu: {iteration.line()}")

    options = {"on_iteration": None if args.quiet else show}
    if args.from_results:
        report = calibrate_from_results(args.input, args.from_results, args.output,
                                        results_network=args.network_of_results, deck=args.deck, **options)
    elif args.network_of_results or args.deck:
        raise InputError("--network-of-results/--deck: they describe a result; give --from-results RESULTS too")
    else:
        report = calibrate_file(args.input, args.output, **options)
    print(f"rom2fmu: {report.summary()}; written to {args.output}")
    return 0
