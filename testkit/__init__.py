"""Material for the tests, benchmarks and examples, not part of the installed package.

``trees`` (synthetic binary trees as svZeroDSolver networks), ``demo_network`` (the
hand-sized aorto-iliac bifurcation), ``boileau`` (the Boileau et al. 2015 1D benchmark runner).
Importable from the repository root (pytest runs there; the benchmark scripts put the root on
``sys.path``).
"""
