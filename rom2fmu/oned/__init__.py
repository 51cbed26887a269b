"""1D blood-flow networks: svOneDSolver decks in, implicit finite-element solution out.

Public entry points: :func:`read_deck` (deck file or text -> :class:`OneDModel`),
:func:`solve` (model -> :class:`OneDResult`), :func:`write_results` / :func:`write_dat` /
:func:`write_csv` (results to files). Needs numpy, scipy and numba (the inner loops).
"""
from rom2fmu.oned.deck import read_deck, write_deck
from rom2fmu.oned.model import OneDModel
from rom2fmu.oned.output import write_csv, write_dat, write_results
from rom2fmu.oned.solver import OneDResult, solve

__all__ = ["OneDModel", "OneDResult", "read_deck", "solve", "write_csv", "write_dat", "write_deck",
           "write_results"]
