"""``rom2fmu compare``: the paper's cap metrics of a result against a reference."""
from __future__ import annotations

import argparse


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="cap errors of a ROM result against 3D cap results (or another ROM), with plots",
        description="The paper's cap metrics (average, maximum, systolic, diastolic errors of "
        "pressure and flow, in percent) of RESULTS against the reference; writes "
        "REPORT_DIR/metrics.json, metrics.md and PNG plots.",
    )
    p.add_argument("results", help="result CSV: 'rom2fmu simulate' / svzerodsolver output, an FMU run's output, "
                   "or the 1D solver's CSV (or its output folder)")
    p.add_argument("--reference", required=True,
                   help="CAPS.json with reference cap waveforms, or another ROM's result (as RESULTS)")
    p.add_argument("--network", help="the network of RESULTS: svZeroDSolver JSON or 1D deck .in "
                   "(which vessel end is which cap)")
    p.add_argument("--reference-network", help="the network of a ROM given as --reference")
    p.add_argument("--mapping", help="JSON/YAML object model cap -> reference cap (default: equal names, "
                   "inlet to inlet, equal RCR values from the reference's rcr_by_cap)")
    p.add_argument("--period", type=float, help="cardiac period [s] when the model's inflow is constant")
    p.add_argument("-o", "--output", required=True, help="report directory (replaced as a whole)")
    p.add_argument("--quiet", action="store_true", help="do not print the table")


def run(args: argparse.Namespace) -> int:
    from rom2fmu.compare import compare_files
    from rom2fmu.compare.report import format_table, write_report

    comparison = compare_files(
        args.results, args.reference, network=args.network, mapping=args.mapping,
        reference_network=args.reference_network, period_s=args.period,
    )
    write_report(comparison, args.output)
    if not args.quiet:
        print(format_table(comparison))
        for note in comparison.notes:
            print(f"note: {note}")
        print(f"report written to {args.output}")
    return 0
