"""The 0D network as an FMI 2.0 co-simulation FMU.

- ``interface``: which variables a network offers (names, units, causalities, bindings);
- ``export``: ``build_fmu(network, "net.fmu")``, start values from the network's steady state;
- ``packaging``: the archive (slave module, solver copy, C loader, model description, GUID);
- ``inspect``: ``rom2fmu info``; ``validate``: fmpy's checks;
- ``fmpy_host``: driving an FMU from fmpy (input signals, call-by-call slaves);
- ``demo``: built-in networks for tests, the example and the benchmark.
The slave module and the loader's C source live in ``fmu_templates/``.
"""
