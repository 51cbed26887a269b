"""``rom2fmu convert-bc``: an openBF network's inflow and Windkessels as rom2fmu's BC file."""
from __future__ import annotations

import argparse

from rom2fmu.cli.options import with_flags


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "convert-bc", help="openBF YAML (SI) -> rom2fmu boundary-condition file (CGS, for --bc)",
        description="Convert the inflow (inlet_file) and the three-element Windkessels (R1, Cc, R2) of an openBF "
        "network file, in SI, to rom2fmu's boundary-condition YAML in CGS; each outlet is named by its vessel's "
        "label (name the surface's caps so). Prints the walls (E h0 / R0) as --material linear --ehr.")
    p.add_argument("input", help="openBF network .yaml (its inlet_file beside it)")
    p.add_argument("-o", "--output", required=True, help="rom2fmu boundary-condition file to write (.yaml)")


def run(args: argparse.Namespace) -> int:
    from rom2fmu.network.build.openbf_bc import build_keywords, convert_openbf

    converted = convert_openbf(args.input, args.output)
    print(f"rom2fmu: inflow ({len(converted.inflow.t_s)} samples, mean {converted.inflow.mean_ml_s:.6g} mL/s) and "
          f"{len(converted.outlets)} RCR outlets ({', '.join(converted.outlets)}) written to {args.output}")
    if len(converted.walls) > 8:
        print(f"rom2fmu: walls of {len(converted.walls)} vessels (R0, Eh/r) are listed in {args.output}")
    for wall in converted.walls if len(converted.walls) <= 8 else ():
        print(f"rom2fmu: wall of {wall.label}: R0 {wall.radius_cm:.6g} cm, Eh/r {wall.eh_over_r:.6g} dyn/cm^2")
    print(f"rom2fmu: build with {with_flags(build_keywords(converted))}")
    return 0
