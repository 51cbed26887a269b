"""Tune a generated 0D model to its own 1D model: calibration from the 1D result.

    .venv/bin/python examples/calibrate_0d_to_1d.py OUTPUT_FOLDER [--case stenosis|aorta]
                                                    [--elements-per-cm N] [--cycles N]

Both fidelities are built from one labelled centerline with the same boundary conditions
(``rom2fmu.build_network``, ``rom2fmu.build_oned``) and simulated by the project's solvers;
the 0D network's R, C, L and stenosis coefficients are then calibrated to the 1D result
(``rom2fmu.calibration.calibrate_from_results``: every 0D degree of freedom read from the
1D segment ends, matched along branches with the deck's segment lengths), and the tuned
network is simulated again. The cap errors of the 0D model against the 1D one (the paper's
metrics, ``rom2fmu.compare``) are printed before and after.

Cases: ``stenosis``, the idealized stenosed tube of ``stenosis_0d_vs_1d.py`` with its
pulsatile inflow and RCR outlet; ``aorta``, SimVascular's demo aorta with its inflow and
default RCR outlets (needs ``../shared/data/sv_demo_aorta_iliac``).

Writes into OUTPUT_FOLDER: ``zerod/`` (network, result), ``oned/`` (deck, result),
``tuned/`` (calibrated network, result) and ``figures.json`` (the errors before and after).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

import rom2fmu
from rom2fmu.atomic import write_text_atomic
from rom2fmu.calibration import calibrate_from_results
from rom2fmu.compare import compare_files
from rom2fmu.compare.report import format_table
from rom2fmu.oned import solve, write_deck, write_results

HERE = Path(__file__).resolve().parent
DEMO = HERE.parent.parent / "shared" / "data" / "sv_demo_aorta_iliac"


def _stenosis_example():
    spec = importlib.util.spec_from_file_location("stenosis_0d_vs_1d", HERE / "stenosis_0d_vs_1d.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def sources(case: str, out: Path) -> tuple[Path, dict]:
    """(labelled centerline, build options) of a case."""
    if case == "stenosis":
        example = _stenosis_example()
        _, centerline = example.build_centerline(out, spacing_cm=0.1)
        t, q = example.pulsatile_inflow()
        return centerline, {"bc": example.write_bc(out / "bc.yaml", t, q, example.RCR)}
    if not DEMO.is_dir():
        raise SystemExit(f"{DEMO} is absent: the aorta case needs the shared data folder")
    return DEMO / "centerlines.vtp", {"inflow": DEMO / "inflow.flow", "default_outlets": "RCR"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("output", type=Path)
    parser.add_argument("--case", choices=("stenosis", "aorta"), default="stenosis")
    parser.add_argument("--elements-per-cm", type=float, default=5.0)
    parser.add_argument("--cycles", type=int, default=8, help="1D cycles (it starts at rest)")
    args = parser.parse_args(argv)
    out: Path = args.output
    zero, one, tuned = out / "zerod", out / "oned", out / "tuned"
    for folder in (zero, one, tuned):
        folder.mkdir(parents=True, exist_ok=True)
    centerline, options = sources(args.case, out)

    network = rom2fmu.build_network(centerline, **options)
    network.to_json(zero / "network.json")
    rom2fmu.simulate(network).write_csv(zero / "results.csv")
    model = rom2fmu.build_oned(centerline, cycles=args.cycles, elements_per_cm=args.elements_per_cm, **options)
    write_results(solve(model), one)
    deck = one / "model.in"
    write_text_atomic(deck, write_deck(model))
    oned_csv = next(one.glob("*results.csv"))

    report = calibrate_from_results(zero / "network.json", oned_csv, tuned / "network.json", deck=deck)
    print(report.summary())
    rom2fmu.simulate(rom2fmu.load_network(tuned / "network.json")).write_csv(tuned / "results.csv")

    figures = {"case": args.case, "calibration": report.summary()}
    for label, folder in (("before", zero), ("after", tuned)):
        cmp = compare_files(folder / "results.csv", oned_csv, network=folder / "network.json", reference_network=deck)
        print(f"\n0D {label} calibration against 1D (errors in %):\n{format_table(cmp)}")
        figures[label] = {q: {m: 100 * cmp.errors.mean(q, m) for m in ("avg", "max")} for q in ("pressure", "flow")}
    write_text_atomic(out / "figures.json", json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
