"""The pipeline stages from a segmented tree to a network: boundary conditions (``conditions``,
read by ``simvascular`` and ``bc_file``, completed by ``outlet_defaults``) and the 0D/1D
``builders``. Not carried by an FMU (the core it carries is ``rom2fmu.network``'s modules)."""
