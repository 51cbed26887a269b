"""The setters of a rom2fmu network slave's variables, one per kind of value reference, and the
checks they share. Travels in the FMU as ``resources/<package>/slave_values.py``; mixed into the
slave class (network_slave.py), whose ``_v``, ``_invalid``, ``_minimum``, ``_names``, ``_mode``,
``sim`` and ``_refuse`` they use.
"""
import math

from .slave_protocol import MODE_NAMES, STEPPING


class ValueSetters:
    """fmi2SetReal's work for one value reference (the slave's table maps each to one of these)."""

    def _acceptable(self, vr, value, what):
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            return self._refuse(f"{self._names[vr]}: {what} {value!r} is not a finite number; value ignored")
        minimum = self._minimum[vr]
        if minimum is not None and value < minimum:
            return self._refuse(f"{self._names[vr]}: {what} {value!r} is below its minimum {minimum!r}; value ignored")
        return True

    # The slave's table holds (one of these, its arguments after vr), not closures or bound
    # methods, which would refer back to the slave: a freed instance would wait for the gc.
    def _set_input(self, vr, value):
        if self._acceptable(vr, value, "input"):
            self._v[vr] = value
            self._invalid[vr] = 0
        else:
            self._invalid[vr] = self._invalid[self._n] = 1

    def _set_tunable(self, vr, bc, key, value):
        if self._acceptable(vr, value, "parameter"):
            if self._mode == STEPPING:
                try:
                    self.sim.set_parameter(bc, key, value)
                except ValueError as err:  # a value the block cannot take
                    self._refuse(f"{self._names[vr]}: {err}; value ignored")
                    return
            self._v[vr] = value

    def _set_time_step(self, vr, value):
        if not self._acceptable(vr, value, "time step"):
            return
        if value <= 0.0:
            self._refuse(f"{self._names[vr]}: time step {value!r} must be > 0; value ignored")
        else:
            self._v[vr] = self._dt = value

    def _set_fixed(self, vr, value):
        if self._mode >= STEPPING:
            self._refuse(f"{self._names[vr]}: fixed parameter set in {MODE_NAMES[self._mode]}; "
                         f"set it before fmi2ExitInitializationMode")
        elif self._acceptable(vr, value, "parameter"):
            self._v[vr] = value
