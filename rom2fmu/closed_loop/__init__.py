"""Closed loops: a heart, an arterial network and outlet models, composed and coupled.

- ``heart``: the left heart as a network of svZeroDSolver blocks (``HeartParameters``,
  ``heart_network``);
- ``compose``: networks joined into one network (``join``, ``closed_loop_network``) and the
  start values that make a joined network start where a co-simulation of its parts does
  (``cosimulation_start``);
- ``reference``: the monolithic reference run (``run_monolithic``);
- ``masters``: Gauss-Seidel masters over FMUs through fmpy (``gauss_seidel``, explicit or implicit).

Exporting FMUs of these (the heart FMU, outlet FMUs, one coupled FMU) is ``rom2fmu.fmu``'s job.
"""
