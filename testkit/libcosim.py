"""An FMU run by OSP's libcosim (libcosimpy), an FMI master with its own loader, for tests that
compare it with fmpy's run."""
from __future__ import annotations

from pathlib import Path

import fmpy


def libcosim_values(fmu: str | Path, name: str, *, step: float, every: int, count: int) -> list[float]:
    """``name`` after each of ``count`` runs of ``every`` steps of ``step`` [s] (values at
    ``every * step``, ``2 * every * step``, ...)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    vr = {v.name: v.valueReference for v in fmpy.read_model_description(str(fmu)).modelVariables}[name]
    execution = CosimExecution.from_step_size(step_size=int(round(step * 1e9)))  # ns
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="fmu"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    got = []
    for _ in range(count):
        if not execution.step(every):
            raise RuntimeError(f"{fmu}: libcosim could not step")
        got.append(observer.last_real_values(index, [vr])[0])
    return got
