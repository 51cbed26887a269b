"""What the subcommands share: the flag of each library keyword, the progress display."""
from __future__ import annotations

import argparse

#: BuildOptions field -> command-line flag (the argparse ``dest`` of each flag is the field)
BUILD_FLAGS = {
    "units": "--units", "inlet": "--inlet", "faces": "--faces", "segments": "--segments",
    "reference_pairing": "--reference-pairing", "probes": "--probe",
    "extend_into_junctions": "--point-junctions", "timeout_s": "--timeout",
    "bc": "--bc", "inflow": "--inflow", "rcrt": "--rcrt",
    "resistance": "--resistance", "coronary": "--coronary", "flow_unit": "--flow-units",
    "default_outlets": "--default-outlets",
    "target_pressure_mmHg": "--target-pressure", "cardiac_output_l_min": "--cardiac-output",
    "density": "--density", "viscosity": "--viscosity", "material": "--material", "k1": "--k1", "k2": "--k2",
    "k3": "--k3", "ehr": "--ehr", "branch_ehr": "--branch-ehr",
    "velocity_profile": "--velocity-profile", "cycles": "--cycles", "steps_per_cycle": "--steps-per-cycle",
    "elements_per_cm": "--elements-per-cm",
}
#: keywords of the other library calls the CLI makes -> their flags
OTHER_FLAGS = {"outlets": "--outlets", "inlet_pressure": "--inlet-pressure", "output": "-o",
               "mean_pressure_mmHg": "--target-pressure", "length_unit": "--units",
               "force": "--force", "backend": "--solver", "network": "--network", "period": "--period", "mapping": "--mapping",
               "from_results": "--from-results", "samples": "--samples", "vary": "--vary", "n": "-n",
               "design": "--design", "seed": "--seed", "chunk_size": "--chunk-size",
               "scheduler": "--scheduler", "scheduler_file": "--scheduler-file", "workers": "--workers",
               "resume": "--resume", "plot": "--plot", "conf_level": "--conf-level", "mode": "--mode",
               "relaxation": "--relaxation"}



def progress_display(args: argparse.Namespace):
    """The progress display of a command: on a terminal unless --quiet."""
    from rom2fmu.progress import Progress

    return Progress(enabled=False if getattr(args, "quiet", False) else None)


def with_flags(message: str) -> str:
    """A library message with its option keywords (``inflow=``) given as the CLI's flags (``--inflow``)."""
    from rom2fmu.errors import with_front_end_names

    return with_front_end_names(message, {**BUILD_FLAGS, **OTHER_FLAGS})
